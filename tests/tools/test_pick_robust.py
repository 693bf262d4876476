"""``experiments/pick_robust.py``: the validation pick and its tie rounds, on fake scores."""

from __future__ import annotations

import json
import math

import pytest

from .scripts import experiment_script


@pytest.fixture(scope="module")
def pr():
    return experiment_script("pick_robust")


def table(scores: dict[tuple[int, int], float], calls: list):
    """An evaluate() reading fitness (candidate, seed) from ``scores``; logs each call."""
    def evaluate(idx, seeds):
        calls.append((list(idx), list(seeds)))
        return [[scores[j, s] for s in seeds] for j in idx]
    return evaluate


def test_seed_blocks_follow_on(pr):
    assert pr.seed_blocks([2001, 2002, 2003, 2004, 2005], 2) == [
        [2001, 2002, 2003, 2004, 2005], [2006, 2007, 2008, 2009, 2010],
        [2011, 2012, 2013, 2014, 2015]]
    assert pr.seed_blocks([7], 0) == [[7]]


def test_a_clear_best_needs_one_block(pr):
    scores = {(j, s): v for j, v in enumerate([2.0, 2.5, 1.0]) for s in (1, 2, 3, 4)}
    calls = []
    best, fits = pr.successive_pick(3, table(scores, calls), pr.seed_blocks([1, 2], 1))
    assert best == 1
    assert calls == [([0, 1, 2], [1, 2])]          # no tie: the second block is not run
    assert fits == [[2.0, 2.0], [2.5, 2.5], [1.0, 1.0]]


def test_a_tie_is_broken_by_the_next_block_not_by_rank(pr):
    # candidates 0 and 2 tie at 3.0 on seeds 1-2; on seeds 3-4, 0 scores 3.0 and 2.0
    # (mean of four 2.75) and 2 scores 3.0 twice (mean 3.0): 2 wins, though 0 ranks first.
    s = {(0, 1): 3.0, (0, 2): 3.0, (0, 3): 3.0, (0, 4): 2.0,
         (1, 1): 2.9, (1, 2): 3.0,
         (2, 1): 3.0, (2, 2): 3.0, (2, 3): 3.0, (2, 4): 3.0}
    calls = []
    best, fits = pr.successive_pick(3, table(s, calls), pr.seed_blocks([1, 2], 1))
    assert best == 2
    assert calls == [([0, 1, 2], [1, 2]), ([0, 2], [3, 4])]
    assert fits[1] == [2.9, 3.0]


def test_without_rounds_a_tie_goes_to_the_better_rank(pr):
    s = {(j, k): 3.0 for j in range(3) for k in (1, 2)}
    best, _ = pr.successive_pick(3, table(s, []), pr.seed_blocks([1, 2], 0))
    assert best == 0
    s[0, 2] = 2.0                                   # the min sees it, so does the mean
    assert pr.successive_pick(3, table(s, []), [[1, 2]], score="min")[0] == 1


def test_the_logged_champion_leads_the_candidates(pr, tmp_path):
    pop = [{"slot": 5, "fitness": 2.0, "genome": "a"}, {"slot": 6, "fitness": 2.5, "genome": "b"},
           {"slot": 7, "fitness": 2.5, "genome": "b"}, {"slot": 8, "fitness": 1.0, "genome": "c"},
           {"slot": 9, "fitness": float("nan"), "genome": "d"}]
    (tmp_path / "population.json").write_text(json.dumps({"individuals": pop}))
    (tmp_path / "champion.json").write_text(json.dumps({"fitness": 3.0}))
    (tmp_path / "champion.genome").write_text("z")
    assert [c["genome"] for c in pr.candidates(tmp_path, 2, False)] == ["b", "a"]
    got = pr.candidates(tmp_path, 2, True)
    assert [(c["genome"], c["slot"]) for c in got] == [("z", None), ("b", 6), ("a", 5)]
    (tmp_path / "champion.genome").write_text("a\n")      # still in the population
    got = pr.candidates(tmp_path, 2, True)
    assert [(c["genome"], c["slot"]) for c in got] == [("a\n", 5), ("b", 6), ("c", 8)]


def test_a_tolerance_ties_near_scores_and_the_last_block_decides(pr):
    # after seeds 1-2: 0 scores 2.88, 1 scores 2.90 (within 1 % of it), 2 scores 2.0.
    # Exact ties: 1 wins at once. With tol 0.01 both go on; on seeds 3-4, 0 scores 3.0
    # twice (mean 2.94) and 1 scores 2.8 twice (mean 2.85): 0 wins.
    s = {(0, 1): 2.76, (0, 2): 3.0, (1, 1): 2.8, (1, 2): 3.0, (2, 1): 2.0, (2, 2): 2.0,
         (0, 3): 3.0, (0, 4): 3.0, (1, 3): 2.8, (1, 4): 2.8}
    blocks = pr.seed_blocks([1, 2], 1)
    calls = []
    assert pr.successive_pick(3, table(s, calls), blocks)[0] == 1
    assert calls == [([0, 1, 2], [1, 2])]
    calls = []
    assert pr.successive_pick(3, table(s, calls), blocks, tol=0.01)[0] == 0
    assert calls == [([0, 1, 2], [1, 2]), ([0, 1], [3, 4])]


def test_a_run_without_its_files_is_one_line(pr, tmp_path, capsys):
    (tmp_path / "population.json").write_text(json.dumps({"individuals": []}))
    assert pr.main([str(tmp_path), "--champion"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"pick_robust: {tmp_path} has no champion.json, champion.genome"]
    assert pr.main([str(tmp_path / "nothing")]) == 2


SIM_EXP = """
[experiment]
name = "pick"
[setup]
builder = "locomotion"
[evolution]
pop_size = 4
window = 4
[evaluator]
kind = "sim"
fitness = "obstacle"
obstacle_cost = "closest"
duration_cycles = 40
noise = 0.1
environments = [{ name = "far", source = [3.0, 0.0] }]
"""


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """A two-event run of a one-arena obstacle experiment whose goal no genome reaches in
    0.4 s."""
    import subprocess
    import sys

    from tests.coordinator.helpers import REPO, env

    pytest.importorskip("mujoco")
    d = tmp_path_factory.mktemp("pick_robust")
    (d / "e.toml").write_text(SIM_EXP)
    r = subprocess.run([sys.executable, "-m", "sgoce_dist.cli", "evolve", str(d / "e.toml"),
                        "--budget", "2", "--out", str(d / "run"), "--workers", "1", "--quiet",
                        "--no-figures"], capture_output=True, text=True, timeout=180,
                       env=env(), cwd=REPO)
    assert r.returncode == 0, r.stderr
    return d / "run"


def test_set_changes_the_validation_only(pr, sim_run, capsys):
    """``--set evaluator.miss_cost=3`` charges the missed goal: every candidate's validation
    fitness drops by exactly 3, the run's own files stay as they were."""
    logged = (sim_run / "champion.json").read_text()
    args = [str(sim_run), "--top", "2", "--seeds", "2001", "2002"]
    assert pr.main(args) == 0
    plain = json.loads((sim_run / "robust.json").read_text())["candidates"]
    assert pr.main([*args, "--set", "evaluator.miss_cost=3.0"]) == 0
    charged = json.loads((sim_run / "robust.json").read_text())
    assert charged["set"] == ["evaluator.miss_cost=3.0"]
    assert len(plain) == 2 and len(charged["candidates"]) == 2
    for a, b in zip(plain, charged["candidates"], strict=True):
        assert b["validation"] == pytest.approx([f - 3.0 for f in a["validation"]], abs=1e-9)
    assert (sim_run / "champion.json").read_text() == logged
    capsys.readouterr()
    assert pr.main([*args, "--set", "evaluator.miss_cots=3.0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pick_robust: --set: ") and "miss_cots" in err[0]


def test_envs_validates_in_the_arena_file(pr, sim_run, tmp_path, capsys):
    """``--envs FILE``: the run's own arena in a file scores as the run's training set,
    bit for bit; its source 1 m farther scores every candidate lower (the closest-approach
    cost grows with the distance left); a broken file is one line and exit 2."""
    args = [str(sim_run), "--top", "2", "--seeds", "2001", "2002"]
    assert pr.main(args) == 0
    plain = json.loads((sim_run / "robust.json").read_text())["candidates"]
    same, far, bad = (tmp_path / n for n in ("same.toml", "far.toml", "bad.toml"))
    same.write_text('duration_cycles = 40\n[[environment]]\nname = "far"\n'
                    'source = [3.0, 0.0]\n')
    far.write_text('[[environment]]\nname = "farther"\nsource = [4.0, 0.0]\n')
    bad.write_text('[[environment]]\nname = "x"\nsource = [4.0]\n')
    assert pr.main([*args, "--envs", str(same)]) == 0
    got = json.loads((sim_run / "robust.json").read_text())
    assert got["envs"] == str(same)
    assert [c["validation"] for c in got["candidates"]] == [c["validation"] for c in plain]
    assert pr.main([*args, "--envs", str(far)]) == 0
    for a, b in zip(plain, json.loads((sim_run / "robust.json").read_text())["candidates"],
                    strict=True):
        assert all(y < x for x, y in zip(a["validation"], b["validation"], strict=True))
    capsys.readouterr()
    for broken in (bad, tmp_path / "missing.toml"):
        assert pr.main([*args, "--envs", str(broken)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("pick_robust: "), err


def test_by_reached_scores_the_share_of_arenas_reached(pr, sim_run, tmp_path, capsys):
    """``--by reached``: no genome reaches the run's source 3 m ahead in 0.4 s, so every
    validation value is 0.0; with the source where the point between the antenna tips
    starts (0.25 m torso half length + 0.12 cos 0.45 m ahead), every one is 1.0. A fitness
    without a ``reached`` term is one line and exit 2."""
    args = [str(sim_run), "--top", "2", "--seeds", "2001", "2002", "--by", "reached"]
    assert pr.main(args) == 0
    got = json.loads((sim_run / "robust.json").read_text())
    assert got["by"] == "reached"
    assert [c["validation"] for c in got["candidates"]] == [[0.0, 0.0], [0.0, 0.0]]
    at = tmp_path / "at.toml"
    x = 0.25 + 0.12 * math.cos(0.45)
    at.write_text(f'duration_cycles = 40\n[[environment]]\nname = "here"\n'
                  f'source = [{x!r}, 0.0]\n')
    assert pr.main([*args, "--envs", str(at)]) == 0
    got = json.loads((sim_run / "robust.json").read_text())
    assert [c["validation"] for c in got["candidates"]] == [[1.0, 1.0], [1.0, 1.0]]
    capsys.readouterr()
    assert pr.main([*args, "--set", "evaluator.fitness=locomotion"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no 'reached' term" in err[0], err
