"""Position sources: an operator's typed distance (re-asked until it is one), an external
tracker's poses (forward = the start heading)."""

from __future__ import annotations

import math

import pytest

from sgoce_dist.robot.driver import DriverError
from sgoce_dist.robot.position import OperatorEntry, Tracker


def test_operator_entry_asks_until_it_gets_a_distance(capsys):
    answers = iter(["", "forty", "nan", "1e9", " -0.25 "])
    src = OperatorEntry(ask=lambda prompt: next(answers))
    assert src.distance() == -0.25
    assert capsys.readouterr().out.count("not a distance") == 4


def test_tracker_measures_along_the_start_heading():
    poses = iter([None, (1.0, 2.0, math.pi / 2), (1.5, 2.0, 0.0), None, (1.2, 3.0, 0.3)])
    src = Tracker(lambda: next(poses))
    src.start()           # no pose yet
    src.sample()          # the first pose: the start, heading +y
    src.sample()
    assert src.sample() is None  # a frame without the robot keeps the last pose
    src.sample()
    assert src.distance() == pytest.approx(1.0)  # 1 m along +y (the 0.2 m in x is sideways)


def test_a_tracker_that_never_saw_the_robot_fails_the_trial():
    src = Tracker(lambda: None)
    src.start()
    with pytest.raises(DriverError, match="never saw the robot"):
        src.distance()
