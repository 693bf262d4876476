"""Shared pieces of the robot tests: a locomotion experiment and champion, recording
drivers."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from sgoce_dist.config import load_experiment
from sgoce_dist.core.grammar import parse_genome
from sgoce_dist.robot.calibration import Calibration
from sgoce_dist.robot.driver import Driver, Observation

ROOT = Path(__file__).resolve().parents[2]
CHAMPION = ROOT / "experiments/champions/locomotion_select_seed1.genome"


def robot_experiment(**evaluator) -> dict:
    """The locomotion setup with a ``robot`` evaluator (noise as in evolution)."""
    exp = load_experiment(ROOT / "experiments/locomotion_stable.toml", {"evaluator": {}})
    exp["evaluator"] = {"kind": "robot", "noise": 0.1, **evaluator}
    return exp


def champion_wire():
    return parse_genome(CHAMPION.read_text()).to_wire()


class RecordingDriver(Driver):
    """A driver with no body: records commands and safe poses (with their times);
    ``block`` makes :meth:`read` hang until released (a blocked serial port);
    ``commanded`` is set by the first command."""

    def __init__(self):
        self.calibration = Calibration()
        self.commands: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.safe_times: list[float] = []
        self.block = threading.Event()
        self.release = threading.Event()
        self.commanded = threading.Event()
        self.reads = 0

    def read(self) -> Observation:
        self.reads += 1
        if self.block.is_set():
            self.release.wait(5.0)
        return Observation(time.time(), np.zeros(12), {})

    def command(self, pulses, speeds) -> None:
        self.commands.append((time.monotonic(), np.array(pulses), np.array(speeds)))
        self.commanded.set()

    def safe_pose(self) -> None:
        self.safe_times.append(time.monotonic())
