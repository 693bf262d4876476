"""A fake coordinator process for the robot tests: ``python -m tests.robot.coord_proc PORT
RUN CYCLES`` sends one long trial to the first robot it sees, prints ``sent``, and waits
(the test kills it)."""

from __future__ import annotations

import sys
import time

from tests.robot.bus import FakeCoordinator
from tests.robot.helpers import champion_wire, robot_experiment

if __name__ == "__main__":
    port, run, cycles = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    c = FakeCoordinator(port, run, robot_experiment(duration_cycles=cycles))
    rid = c.robots()[0]
    c.send(rid, champion_wire())
    print("sent", rid, flush=True)
    time.sleep(600)
