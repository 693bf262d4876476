"""Migration between coordinators' islands (the ring of islands across a cluster).

A mixin of :class:`~.node.Coordinator`: local island ``i`` is global island
``island_base + i``; every ``migrate_every`` offspring integrated here, the last local
island sends :meth:`Evolver.emigrants` to global island ``migrate_to`` over
``sgoce/<run>/migrants/<g>``. It uses the coordinator's ``evolver``, ``log``, ``run``,
``cid``, ``_session``, ``_block``, ``_reject`` and ``_offspring_integrated``.
"""

from __future__ import annotations

from .. import protocol as P


class Migration:
    """Sending and receiving migrants; both are logged, and replayed on resume."""

    def _maybe_emigrate(self) -> None:
        if self.migrate_to is None or not self.migrate_every or self._session is None:
            return
        if self._offspring_integrated() < self._next_emigration:
            return
        self._next_emigration += self.migrate_every
        src = self.n_islands - 1
        migrants = self.evolver.emigrants(src)
        msg = P.make_migrants(self.run, self.cid, self.island_base + src, int(self.migrate_to),
                              [{"genome": m["genome"], "fitness": float(m["fitness"])}
                               for m in migrants])
        self._session.put(P.key_migrants(self.run, int(self.migrate_to)), P.pack(msg),
                          congestion_control=self._block)
        if self.log:
            self.log.write("/migration", {"direction": "out", "src_island": msg["src_island"],
                                          "dst_island": msg["dst_island"],
                                          "coordinator": self.cid, "local_island": src,
                                          "migrants": msg["migrants"]})

    def _immigrate(self, m: dict, replaying: bool = False) -> None:
        local = int(m["dst_island"]) - self.island_base
        events = self.evolver.immigrate(local, [{"genome": x["genome"],
                                                 "fitness": float(x["fitness"]),
                                                 "island": m["src_island"]}
                                                for x in m["migrants"]])
        if self.log:
            self.log.write("/migration", {"direction": "in", "src_island": m["src_island"],
                                          "dst_island": m["dst_island"],
                                          "coordinator": m.get("coord", m.get("coordinator")),
                                          "migrants": m["migrants"], "events": events or []})

    def _handle_migrants(self, data: bytes) -> None:
        msg = P.decode(data, "migrants", run=self.run)
        if not msg:
            self._reject(msg, "migrants")
            return
        if msg["coord"] == self.cid:
            return
        if not 0 <= msg["dst_island"] - self.island_base < self.n_islands:
            return
        try:
            self._immigrate(msg)
        except Exception as e:
            self._reject(P.Rejection("migrants_refused", f"migrants: {e}"[:300]), msg["coord"])
