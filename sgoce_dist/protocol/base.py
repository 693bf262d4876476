"""Protocol versions, message size limits and rejections (a refused message)."""

from __future__ import annotations

import logging
import threading
from collections import Counter
from dataclasses import dataclass

log = logging.getLogger("sgoce.protocol")

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 2  # 1.2: results may carry trace/info; robot e-stop and gate
VERSION = (PROTOCOL_MAJOR, PROTOCOL_MINOR)

# ---------------------------------------------------------------- size limits (bytes)
MAX_REQUEST_BYTES = 16 * 1024 * 1024
MAX_RESULT_BYTES = 4 * 1024 * 1024
MAX_CONFIG_BYTES = 4 * 1024 * 1024
MAX_MIGRANTS_BYTES = 8 * 1024 * 1024
MAX_ITEMS = 4096            # evaluations per request/result message
MAX_TERMS = 64              # fitness terms per result
MAX_GENOME_DEPTH = 16       # nesting depth of a genome wire form
MAX_TRACE_BYTES = 2 * 1024 * 1024  # a result's optional trace (a robot's own record)
MAX_INFO = 16                       # entries of a result's optional info map

MSG_LIMITS = {
    "eval_req": MAX_REQUEST_BYTES,
    "eval_res": MAX_RESULT_BYTES,
    "eval_nack": MAX_RESULT_BYTES,
    "config": MAX_CONFIG_BYTES,
    "migrants": MAX_MIGRANTS_BYTES,
    "estop": 4096,
    "gate": 4096,
}
MAX_ANY_BYTES = max(MSG_LIMITS.values())


# ---------------------------------------------------------------- rejections
@dataclass(frozen=True)
class Rejection:
    """A message that was refused; ``reason`` is a short category used as counter key."""

    reason: str
    detail: str

    def __bool__(self) -> bool:  # a Rejection is falsy so that `if msg:` reads naturally
        return False


class RejectionCounter:
    """Thread-safe counts of rejected messages by category, with a rate-limited log."""

    def __init__(self, logger: logging.Logger | None = None, where: str = ""):
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._log = logger or log
        self._where = where

    def add(self, rej: Rejection, source: str = "") -> None:
        with self._lock:
            self.counts[rej.reason] += 1
            n = self.counts[rej.reason]
        if n <= 20 or n % 1000 == 0:
            self._log.warning("%srejected message (%s, #%d)%s: %s", self._where, rej.reason, n,
                              f" from {source}" if source else "", rej.detail)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        with self._lock:
            return dict(self.counts)
