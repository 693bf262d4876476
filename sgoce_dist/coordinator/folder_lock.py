"""One coordinator per run folder: an advisory lock held while a run writes into it.

Two coordinators writing into one folder (``sgoce resume`` started twice on one log, or
two runs given the same ``--out``) would each write a log there and then overwrite each
other's champion and summary. ``flock`` locks are dropped by the kernel when their holder
exits, SIGKILL included, so a crashed coordinator never leaves a stale lock; the file
itself stays (removing it would let a third process lock a different inode).
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

LOCK_NAME = ".coordinator.lock"


class FolderBusy(RuntimeError):
    """Another live process holds the run folder."""


class FolderLock:
    """Holds ``folder``'s lock from construction (FolderBusy, naming the holder's pid, if
    another process holds it) until :meth:`release` or the end of a ``with`` block. The
    folder must exist. The descriptor is not inherited by child processes (workers)."""

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self._fd, 32, 0).decode("ascii", "replace").strip()
            self.release()
            raise FolderBusy(f"{folder} is in use by another coordinator (pid "
                             f"{holder or 'unknown'}); wait for it to finish, stop it, or "
                             "choose another --out") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self) -> None:
        """Drop the lock (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
