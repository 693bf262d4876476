"""The coordinator's log with a live monitor on it: :class:`TeeLog` writes each record to
the MCAP log and hands it to a :class:`~.monitor.Monitor`; :func:`feed_log` hands a logged
run's records to one afterwards (``sgoce inspect RUN.mcap --rerun``)."""

from __future__ import annotations

import logging
import time
from typing import Any

from .log import unpack

log = logging.getLogger("sgoce.monitor")


class TeeLog:
    """A :class:`~.log.RunLog` stand-in that also feeds a :class:`Monitor`."""

    def __init__(self, runlog: Any, monitor: Any) -> None:
        self.runlog, self.monitor = runlog, monitor

    def __getattr__(self, name: str) -> Any:
        return getattr(self.runlog, name)

    def write(self, topic: str, obj: dict | bytes, t_ns: int | None = None) -> None:
        t = time.time_ns() if t_ns is None else t_ns
        if self.runlog is not None:
            self.runlog.write(topic, obj, t_ns=t)
        self.monitor.write(topic, unpack(obj), t)   # a record may come packed already

    def copy(self, records: list) -> None:
        """A resumed run's copied prefix: the monitor sees it (decoded) as it would have
        live, the log copies it in the background (:meth:`.log.RunLog.copy`)."""
        records = list(records)
        for topic, m, t in records:
            self.monitor.write(topic, unpack(m), time.time_ns() if t is None else t)
        if self.runlog is not None:
            self.runlog.copy(records)

    def maybe_flush(self) -> None:
        if self.runlog is not None:
            self.runlog.maybe_flush()
        if not (self.monitor.failed or self.monitor.closed):
            try:
                self.monitor.poll()
            except Exception as exc:
                self.monitor.failed = True
                log.warning("monitor disabled after an error: %r", exc)

    def flush(self) -> None:
        if self.runlog is not None:
            self.runlog.flush()

    def close(self) -> None:
        try:
            if self.runlog is not None:
                self.runlog.close()
        finally:
            self.monitor.close()


def feed_log(monitor: Any, path: str, progress: Any = None) -> int:
    """Feed a logged run's records to ``monitor`` (the post-hoc view); returns records."""
    from .log import read_log

    n = 0
    for topic, obj, t in read_log(path):
        monitor.write(topic, obj, t)
        n += 1
        if progress is not None:
            progress(topic, obj)
    return n
