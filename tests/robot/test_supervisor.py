"""The supervisor process: a stopped (SIGSTOP) or killed endpoint still ends in the safe
pose, sent from another process within one period of the missed tick."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest

from sgoce_dist.robot.calibration import Calibration
from sgoce_dist.robot.emulator import Emulator
from tests.coordinator.helpers import PY, REPO, env, wait_for

pytestmark = pytest.mark.timeout(90)
SAFE = list(Calibration().safe_pulses())


def safe_poses(emu: Emulator) -> list[float]:
    """Times of every complete safe-pose line the emulator read."""
    out = []
    for i in range(0, len(emu.received) - 11, 12):
        if [m.pulse for m in emu.received[i:i + 12]] == SAFE:
            out.append(emu.received_at[i])
    return out


def test_a_stopped_then_killed_endpoint_is_put_in_the_safe_pose():
    with Emulator(inputs=lambda: {"VA": 0, "VB": 0, "A": 1, "B": 1}) as emu:
        p = subprocess.Popen([PY, "-m", "tests.robot.trial_proc", emu.port], env=env(),
                             cwd=REPO, stdout=subprocess.PIPE, text=True)
        try:
            sup = int(p.stdout.readline().split()[1])
            wait_for(lambda: len(emu.received) > 12 * 100, 30, "the trial to tick")
            os.kill(p.pid, signal.SIGSTOP)           # the whole endpoint process
            n = len(emu.received)
            wait_for(lambda: safe_poses(emu) and emu.cancels, 5, "the supervisor's safe pose")
            last = max(t for t, m in zip(emu.received_at[:n], emu.received[:n], strict=True))
            # within one period of the missed tick, + the pty's delay and a wake-up that a
            # loaded machine may defer (15.8 ms seen with other jobs on the 2 cores)
            assert safe_poses(emu)[-1] - (last + 0.01) < 0.01 + 0.01
            # killed while stopped: the supervisor sends the safe pose again and exits
            k = len(safe_poses(emu))
            os.kill(p.pid, signal.SIGKILL)
            p.wait(5)
            wait_for(lambda: len(safe_poses(emu)) > k, 5, "the safe pose after the kill")
            stat = Path(f"/proc/{sup}/stat")
            wait_for(lambda: not stat.exists() or stat.read_text().split()[2] == "Z", 5,
                     "the supervisor to exit")
        finally:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
                p.kill()
                p.wait(5)
