"""The guard stops its command when its parent's end of the pipe closes, and otherwise
ends with the command's status."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys

import pytest

from .helpers import PY, env, wait_for

pytestmark = pytest.mark.timeout(30)


def guarded(*cmd: str) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "sgoce_dist.coordinator.guard", "--", *cmd],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env(),
                            start_new_session=True)


def gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_the_command_and_its_children_stop_when_the_pipe_closes():
    # the command starts a child of its own (as rerun's wrapper does), one that ignores
    # SIGTERM, and prints both pids
    stubborn = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(60)"
    g = guarded(sys.executable, "-c", "import subprocess, os, sys, time; "
                f"c = subprocess.Popen([sys.executable, '-c', {stubborn!r}]); "
                "print(os.getpid(), c.pid, flush=True); time.sleep(60)")
    try:
        pids = [int(x) for x in g.stdout.readline().split()]
        assert len(pids) == 2 and not any(gone(p) for p in pids)
        g.stdin.close()          # what the parent's exit does, SIGKILL included
        assert g.wait(timeout=10) == -signal.SIGKILL   # it stops its group, itself last
        wait_for(lambda: all(gone(p) for p in pids), 10, "the command and its child to stop")
    finally:   # whatever failed, nothing of the group outlives the test
        with contextlib.suppress(ProcessLookupError):
            os.killpg(g.pid, signal.SIGKILL)
        g.wait()


def test_the_guard_ends_with_its_commands_status():
    g = guarded(sys.executable, "-c", "raise SystemExit(7)")
    assert g.wait(timeout=10) == 7
    g = guarded(sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGTERM)")
    assert g.wait(timeout=10) == 128 + signal.SIGTERM


def test_no_command_is_a_usage_error():
    r = subprocess.run([PY, "-m", "sgoce_dist.coordinator.guard"], env=env(),
                       capture_output=True, stdin=subprocess.DEVNULL, timeout=10)
    assert r.returncode == 2 and b"usage" in r.stderr
