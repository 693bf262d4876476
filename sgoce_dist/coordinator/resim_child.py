"""The live monitor's re-simulation child: ``python -m sgoce_dist.tools.viz_child`` with
msgpack on its pipes (see there why not ``multiprocessing``), started in its own session,
read by a daemon thread into a queue, and stopped with its pipe closed (then SIGTERM, then
SIGKILL). The coordinator's process never imports the simulator: the child does."""

from __future__ import annotations

import queue
import subprocess
import sys
import threading
from typing import Any

import msgpack


class ResimChild:
    """One re-simulation child process: :meth:`put` a request, :meth:`get` a reply (each a
    msgpack map; ``None`` once the child's output has ended), :meth:`stop` it."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sgoce_dist.tools.viz_child"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=None,
            start_new_session=True)
        self.replies: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True, name="sgoce-resim-reader").start()

    def _read(self) -> None:
        from .viz_data import messages

        try:
            for msg in messages(self.proc.stdout):
                self.replies.put(msg)
        except Exception as exc:  # pragma: no cover - broken pipe
            self.replies.put({"key": None, "fatal": f"reply stream: {exc!r}"})
        self.replies.put(None)

    def put(self, obj: Any) -> None:
        """Send one request (or ``None``: the child's signal to finish)."""
        self.proc.stdin.write(msgpack.packb(obj, use_bin_type=True))
        self.proc.stdin.flush()

    def get(self, timeout: float = 0.0) -> Any:
        """The next reply, waiting up to ``timeout`` s (0: not at all); ``queue.Empty`` if
        there is none yet."""
        return self.replies.get(timeout=timeout) if timeout > 0 else self.replies.get_nowait()

    def stop(self) -> None:
        """Ask the child to finish, then make sure it has (SIGTERM, SIGKILL)."""
        p = self.proc
        try:
            if p.poll() is None:
                self.put(None)
                p.stdin.close()
                p.wait(3)
        except (OSError, ValueError, subprocess.TimeoutExpired):
            pass
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(2)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
