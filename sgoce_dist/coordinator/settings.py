"""The coordinator's runtime settings: one frozen dataclass, one set of defaults.

Every entry point takes its defaults from here: ``sgoce evolve``'s flags
(:func:`.launch.add_runtime_args`), :class:`.node.Coordinator`, the scheduler and the
benchmarks, so a run configured nowhere behaves the same whichever way it was started.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RuntimeConfig:
    """How the coordinator schedules, waits and records (not what it evolves).

    Attributes:
        deadline_s: seconds an attempt may take before it is re-issued.
        max_attempts: attempts per evaluation before it is recorded as failed.
        depth: evaluations in flight per worker slot at first (a worker evaluates a
            request's items as one batch: deeper = bigger simulator batches); it adapts
            upwards to hide the round trip, up to ``max_depth``.
        max_depth: the most evaluations in flight per slot.
        batch_max: the most evaluations in one request message.
        topup: a worker with attempts in flight gets more once this share of its credits
            is free (but before any of its slots would wait): fewer, bigger requests.
            0 = top up every freed credit at once.
        min_workers: workers to wait for before dispatching the first evaluation.
        lease_ms: Zenoh transport lease (a hung peer is seen after it); None = Zenoh's.
        snapshot_s: seconds between two population snapshots in the log.
        snapshot_every: results integrated between two snapshots at most, whatever the
            time (a resume replays the results after the last snapshot: at most this many).
        flush_s: seconds between two log flushes (at most this much is lost to a crash).
        progress_s: seconds between two progress reports.
    """

    deadline_s: float = 60.0
    max_attempts: int = 3
    depth: int = 8
    max_depth: int = 64
    batch_max: int = 64
    topup: float = 0.25
    min_workers: int = 0
    lease_ms: int | None = None
    snapshot_s: float = 10.0
    snapshot_every: int = 2000
    flush_s: float = 1.0
    progress_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.deadline_s > 0:
            raise ValueError(f"deadline must be > 0 s, got {self.deadline_s!r}")
        for name in ("max_attempts", "depth", "max_depth", "batch_max", "snapshot_every"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not 0.0 <= self.topup <= 1.0:
            raise ValueError(f"topup must be in [0, 1], got {self.topup!r}")
        if not isinstance(self.min_workers, int) or self.min_workers < 0:
            raise ValueError(f"min_workers must be an integer >= 0, got {self.min_workers!r}")
        if self.lease_ms is not None and not self.lease_ms > 0:
            raise ValueError(f"lease_ms must be > 0, got {self.lease_ms!r}")
        for name in ("snapshot_s", "flush_s", "progress_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0 s, got {getattr(self, name)!r}")


DEFAULTS = RuntimeConfig()
