"""``experiments/champion_report.py`` and ``stage_table.py``: what a committed pick records."""

from __future__ import annotations

import sys

import pytest

from .scripts import REPO, experiment_script


@pytest.fixture(scope="module")
def cr():
    sys.path.insert(0, str(REPO / "experiments"))
    return experiment_script("champion_report")


def test_pick_command_repeats_the_options_that_made_the_pick(cr):
    old = {"candidates": [{}, {}, {}]}          # a robust.json from before the options
    assert cr.pick_command(old) == "experiments/pick_robust.py --top 3"
    plain = {"top": 20, "champion": False, "tie_rounds": 0, "tie_tol": 0.0}
    assert cr.pick_command(plain) == "experiments/pick_robust.py --top 20"
    full = {"top": 40, "champion": True, "tie_rounds": 3, "tie_tol": 0.01,
            "set": ["evaluator.miss_cost=3.0", "evaluator.noise=0.2"]}
    assert cr.pick_command(full) == (
        "experiments/pick_robust.py --top 40 --champion --tie-rounds 3 --tie-tol 0.01"
        " --set evaluator.miss_cost=3.0 --set evaluator.noise=0.2")
    # a value with spaces is quoted for the shell; the arena file comes last
    spaced = {**plain, "set": ['evaluator.environments=[{name="a", source=[1.0, 0.0]}]'],
              "envs": "experiments/goal_pick_sources.toml"}
    assert cr.pick_command(spaced) == (
        "experiments/pick_robust.py --top 20 --set 'evaluator.environments=[{name=\"a\", "
        "source=[1.0, 0.0]}]' --envs experiments/goal_pick_sources.toml")
    # the worst seed, and the share of arenas reached, instead of the mean fitness
    counted = {**plain, "score": "min", "by": "reached", "tie_rounds": 2}
    assert cr.pick_command(counted) == (
        "experiments/pick_robust.py --top 20 --tie-rounds 2 --score min --by reached")
    assert cr.pick_command({**plain, "score": "mean", "by": "fitness"}) == (
        "experiments/pick_robust.py --top 20")


def test_a_seeded_run_names_the_committed_file_it_was_seeded_with():
    st = experiment_script("stage_table")
    base = REPO / "experiments" / "baselines" / "obstacle_reflex_into_goal.genome"
    assert st.seed_file_of(base.read_text()) == (
        "experiments/baselines/obstacle_reflex_into_goal.genome")
    assert st.seed_file_of(base.read_text() + "\n") == "inline"


def test_a_pick_is_read_from_its_own_files(tmp_path):
    st = experiment_script("stage_table")
    assert st.sources(tmp_path, False) == (tmp_path / "champion.genome", tmp_path)
    assert st.sources(tmp_path, True) == (tmp_path / "robust.genome", tmp_path / "robust")
