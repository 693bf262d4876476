"""A trial in its own process, for the supervisor test: ``python -m tests.robot.trial_proc
PORT`` runs a long trial through the serial driver with the process watchdog."""

from __future__ import annotations

import sys
import threading

from sgoce_dist.robot.calibration import Calibration
from sgoce_dist.robot.driver import SerialDriver
from sgoce_dist.robot.position import OperatorEntry
from sgoce_dist.robot.safety import EStop, Limiter
from sgoce_dist.robot.supervisor import ProcessWatchdog
from sgoce_dist.robot.trial import Guard, InlineNet, TrialConfig, run_trial
from tests.robot.helpers import champion_wire, robot_experiment

if __name__ == "__main__":
    drv = SerialDriver(sys.argv[1], Calibration(), baud=230400, reply_timeout_s=0.05,
                       write_timeout_s=0.1)
    drv.open()
    g = Guard(Limiter(drv.calibration, 0.01), EStop(), None, threading.Event())
    g.watchdog = ProcessWatchdog(0.01, lambda why: drv.safe_pose(), drv.port, drv.baud,
                                 drv.safe_line())
    print("supervisor", g.watchdog.proc.pid, flush=True)
    run_trial(drv, InlineNet(), robot_experiment(), champion_wire(), 1,
              TrialConfig(duration_cycles=6000, noise=0.1), OperatorEntry(lambda p: "0"), g)
