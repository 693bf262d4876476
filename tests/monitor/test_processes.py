"""Every process the live view starts (the rerun server and its child, the re-simulation
child) stops with the run, on SIGTERM, on Ctrl-C and on SIGKILL too."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import textwrap
import time
from pathlib import Path

import pytest

from ..coordinator.helpers import PY, REPO, env, free_port

pytestmark = pytest.mark.timeout(120)


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (children, grandchildren, ...), from /proc."""
    kids: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        kids.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = set(), [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


@pytest.mark.parametrize("sig", [
    pytest.param(signal.SIGTERM, marks=pytest.mark.slow),  # the path SIGINT takes
    signal.SIGINT,
    signal.SIGKILL], ids=["SIGTERM", "SIGINT", "SIGKILL"])
def test_a_stopped_run_leaves_no_viewer_process(tmp_path, sig):
    """SIGKILL too: the workers watch their parent's pid, the re-simulation child its
    stdin, the Rerun server its guard's pipe."""
    pytest.importorskip("mujoco")
    exp = tmp_path / "e.toml"
    exp.write_text(textwrap.dedent("""
        [experiment]
        name = "live-stop"
        [setup]
        builder = "locomotion"
        [evolution]
        pop_size = 6
        radius = 2
        budget = 100000
        window = 2
        [evaluator]
        kind = "sim"
        duration_cycles = 200
        """))
    port = free_port()
    p = subprocess.Popen([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--workers", "1",
                          "--out", str(tmp_path / "out"), "--quiet", "--rerun",
                          f"serve:{port}"], cwd=REPO, env=env(), stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    below: set[int] = set()
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:  # the server, the re-simulation child, the worker
            below = descendants(p.pid)
            lines = [cmdline(d) for d in below]
            if (any(f"{port}" in c and "rerun" in c for c in lines)
                    and any("viz_child" in c for c in lines)
                    and (tmp_path / "out" / "run.mcap").exists()):
                break
            assert p.poll() is None, p.stderr.read().decode()
            time.sleep(0.2)
        else:
            pytest.fail(f"the run's processes did not all start: {lines}")
        below |= descendants(p.pid)
        p.send_signal(sig)
        assert p.wait(timeout=60) in (0, 130, 143, -sig), p.stderr.read().decode()
        end = time.monotonic() + 10
        while time.monotonic() < end and any(alive(d) for d in below):
            time.sleep(0.1)
        left = {d: cmdline(d) for d in below if alive(d)}
        assert not left, left
    finally:
        # whatever failed above, nothing this test started outlives it
        if p.poll() is None:
            below |= descendants(p.pid)
        seen = {d: cmdline(d) for d in below}
        if p.poll() is None:
            p.kill()
            p.wait()
        for d, line in seen.items():
            if alive(d) and cmdline(d) == line:
                with contextlib.suppress(OSError):
                    os.kill(d, signal.SIGKILL)
