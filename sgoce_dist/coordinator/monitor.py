"""Live Rerun view of a run, fed by the coordinator's own log records.

The monitor consumes the same record stream as the MCAP log (``/run``, ``/request``,
``/result``, ``/event``, ``/worker``, ...; see :mod:`.log`): :meth:`Monitor.wrap` returns a
:class:`TeeLog` that the coordinator uses in place of its :class:`~.log.RunLog`, so the
coordinator needs no other hook, and the live view of a run and the view rebuilt from its
log afterwards (``sgoce inspect RUN.mcap --rerun ...``) are the same thing. Optionally
:meth:`Monitor.on_progress` takes the coordinator's progress dict (in-flight counts).

What it keeps: a mirror of every island's ring fitness (from ``init``/``replace``/
``migrate`` events), per-worker counters (results, failed results, deadline expiries),
the genome and seed of every requested evaluation until it is integrated, and the
champion (best integrated fitness, earliest on ties, and with re-evaluation only among
those evaluated often enough: the Evolver's rule; champions that
arrive by external migration are noted but not re-simulated, their seed is not ours).

What it shows (see :mod:`.viz_rerun` for the entity paths and the blueprint; the champion
views and the re-simulation are :mod:`.monitor_champion`):
best/median fitness per island, the rings, a progress panel, evaluations/s (run and per
worker, over a sliding window of record time), counts and failures, and at
each champion change its network at the cells' substrate positions (developed here, with
``core``), its genome, and -- from a re-simulation in a spawned child process
(:mod:`sgoce_dist.tools.viz_child` -> :mod:`sgoce_dist.sim.resim`) -- its gait raster
and its body in 3-D over the evaluation, with a check that the re-simulated fitness is
bit-identical to the logged one (the child is ``python -m sgoce_dist.tools.viz_child``,
msgpack on its pipes; see there why not ``multiprocessing``). This process never imports
``sgoce_dist.sim`` or MuJoCo: the child sends back plain msgpack-able data and the
drawing happens here. Without MuJoCo (the child cannot import it) the champion's body
and raster are skipped and the rest still works.

The child re-simulates one champion at a time; when champions change faster, only the
latest waiting one is re-simulated. A failure inside the monitor never stops the run
(logged once, then the monitor turns itself off).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import viz_rerun as V
from . import viz_run as R
from .monitor_champion import ChampionViews
from .resim_child import ResimChild
from .runstate import RunState
from .teelog import TeeLog

log = logging.getLogger("sgoce.monitor")


class Monitor(ChampionViews):
    """Rerun monitor of one run (module docstring).

    Args:
        sink: a ``--rerun`` spec (``save:PATH.rrd``, ``grpc[:URL]``, ``serve[:ADDR]``,
            ``memory``, ``off``) or an open :class:`~.viz_rerun.Sink`.
        resim: re-simulate champions in a child process (needs MuJoCo there).
        interval_s: seconds (of record time) between two updates of the run views.
        close_timeout: seconds :meth:`close` waits for the last champion's re-simulation.
        recording_id: Rerun recording id (default: the run name from ``/run``).
    """

    def __init__(self, sink: str | V.Sink = "memory", *, resim: bool = True,
                 interval_s: float = 1.0, close_timeout: float = 60.0,
                 recording_id: str | None = None, app_id: str = "sgoce") -> None:
        self._sink_spec, self._app_id, self._rid = sink, app_id, recording_id
        if not isinstance(sink, V.Sink):
            V.parse_sink(str(sink))  # a bad spec fails here, before the run starts
        self.sink: V.Sink | None = sink if isinstance(sink, V.Sink) else None
        self.resim_enabled = resim
        self.interval_ns = int(interval_s * 1e9)
        self.close_timeout = close_timeout
        self.state = RunState()    # what the records say (the reducer inspect uses too)
        self._other_islands: set[int] = set()  # islands of other coordinators seen
        self._windows: dict[str, R.RateWindow] = {}   # evaluations/s per worker
        self._event_at: int | None = None  # the event number views are stamped at, if not now
        self.progress: dict = {}
        self._t = 0                # latest record time (ns)
        self._t_tick = None        # record time of the last run-view update
        self._rate = R.RateWindow()  # the run's evaluations/s (integrated)
        self._finished = False
        self._dirty_champion = False
        self._shown_champion: int | None = None
        self._spec = None          # built experiment (network development), or False
        # re-simulation child
        self._child: ResimChild | None = None
        self._inflight: dict | None = None
        self._waiting: dict | None = None
        self.resim_results: list[dict] = []   # (for tests) champion checks done
        self.failed = False
        self.closed = False

    # the state's parts the views read (RunState: one reducer for every reader)
    header = property(lambda self: self.state.header)
    experiment = property(lambda self: self.state.experiment)
    n_islands = property(lambda self: self.state.n_islands)
    pop_size = property(lambda self: self.state.pop_size)
    island_base = property(lambda self: self.state.island_base)
    integrated = property(lambda self: self.state.integrated)
    best = property(lambda self: self.state.best)
    champion = property(lambda self: self.state.champion)
    workers = property(lambda self: self.state.workers)
    rings = property(lambda self: self.state.rings())

    # ------------------------------------------------------------------- plumbing
    def wrap(self, runlog: Any) -> TeeLog:
        """A log object for the coordinator: writes to ``runlog`` and feeds this monitor."""
        return TeeLog(runlog, self)

    def _open(self) -> None:
        if self.sink is None:
            rid = self._rid or (self.header or {}).get("run")
            self.sink = V.Sink(str(self._sink_spec), app_id=self._app_id, recording_id=rid,
                               blueprint=V.blueprint(self.n_islands,
                                                     island_base=self.island_base))
        R.style_series(self.sink.rec, self.n_islands, self.island_base)

    @property
    def rec(self) -> Any:
        if self.sink is None:
            self._open()
        return self.sink.rec  # type: ignore[union-attr]

    def _set_time(self, cycle: bool = False) -> None:
        r = self.rec
        r.set_time("event", sequence=self.integrated if self._event_at is None
                   else self._event_at)
        r.set_time("time", timestamp=np.datetime64(int(self._t), "ns"))
        if cycle:
            r.set_time("cycle", sequence=0)
        else:
            r.disable_timeline("cycle")

    # -------------------------------------------------------------------- records
    def write(self, topic: str, obj: Mapping, t_ns: int | None = None) -> None:
        """Take one log record (the :class:`~.log.RunLog.write` signature)."""
        if self.failed or self.closed:
            return
        self._t = time.time_ns() if t_ns is None else int(t_ns)
        try:
            self._record(topic, obj)
            self.poll()
        except Exception as exc:  # never break the run
            self.failed = True
            log.warning("monitor disabled after an error: %r", exc, exc_info=True)

    def _record(self, topic: str, m: Mapping) -> None:
        for h in self.state.apply(topic, m, self._t):
            if h.kind == "champion":
                self._dirty_champion = True
            elif h.kind == "immigrant_best":
                self._text(f"champion by immigration into island {h.data.get('island_to')}: "
                           f"fitness {float(h.data['fitness']):.6g} (evaluated elsewhere, not "
                           "re-simulated)")
        if topic == "/failure":
            self._text(f"eval {m.get('eval_id')} failed after {m.get('attempts')} attempts: "
                       f"{m.get('reason')}", "WARN")
        elif topic == "/worker" and m.get("event") != "deadline":
            wid, ev = str(m.get("worker", "")), m.get("event")
            if ev == "joined":
                self._windows[wid] = R.RateWindow()  # a rejoining worker's rate starts afresh
            self._text(f"worker {wid} {ev}" + (f" ({m.get('kind')}, {m.get('slots')} slots)"
                                               if ev == "joined" else ""))
        elif topic == "/run":
            self._header(m)
        elif topic == "/migration":
            self._island_seen(m.get("src_island"), m.get("dst_island"))
            self._text(f"migration {m.get('direction')}: island {m.get('src_island')} -> "
                       f"{m.get('dst_island')} ({len(m.get('migrants', []))} migrants)")
        elif topic == "/summary":
            self._finished = bool(m.get("done", True))
            self.tick(force=True)
            self._text(f"run ended: {m.get('integrated')} evaluations, champion fitness "
                       f"{m.get('champion_fitness')}")
        if self._t_tick is not None and self._t < self._t_tick:
            self._t_tick = self._t  # older records (a resumed log's prefix): their own clock
        if self._t_tick is None or self._t - self._t_tick >= self.interval_ns:
            self.tick()

    def _header(self, m: Mapping) -> None:
        if self.sink is None:
            self._open()
        self._text(f"run {m.get('run')} (coordinator {m.get('coordinator')}): seed "
                   f"{m.get('seed')}, budget {m.get('budget')}, {m.get('mode')} mode, "
                   f"{self.n_islands} island(s) of {self.pop_size}")

    def _island_seen(self, *islands: Any) -> None:
        """Another coordinator's island (a migration's end): add its tab to the layout, so
        that a recording the run's coordinators share shows every island's ring."""
        own = range(self.island_base, self.island_base + self.n_islands)
        new = {int(i) for i in islands if isinstance(i, int) and i >= 0} - set(own)
        if new - self._other_islands and self.sink is not None:
            self._other_islands |= new
            self.sink.rec.send_blueprint(V.blueprint(
                self.n_islands, island_base=self.island_base,
                islands=sorted(set(own) | self._other_islands)))

    def _text(self, text: str, level: str = "INFO") -> None:
        if self.sink is None and self.header is None:
            return
        self._set_time()
        R.log_text(self.rec, text, level)

    def on_progress(self, d: Mapping) -> None:
        """Take the coordinator's progress dict (``Coordinator._progress_dict``)."""
        if self.failed or self.closed:
            return
        try:
            self.progress = dict(d)
            self.poll()
        except Exception as exc:
            self.failed = True
            log.warning("monitor disabled after an error: %r", exc)

    def chain_progress(self, show: Any = None) -> Any:
        """A progress callback for the coordinator: ``show(d)`` (if any), then this."""
        def both(d: Mapping) -> None:
            if show is not None:
                show(d)
            self.on_progress(d)

        return both

    # ---------------------------------------------------------------------- views
    def tick(self, force: bool = False) -> None:
        """Update the run views (and show a new champion)."""
        if self.header is None:
            return
        t = self._t
        self._set_time()
        rec = self.rec
        R.log_rings(rec, self.rings, self.island_base)
        self._rate.add(t, self.integrated)
        rates = {}
        for wid, w in self.workers.items():
            win = self._windows.setdefault(wid, R.RateWindow())
            win.add(t, w.results)
            if wid:
                rates[wid] = win.rate if w.alive else 0.0
        R.log_rates(rec, self._rate.rate, rates)
        st = self.state
        totals = {"failures": st.failures, "rejections": st.rejections_total,
                  "dropped": st.dropped, "results": st.results, "integrated": st.integrated}
        for k in ("in_flight", "reissued", "workers"):
            if k in self.progress:
                totals[k] = self.progress[k]
        R.log_totals(rec, totals, {wid: w.failed + w.deadlines
                                   for wid, w in self.workers.items() if wid})
        R.log_progress(rec, self._progress_text())
        self._t_tick = t
        if self._dirty_champion:
            self._dirty_champion = False
            self._show_champion(self.champion)

    def _progress_text(self) -> str:
        h, p = self.header or {}, self.progress
        budget = p.get("budget_events", h.get("budget"))
        initial = self.pop_size * self.n_islands
        planned = p.get("evaluations_planned")
        if planned is None and budget is not None:
            planned = initial + int(budget)
        return R.progress_text(self.integrated, planned, budget, initial, self._rate.rate,
                               self.best, p.get("workers"), p.get("in_flight"),
                               finished=self._finished)

    # --------------------------------------------------------------------- close
    def close(self) -> None:
        """Final update, wait for the last champion's re-simulation, close the sink."""
        if self.closed:
            return
        try:
            if not self.failed:
                if self._dirty_champion or self.header is not None:
                    self.tick(force=True)
                t_end = time.monotonic() + self.close_timeout
                while self._inflight is not None and time.monotonic() < t_end:
                    self.poll(timeout=min(0.5, max(0.01, t_end - time.monotonic())))
                if self._inflight is not None:
                    log.warning("monitor: champion re-simulation still running at close")
        except Exception as exc:
            log.warning("monitor close: %r", exc)
        finally:
            self.closed = True
            if self._child is not None:
                self._child.stop()
            if self.sink is not None:
                self.sink.close()
