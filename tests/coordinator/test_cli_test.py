"""``sgoce test``: a logged controller in arenas it never saw."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .helpers import REPO, env

pytest.importorskip("mujoco")

EXP = """
[experiment]
name = "arena"
[setup]
builder = "locomotion"
[evolution]
pop_size = 4
window = 4
[evaluator]
kind = "sim"
fitness = "obstacle"
duration_cycles = 60
noise = 0.1
environments = [{ name = "train", source = [2.0, 0.0] }]
"""
ARENAS = """
duration_cycles = 80
[[environment]]
name = "at-the-goal"
source = [0.45, 0.0]
[[environment]]
name = "wall-ahead"
source = [3.0, 0.0]
boxes = [[0.3, 0.0, 0.1, 1.0]]
[[environment]]
name = "far"
source = [5.0, 0.0]
polygons = [[[1, 1], [2, 1], [2, 2], [1.5, 1.4], [1, 2]]]
"""


def sgoce(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sgoce_dist.cli", *args], capture_output=True,
                          text=True, timeout=180, env=env(), cwd=REPO)


@pytest.fixture(scope="module")
def evolved(tmp_path_factory):
    """A folder with the experiment, the arenas and a two-event run of them (``run``)."""
    d = tmp_path_factory.mktemp("cli_test")
    (d / "e.toml").write_text(EXP)
    (d / "arenas.toml").write_text(ARENAS)
    r = sgoce("evolve", str(d / "e.toml"), "--budget", "2", "--out", str(d / "run"),
              "--workers", "1", "--quiet", "--no-figures")
    assert r.returncode == 0, r.stderr
    return d


@pytest.fixture
def workdir(evolved, tmp_path):
    """A test's own folder, with the shared experiment, arenas and run linked into it."""
    for name in ("e.toml", "arenas.toml", "run"):
        (tmp_path / name).symlink_to(evolved / name)
    return tmp_path


def test_reached_collided_and_missed_are_told_apart(workdir):
    tmp_path = workdir
    r = sgoce("test", str(tmp_path / "run"), "--envs", str(tmp_path / "arenas.toml"),
              "--out", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr
    rows = {a["arena"]: a for a in json.loads((tmp_path / "t" / "test.json").read_text())
            ["arenas"]}
    # X, between the antenna tips, starts ~0.37 m ahead of the centre: within 0.1 m of it
    assert rows["at-the-goal"]["reached"] and not rows["at-the-goal"]["collided"]
    assert rows["at-the-goal"]["t_end"] < 0.1
    assert rows["wall-ahead"]["collided"] and not rows["wall-ahead"]["reached"]  # torso in it
    assert not rows["far"]["reached"] and rows["far"]["t_end"] == pytest.approx(0.8)
    assert "1 of 3 arenas with a goal" in r.stdout
    assert (tmp_path / "t" / "trajectories.png").stat().st_size > 10_000
    (tmp_path / "bad.toml").write_text('[[environment]]\nname = "x"\ncircle = [[0, 0, 1]]\n')
    r = sgoce("test", str(tmp_path / "run"), "--envs", str(tmp_path / "bad.toml"))
    assert r.returncode == 2 and "unknown key" in r.stderr and "Traceback" not in r.stderr
    # the run's own training arena: the goal 2 m ahead is not reached in 0.6 s
    r = sgoce("test", str(tmp_path / "run"), "--envs", "training", "--out", str(tmp_path / "tr"))
    assert r.returncode == 0, r.stderr
    rows = json.loads((tmp_path / "tr" / "test.json").read_text())["arenas"]
    assert [a["arena"] for a in rows] == ["train"] and not rows[0]["reached"]
    assert rows[0]["t_end"] == pytest.approx(0.6)  # the run's own duration, 60 cycles
    # a longer t_max than both the file's and the run's: the far goal is simulated 1.2 s
    r = sgoce("test", str(tmp_path / "run"), "--envs", str(tmp_path / "arenas.toml"),
              "--duration-cycles", "120", "--out", str(tmp_path / "long"))
    assert r.returncode == 0, r.stderr
    rows = {a["arena"]: a for a in json.loads((tmp_path / "long" / "test.json").read_text())
            ["arenas"]}
    assert rows["far"]["t_end"] == pytest.approx(1.2)
    r = sgoce("test", str(tmp_path / "run"), "--envs", "training", "--duration-cycles", "0")
    assert r.returncode == 2 and "--duration-cycles" in r.stderr and "Traceback" not in r.stderr


def test_a_genome_file_is_tested_as_its_run_would_be(workdir):
    tmp_path = workdir

    def rows(out):
        return json.loads((out / "test.json").read_text())["arenas"]

    r = sgoce("test", str(tmp_path / "run"), "--envs", str(tmp_path / "arenas.toml"),
              "--seed", "7", "--out", str(tmp_path / "from-log"))
    assert r.returncode == 0, r.stderr
    # a champion committed with an index entry that names its experiment
    champ = tmp_path / "repo" / "experiments" / "champions"
    champ.mkdir(parents=True)
    (tmp_path / "repo" / "experiments" / "e.toml").write_text(EXP)
    (champ / "c.genome").write_text((tmp_path / "run" / "champion.genome").read_text())
    (champ / "index.json").write_text(json.dumps(
        [{"genome": "experiments/champions/c.genome", "experiment": "experiments/e.toml"}]))
    r = sgoce("test", str(champ / "c.genome"), "--envs", str(tmp_path / "arenas.toml"),
              "--seed", "7", "--out", str(tmp_path / "from-genome"))
    assert r.returncode == 0, r.stderr
    assert rows(tmp_path / "from-genome") == rows(tmp_path / "from-log")
    # the same genome under an experiment whose setup it does not fit; bad combinations
    (tmp_path / "other.toml").write_text(EXP.replace('builder = "locomotion"',
                                                     'builder = "goal_seeking"\nlocomotion_file = '
                                                     '"run/champion.genome"\n'
                                                     'locomotion_index = 6'))
    for args, says in (([str(champ / "c.genome"), "--experiment", str(tmp_path / "other.toml")],
                        "subprograms"),
                       ([str(champ / "c.genome"), "--eval", "3"], "--eval"),
                       ([str(tmp_path / "run" / "champion.genome")], "index.json"),
                       ([str(tmp_path / "run"), "--set", "evaluator.noise=0"], "--set")):
        r = sgoce("test", *args, "--envs", str(tmp_path / "arenas.toml"))
        assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_several_noise_seeds_are_each_the_run_of_that_seed_alone(workdir):
    tmp_path = workdir

    def test_json(out):
        return json.loads((out / "test.json").read_text())

    run, envs = str(tmp_path / "run"), str(tmp_path / "arenas.toml")
    r = sgoce("test", run, "--envs", envs, "--seed", "7", "8", "--out", str(tmp_path / "both"))
    assert r.returncode == 0, r.stderr
    for seed in (7, 8):
        alone = sgoce("test", run, "--envs", envs, "--seed", str(seed), "--out",
                      str(tmp_path / f"alone{seed}"))
        assert alone.returncode == 0, alone.stderr
        got = test_json(tmp_path / "both" / f"seed-{seed}")
        assert got["seed"] == seed
        assert got["arenas"] == test_json(tmp_path / f"alone{seed}")["arenas"]
        assert (tmp_path / "both" / f"seed-{seed}" / "trajectories.png").is_file()
    assert r.stdout.strip().splitlines()[-1] == (
        "reached without collision on noise seeds 7, 8: 1, 1 of 3 arenas")


def _as_the_plain_run(tmp_path, extra: str, name: str) -> str:
    """``sgoce test`` of the run's champion under ``EXP`` with ``extra`` evaluator lines
    gives the rows of the plain run's test; returns the second test's stderr."""
    (tmp_path / f"{name}.toml").write_text(EXP.replace("noise = 0.1", "noise = 0.1\n" + extra))
    args = ("--envs", str(tmp_path / "arenas.toml"), "--seed", "7")
    plain = sgoce("test", str(tmp_path / "run"), *args, "--out", str(tmp_path / "plain"))
    assert plain.returncode == 0, plain.stderr
    r = sgoce("test", str(tmp_path / "run" / "champion.genome"), "--experiment",
              str(tmp_path / f"{name}.toml"), *args, "--out", str(tmp_path / name))
    assert r.returncode == 0, r.stderr

    def rows(out):
        return json.loads((out / "test.json").read_text())["arenas"]

    assert rows(tmp_path / name) == rows(tmp_path / "plain")
    return r.stderr


def test_a_run_scored_on_several_noise_draws_is_tested_one_draw_at_a_time(workdir):
    """With ``repeats = 2`` an evaluation's terms are means of two draws (``reached`` 0.5
    would read as reached); the harness simulates each arena once, on the seed given."""
    assert "one draw" in _as_the_plain_run(workdir, 'repeats = 2\nrepeat_score = "min"',
                                           "twice")


def test_a_run_that_drew_its_arenas_is_tested_in_the_arenas_as_written(workdir):
    """With ``arena_mirror`` and ``arena_jitter`` every evaluation moves the obstacles;
    the harness tests the arenas the file names, so the wall stays where it is written."""
    assert "as written" in _as_the_plain_run(
        workdir, "arena_mirror = true\narena_jitter = 0.3", "drawn")


def test_a_run_trained_with_a_collision_margin_is_tested_on_the_torso_itself(workdir):
    """A post 3 cm beside the torso's flank: under ``collision_margin = 0.05`` the run
    would end on a collision at once; the harness drops the margin (the rows are the
    plain run's) unless ``--set`` asks for it, and then the post is hit."""
    tmp = workdir
    (tmp / "post.toml").write_text('[[environment]]\nname = "post-beside"\n'
                                   'source = [3.0, 0.0]\ncircles = [[0.0, 0.13, 0.02]]\n')
    (tmp / "margin.toml").write_text(EXP.replace("noise = 0.1",
                                                 "noise = 0.1\ncollision_margin = 0.05"))
    args = ("--envs", str(tmp / "post.toml"), "--seed", "7")
    genome = (str(tmp / "run" / "champion.genome"), "--experiment", str(tmp / "margin.toml"))

    def rows(*extra: str) -> tuple[list[dict], str]:
        out = tmp / f"m{len(extra)}"
        r = sgoce("test", *extra, *args, "--out", str(out))
        assert r.returncode == 0, r.stderr
        return json.loads((out / "test.json").read_text())["arenas"], r.stderr

    plain, _ = rows(str(tmp / "run"))
    dropped, said = rows(*genome)
    asked, _ = rows(*genome, "--set", "evaluator.collision_margin=0.05")
    assert "torso itself" in said and dropped == plain and not plain[0]["collided"]
    assert asked[0]["collided"] and asked[0]["t_end"] < plain[0]["t_end"]
