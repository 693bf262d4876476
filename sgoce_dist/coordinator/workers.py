"""What the coordinator knows about each worker, and the pure rules that change it.

No Zenoh, no log, no clock of its own: every function takes ``now`` (monotonic seconds)
and returns what happened, so the scheduler's fault handling is unit-tested with an
injected clock (``tests/coordinator/test_worker_health.py``) and the coordinator only
logs the outcome.

- **Credits**: a worker may hold ``slots * d`` attempts in flight; ``d`` starts at
  ``depth`` and adapts to ``depth + ceil(overhead / eval_time)`` (capped at
  ``max_depth``) from moving averages of the evaluation time the worker reports and of
  the round trip minus the time it held the request (:func:`adapt_depth`).
- **Incidents** (:func:`record_incident`): an attempt lost to a deadline, a nack or an
  invalid result. Losses within one deadline of the first are one incident (a stall of a
  worker holding many items). After each, no new work for ``min(deadline, 5 s)``; after
  ``quarantine_after`` incidents without a valid result in between, none for
  ``quarantine_s`` -- unless nobody else could serve.
- **A valid result** (:func:`record_valid`), even a late duplicate, forgives everything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class HealthPolicy:
    """The constants of the rules (``deadline_s`` is the coordinator's ``--deadline``)."""

    deadline_s: float = 60.0
    depth: int = 2
    max_depth: int = 64
    rest_s: float = 5.0           # no new work after an incident: min(deadline, rest_s)
    quarantine_after: int = 3     # incidents without a valid result in between
    quarantine_s: float = 60.0


@dataclass
class WorkerState:
    """One worker process, by its address ``wid`` (see ``docs/runtime.md``)."""

    wid: str
    kind: str
    slots: int
    credits: int
    token: str = ""              # the liveliness key it was admitted with
    outstanding: dict[tuple[int, int], float] = field(default_factory=dict)  # -> deadline
    penalty_until: float = 0.0
    n_results: int = 0
    alive: bool = True
    ewma_eval: float = 0.0       # seconds per evaluation (worker side)
    ewma_overhead: float = 0.0   # round trip minus time held by the worker
    expired_streak: int = 0      # incidents since the last valid result
    incident_until: float = 0.0  # losses before this belong to the current incident
    quarantined: bool = False
    leaving: bool = False        # it said it is shutting down: no new work

    def free(self, now: float) -> int:
        """Credits it can take now (0 while resting, quarantined, leaving or gone)."""
        if not self.alive or self.leaving or now < self.penalty_until:
            return 0
        return self.credits - len(self.outstanding)

    def wants(self, now: float, topup: float) -> int:
        """Credits worth a request now: all free ones when it is idle, else none until
        ``topup`` of its credits are free (fewer messages, bigger batches), but never so
        late that a slot would wait: at most ``credits - slots`` may be free."""
        free = self.free(now)
        if free <= 0 or not self.outstanding:
            return max(0, free)
        need = max(1, min(int(topup * self.credits), self.credits - self.slots))
        return free if free >= need else 0


def new_worker(wid: str, kind: str, slots: int, token: str, policy: HealthPolicy
               ) -> WorkerState:
    return WorkerState(wid, kind, slots, slots * policy.depth, token=token)


def record_incident(w: WorkerState, others_available: bool, now: float,
                    policy: HealthPolicy) -> bool:
    """``w`` lost an attempt; True when this puts it into quarantine (it was not)."""
    if now >= w.incident_until:
        w.expired_streak += 1
        w.incident_until = now + policy.deadline_s
    if w.expired_streak >= policy.quarantine_after and others_available:
        w.penalty_until = now + policy.quarantine_s
        newly = not w.quarantined
        w.quarantined = True
        return newly
    w.penalty_until = max(w.penalty_until, now + min(policy.deadline_s, policy.rest_s))
    return False


def record_valid(w: WorkerState) -> bool:
    """``w`` sent a valid result; True when this lifts its quarantine."""
    lifted = w.quarantined
    w.expired_streak = 0
    w.penalty_until = 0.0
    w.incident_until = 0.0
    w.quarantined = False
    return lifted


def adapt_depth(w: WorkerState, rtt: float, t_recv: float, t_start: float, t_end: float,
                policy: HealthPolicy) -> None:
    """Update ``w``'s averages and credits from one result that took ``rtt`` seconds
    (measured here) and the worker's own timings. These are only claims: each is clamped
    into the round trip, so absurd values (finite but huge, reversed) can neither overflow
    the averages nor push the depth beyond what the round trip allows."""
    rtt = max(0.0, rtt)
    held = min(rtt, max(0.0, t_end - t_recv))
    eval_t = min(max(rtt, 1e-6), max(1e-6, t_end - t_start))
    a = 0.1 if w.n_results > 1 else 1.0
    w.ewma_eval += a * (eval_t - w.ewma_eval)
    w.ewma_overhead += a * ((rtt - held) - w.ewma_overhead)
    ratio = w.ewma_overhead / max(w.ewma_eval, 1e-6)
    d = policy.depth + (math.ceil(ratio) if math.isfinite(ratio) else policy.max_depth)
    w.credits = w.slots * min(policy.max_depth, d)
