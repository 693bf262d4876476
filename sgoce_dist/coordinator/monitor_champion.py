"""The monitor's champion views and the champion re-simulation (a mixin of
:class:`~.monitor.Monitor`).

At each champion change: its network at the cells' substrate positions (developed here,
with ``core``), its genome, and, from a re-simulation in a spawned child process
(:class:`~.resim_child.ResimChild`), its gait raster and its body in 3-D, with a check
that the re-simulated fitness is bit-identical to the logged one. The child
re-simulates one champion at a time; when champions change faster, only the latest
waiting one is re-simulated.
"""

from __future__ import annotations

import contextlib
import queue
import struct
from collections.abc import Mapping
from typing import Any

from . import viz_champion as C
from .resim_child import ResimChild


def same_bits(a: float, b: float) -> bool:
    """Bit-for-bit float equality (``-inf == -inf``; ``0.0`` and ``-0.0`` differ)."""
    return struct.pack("<d", float(a)) == struct.pack("<d", float(b))


class ChampionViews:
    """Champion cards and re-simulation; the attributes it uses are the Monitor's."""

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
