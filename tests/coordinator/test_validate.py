"""``sgoce validate``: the whole experiment checked as ``evolve`` would, nothing run."""

from __future__ import annotations

from pathlib import Path

from sgoce_dist.coordinator import cli_validate

from .helpers import write_experiment

REPO = Path(__file__).resolve().parents[2]


def test_a_valid_experiment_says_what_it_would_run(tmp_path, capsys):
    exp = write_experiment(tmp_path / "e.toml", kind="null", pop=8)
    assert cli_validate.main([str(exp), "--budget", "50", "--seed", "4"]) == 0
    out = capsys.readouterr().out
    assert (f"{exp}: valid experiment t: setup locomotion, evaluator null, seed 4, budget 50 "
            "offspring events = 58 evaluations, window 64") in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.toml"]   # nothing written


def test_mistakes_are_one_line_and_exit_2(tmp_path, capsys):
    exp = write_experiment(tmp_path / "e.toml", kind="oscillation")    # `seconds`: unknown
    assert cli_validate.main([str(exp)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("sgoce validate: ") and "unknown [evaluator] key(s) ['seconds']" in err
    assert "\n" not in err
    ok = write_experiment(tmp_path / "n.toml", kind="null")
    assert cli_validate.main([str(ok), "--set", "evolution.pop_sise=3"]) == 2
    assert "pop_sise" in capsys.readouterr().err
    assert cli_validate.main([str(ok), "--budget", "-1"]) == 2
    assert "budget must be an integer >= 0, got -1 (from the command line)" in (
        capsys.readouterr().err)


def test_a_pipeline_lists_its_stages(capsys):
    path = REPO / "experiments" / "locomotion_incremental_loop.toml"
    assert cli_validate.main([str(path), "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "valid pipeline locomotion-incremental-loop, 2 stages" in out
    assert "stage 1 (cpg): experiment demo-oscillation" in out and "seed 2" in out
    assert "stage 2 (walk): experiment locomotion-stable" in out
    assert cli_validate.main([str(path), "--budget", "5"]) == 2


def _runnable(path: Path) -> bool:
    """An experiment or pipeline file (arena files hold only [[environment]] tables)."""
    import tomllib

    d = tomllib.loads(path.read_text())
    return "experiment" in d or "stage" in d or "pipeline" in d


EXPERIMENTS = sorted(p for p in (REPO / "experiments").glob("*.toml") if _runnable(p))


def test_the_simulator_child_and_the_in_process_check_give_one_answer():
    """The child process the coordinator asks and the check it runs agree: accepted, or
    the same one line naming the bad key."""
    from sgoce_dist.coordinator.checks import ask_simulator
    from sgoce_dist.sim.runner import evaluator_problem

    ok = {"kind": "sim", "fitness": "switch", "stop_score": "share"}
    bad = {"kind": "sim", "fitness": "switch", "stop_scores": "share"}
    assert ask_simulator(ok) is None and evaluator_problem(ok) is None
    said = ask_simulator(bad)
    assert said == evaluator_problem(bad) and "unknown key(s) ['stop_scores']" in said


def test_every_committed_experiment_validates(capsys, monkeypatch):
    """Every experiment and pipeline in experiments/ still builds (setup, frozen modules,
    evaluator) with the code as it is now; the arena files are not experiments. The
    simulator's check runs in this process (the test above: the child's answer is the
    same), one child process an experiment being most of this test's time."""
    from sgoce_dist.coordinator import checks
    from sgoce_dist.sim.runner import evaluator_problem

    monkeypatch.setattr(checks, "ask_simulator", evaluator_problem)
    assert len(EXPERIMENTS) > 30
    bad = [p.name for p in EXPERIMENTS if cli_validate.main([str(p)]) != 0]
    assert not bad, capsys.readouterr().err
