"""``python -m sgoce_dist.coordinator.guard -- CMD ...``: run ``CMD`` until the parent goes.

A helper program the coordinator starts (the live view's Rerun server) cannot watch its
parent itself. The guard runs it as a child and holds the read end of a pipe on its stdin
whose write end only the parent holds: when the parent exits, however it exits (SIGKILL
included), the pipe reaches end of file and the guard stops its whole process group
(SIGTERM, then SIGKILL after ``GRACE_S``). The parent starts the guard in a session of its
own, so that group is the guard, ``CMD`` and whatever ``CMD`` starts. The guard exits with
``CMD``'s status when ``CMD`` ends first.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

GRACE_S = 5.0


def _stop_group(child: subprocess.Popen, stopping: threading.Event) -> None:
    """SIGTERM to this process group but the guard, then, once ``CMD`` has ended or after
    ``GRACE_S``, SIGKILL to what is left of it (what ``CMD`` started too) and the guard."""
    stopping.set()   # CMD's end no longer ends the guard before that SIGKILL
    signal.signal(signal.SIGTERM, signal.SIG_IGN)   # the guard outlives its own signal
    group = os.getpgid(0)
    os.killpg(group, signal.SIGTERM)
    end = time.monotonic() + GRACE_S
    while time.monotonic() < end and child.poll() is None:
        time.sleep(0.05)
    os.killpg(group, signal.SIGKILL)   # the guard too: nothing of the group is left


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--"]:
        argv = argv[1:]
    if not argv:
        print("usage: python -m sgoce_dist.coordinator.guard -- CMD [ARGS...]",
              file=sys.stderr)
        return 2
    child = subprocess.Popen(argv, stdin=subprocess.DEVNULL)
    stopping = threading.Event()

    def reap() -> None:   # CMD ended first: the guard ends with its status
        rc = child.wait()
        if not stopping.is_set():
            os._exit(rc if rc >= 0 else 128 - rc)

    threading.Thread(target=reap, daemon=True, name="sgoce-guard-reap").start()
    try:
        while os.read(0, 4096):   # the parent writes nothing: this waits for its end
            pass
    except OSError:
        pass
    _stop_group(child, stopping)
    return 0


if __name__ == "__main__":
    sys.exit(main())
