"""A minimal coordinator for robot tests: it speaks the protocol directly over Zenoh."""

from __future__ import annotations

import queue
import time
from typing import Any

import zenoh

from sgoce_dist import protocol as P


class FakeCoordinator:
    """Serves one experiment config, sends eval requests, collects results and nacks."""

    def __init__(self, port: int, run: str, experiment: dict, cid: str = "c-test",
                 connect: bool = False, extra: dict | None = None, mode: str = "peer"):
        self.run, self.cid, self.experiment = run, cid, experiment
        self.hash = P.config_hash(experiment)
        ep = [f"tcp/127.0.0.1:{port}"]
        cfg = P.zenoh_config(listen=None if connect else ep, connect=ep if connect else None,
                             mode=mode, extra=extra)
        self.session = zenoh.open(cfg)
        self.inbox: queue.Queue = queue.Queue()
        self.token = self.session.liveliness().declare_token(
            P.key_alive_coordinator(run, cid))
        self.sub = self.session.declare_subscriber(
            P.key_results(run, cid), lambda s: self.inbox.put(bytes(s.payload.to_bytes())))
        self.qbl = self.session.declare_queryable(P.key_config(run, self.hash), self._config)

    def serve(self, experiment: dict) -> None:
        """Serve (and send requests for) another experiment from now on."""
        self.qbl.undeclare()
        self.experiment, self.hash = experiment, P.config_hash(experiment)
        self.qbl = self.session.declare_queryable(P.key_config(self.run, self.hash),
                                                  self._config)

    def _config(self, query: Any) -> None:
        query.reply(P.key_config(self.run, self.hash),
                    P.pack(P.make_config(self.hash, self.experiment)))

    def robots(self, timeout: float = 20.0) -> list[str]:
        """Robot addresses seen alive (waits until at least one)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            found = []
            for r in self.session.liveliness().get(P.key_alive_workers(self.run), timeout=1.0):
                if r.ok is not None:
                    tok = P.parse_worker_token(self.run, str(r.ok.key_expr))
                    if isinstance(tok, P.WorkerToken) and tok.kind == "robot":
                        found.append(tok.wid)
            if found:
                return found
            time.sleep(0.1)
        raise TimeoutError("no robot endpoint came up")

    def send(self, robot: str, genome_wire: Any, eval_id: int = 0, seed: int = 1,
             deadline_s: float = 120.0) -> None:
        item = {"eval_id": eval_id, "attempt": 1, "seed": seed, "genome": genome_wire,
                "deadline": time.time() + deadline_s}
        msg = P.make_eval_request(self.run, self.cid, robot, self.hash, [item])
        self.session.put(P.key_worker_eval(self.run, robot), P.pack(msg))

    def put(self, key: str, msg: dict) -> None:
        self.session.put(key, P.pack(msg))

    def receive(self, timeout: float = 60.0) -> dict:
        """The next result or nack message (decoded)."""
        data = self.inbox.get(timeout=timeout)
        msg = P.decode(data, ("eval_res", "eval_nack"), run=self.run)
        assert msg, msg
        return msg

    def close(self) -> None:
        for d in (self.qbl, self.sub, self.token):
            d.undeclare()
        self.session.close()
