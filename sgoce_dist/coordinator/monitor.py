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

What it shows (see :mod:`.viz_rerun` for the entity paths and the blueprint):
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

import contextlib
import logging
import queue
import struct
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import viz_champion as C
from . import viz_rerun as V
from . import viz_run as R
from .resim_child import ResimChild
from .runstate import RunState
from .teelog import TeeLog

log = logging.getLogger("sgoce.monitor")


def same_bits(a: float, b: float) -> bool:
    """Bit-for-bit float equality (``-inf == -inf``; ``0.0`` and ``-0.0`` differ)."""
    return struct.pack("<d", float(a)) == struct.pack("<d", float(b))


class Monitor:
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

    def _built(self) -> Any:
        if self._spec is None:
            try:
                from ..core.runner import experiment_spec

                self._spec = experiment_spec(self.experiment or {})
            except Exception as exc:
                self._spec = False
                self._text(f"no network view: the experiment does not build ({exc})", "WARN")
        return self._spec or None

    @contextlib.contextmanager
    def _at_champion(self, ch: Mapping) -> Any:
        """Stamp what is logged inside at the event (and time) the champion was found, so
        every card of one champion shares one time and the latest written wins."""
        saved = self._event_at, self._t
        self._event_at, self._t = ch.get("event", self.integrated), ch.get("t", self._t)
        try:
            self._set_time(cycle=True)
            yield
        finally:
            self._event_at, self._t = saved
            self._set_time()

    def _show_champion(self, ch: dict | None) -> None:
        if ch is None or ch["eval_id"] == self._shown_champion:
            return
        self._shown_champion = ch["eval_id"]
        self._text(f"new champion: eval {ch['eval_id']} (island {ch['island']}), fitness "
                   f"{ch['fitness']:.6g}")
        with self._at_champion(ch):
            self._champion_views(ch)

    def _champion_views(self, ch: dict) -> None:
        rec = self.rec
        info = dict(ch)
        spec = self._built()
        if spec is not None and "genome" in ch:
            try:
                from ..core.tree import Genome

                g = Genome.from_wire(ch["genome"])
                info["genome_text"] = g.to_text()
                net = spec.develop(g).network
                info["network_size"] = (f"{net.n_neurons} neurons, {net.n_inputs} sensors, "
                                        f"{net.n_connections} connections")
                C.log_network(rec, net.to_wire())
            except Exception as exc:
                info["network_size"] = f"development failed: {exc}"
        resim = (self.resim_enabled and "genome" in ch
                 and (self.experiment or {}).get("evaluator", {}).get("kind") == "sim")
        C.log_champion_info(rec, {**info, "resim_pending": resim})
        ch["info"] = info
        if resim:
            self._request_resim(ch)

    # ------------------------------------------------------------ re-simulation
    def prestart(self, experiment: Mapping) -> None:
        """Start the re-simulation child now if ``experiment`` is a sim experiment.

        Call it before the coordinator opens its Zenoh session: the child is then
        started (fork + exec) before any Zenoh thread exists (docs/runtime.md hygiene).
        """
        kind = (experiment.get("evaluator") or {}).get("kind")
        if self.resim_enabled and kind == "sim" and self._child is None:
            self._child = ResimChild()

    def _request_resim(self, ch: dict) -> None:
        if self._child is None:
            self._child = ResimChild()
        if self._inflight is None:
            self._send(ch)
        else:
            self._waiting = ch

    def _send(self, ch: dict) -> None:
        self._inflight = ch
        self._child.put({"key": ch["eval_id"], "experiment": self.experiment,
                   "genome": ch["genome"], "seed": ch["seed"]})

    def poll(self, timeout: float = 0.0) -> bool:
        """Handle a finished re-simulation, if any; True if one was handled."""
        if self._child is None or self._inflight is None:
            return False
        try:
            msg = self._child.get(timeout)
        except queue.Empty:
            return False
        ch, self._inflight = self._inflight, None
        if msg is None:
            self._text("re-simulation process ended: champion body and raster stop", "ERROR")
            self._waiting, self.resim_enabled = None, False
            return True
        if "fatal" in msg:
            self.resim_enabled = False
            self._waiting = None
            self._text(f"no re-simulation on this machine ({msg['fatal']}): champion body "
                       "and raster not shown", "WARN")
            return True
        if "error" in msg:
            self._text(f"re-simulation of eval {msg.get('key')} failed: {msg['error']}",
                       "ERROR")
        else:
            self._show_resim(ch, msg["result"])
        if self._waiting is not None:
            nxt, self._waiting = self._waiting, None
            self._send(nxt)
        return True

    def _show_resim(self, ch: dict, res: Mapping) -> None:
        logged = ch.get("logged_fitness", ch["fitness"])
        same = same_bits(res["fitness"], logged)
        self.resim_results.append({"eval_id": ch["eval_id"], "logged": logged,
                                   "resim": res["fitness"], "identical": same})
        if not same:
            self._text(f"re-simulation of eval {ch['eval_id']} gives {res['fitness']!r}, "
                       f"logged {logged!r} (versions here: {res.get('versions')})", "ERROR")
        rec = self.rec
        with self._at_champion(ch):  # the same stamp as its first card, which this replaces
            info = {**ch.get("info", ch), "resim_fitness": res["fitness"], "identical": same}
            info.pop("info", None)
            C.log_champion_info(rec, info)
            envs = res.get("envs") or []
            if envs:
                C.log_raster(rec, envs[0]["trace"])
                if "poses" in envs[0] and "body" in res:
                    C.log_body(rec, envs[0], res["body"],
                               {"event": self.integrated, "time": self._t})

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
