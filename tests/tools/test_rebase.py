"""``experiments/rebase.py``: an evolved module moved onto other frozen modules."""

from __future__ import annotations

import pytest

from .scripts import REPO, experiment_script

EXP = REPO / "experiments" / "obstacle_avoidance_circles_reach.toml"
REFLEX = REPO / "experiments" / "baselines" / "obstacle_reflex_into_goal.genome"


@pytest.fixture(scope="module")
def rb():
    return experiment_script("rebase")


def lines(path) -> dict[str, str]:
    return dict(ln.split(": ", 1) for ln in path.read_text().splitlines())


def test_onto_its_own_experiment_the_genome_is_unchanged(rb, tmp_path):
    out = tmp_path / "same.genome"
    assert rb.main([str(REFLEX), "--experiment", str(EXP), "--out", str(out)]) == 0
    assert out.read_text() == REFLEX.read_text()


def test_another_goal_seeker_replaces_only_the_frozen_goal_subprogram(rb, tmp_path):
    # subprogram 11 of the obstacle setup is the frozen goal seeker; in a goal-stage
    # genome the evolved goal seeker is subprogram 9
    other = REPO / "experiments" / "champions" / "goal_pace_seed1.genome"
    out = tmp_path / "moved.genome"
    assert rb.main([str(REFLEX), "--experiment", str(EXP), "--out", str(out),
                    "--set", "setup.goal_seeking_file=champions/goal_pace_seed1.genome"]) == 0
    got, before = lines(out), lines(REFLEX)
    assert got["11"] == lines(other)["9"] != before["11"]
    assert {k: v for k, v in got.items() if k != "11"} == {
        k: v for k, v in before.items() if k != "11"}


def test_a_genome_of_another_setup_is_one_line_and_exit_2(rb, tmp_path, capsys):
    out = tmp_path / "no.genome"
    goal = REPO / "experiments" / "champions" / "goal_pace_seed0.genome"
    assert rb.main([str(goal), "--experiment", str(EXP), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "rebase.py: genome has 10 subprograms, the experiment's setup 13"
    assert not out.exists()
    assert rb.main([str(REFLEX), "--experiment", str(EXP), "--out", str(out),
                    "--set", "setup.goal_seeking_file=champions/missing.genome"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1 and not out.exists()
