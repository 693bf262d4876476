"""``experiments/collision_probe.py``: which torso part hits, and what the antennae knew."""

from __future__ import annotations

import pytest

from .scripts import REPO, experiment_script

EXP = REPO / "experiments" / "obstacle_avoidance_circles.toml"
NULL = REPO / "experiments" / "baselines" / "obstacle_null_module3.genome"
HX = 0.25  # the default torso's half length (0.5 m)


@pytest.fixture(scope="module")
def cp():
    return experiment_script("collision_probe")


@pytest.mark.parametrize(("a", "b", "name"), [
    (HX, 0.08, "front edge (left)"), (HX, 0.0, "front edge"), (-HX, -0.08, "rear edge (right)"),
    (0.125, -0.08, "right flank at +0.125 m"), (-0.125, 0.08, "left flank at -0.125 m")])
def test_torso_parts_are_named_from_torso_frame_coordinates(cp, a, b, name):
    assert cp.torso_part(a, b, HX) == name


def test_a_circle_ahead_is_hit_front_first_after_the_antennae_and_one_at_the_flank_blind(
        cp, tmp_path, capsys):
    # Module 3 off, the source far ahead: the walker goes straight. A circle on its path
    # is touched by the antennae (0.25 m ahead of the torso front) before the torso's
    # front edge meets it, and an antenna is inside it still when the torso arrives. A
    # circle round the torso's right flank at the start (centre 0.13 m right of the
    # axis, radius 0.06 m: it covers the flank's midpoint at 0.08 m and nothing the
    # antennae reach) is a collision at t = 0 that no antenna ever touched.
    arenas = tmp_path / "arenas.toml"
    arenas.write_text('duration_cycles = 1500\n'
                      '[[environment]]\nname = "ahead"\nsource = [30.0, 0.0]\n'
                      'circles = [[0.8, 0.0, 0.15]]\n'
                      '[[environment]]\nname = "flank"\nsource = [30.0, 0.0]\n'
                      'circles = [[0.0, -0.13, 0.06]]\n')
    assert cp.main([str(NULL), "--experiment", str(EXP), "--envs", str(arenas),
                    "--seeds", "1001"]) == 0
    lines = capsys.readouterr().out.splitlines()
    ahead, flank, total = lines
    assert ahead.startswith("seed 1001 ahead: collided at ") and "front edge" in ahead
    assert "antenna touching: yes; last touch 0.00 s before, first " in ahead
    first = float(ahead.rsplit("first ", 1)[1].split(" s")[0])
    # the antennae meet the circle about 0.18 m of travel before the torso: over a
    # second at the walker's 0.1-0.15 m/s
    assert 0.5 < first < 5.0
    assert flank == ("seed 1001 flank: collided at 0.00 s, right flank at +0.000 m; "
                     "antenna touching: no; last touch never")
    assert total.startswith("2 collisions; ")
    assert "an antenna touching at the collision in 1; none touching in 1" in total
    assert total.endswith("never touched before in 1")


def test_a_broken_arena_file_is_one_line_and_exit_2(cp, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_cycles = 10\n")
    assert cp.main([str(NULL), "--experiment", str(EXP), "--envs", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("collision_probe: ") and "[[environment]]" in err
    assert len(err.splitlines()) == 1
