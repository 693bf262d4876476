"""The network in its own process, so the endpoint outlives whatever the genome does.

The endpoint's control loop owns the driver and the safety layer; the genome is developed
and its CTRNN stepped in a spawned child (:class:`Brain`). A genome whose development
takes all memory, a crash, or a stopped process (``SIGSTOP``) cannot stop the loop: each
tick waits for the child's answer only until the tick's deadline, and a child that missed
it is killed and replaced before the next trial. Messages are msgpack over a pipe, tagged
``C``; steps are raw float64 rows tagged ``S`` and numbered both ways (a few microseconds
each way), so a step answered too late is recognised and skipped.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import time
from multiprocessing.connection import Connection
from typing import Any

import msgpack
import numpy as np


class BrainError(RuntimeError):
    """The network could not be built, or its process failed."""


def _serve(conn: Connection) -> None:  # the child's main loop
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the endpoint decides when we stop
    from ..core.ctrnn import CTRNN
    from ..core.runner import experiment_spec
    from ..core.tree import Genome

    net = None
    while True:
        try:
            data = conn.recv_bytes()
        except (EOFError, OSError):
            return
        if data[:1] == b"S":  # a step: its 8-byte number, then one raw float64 input row
            if net is None:
                return  # a step before a network: the parent is confused, start over
            x = np.frombuffer(data, float, offset=9)
            conn.send_bytes(data[:9] + net.step(x[None, :])[0].tobytes())
            continue
        msg = msgpack.unpackb(data[1:], raw=False)
        op = msg.get("op")
        if op == "quit":
            return
        if op == "load":
            net = None
            try:
                spec = experiment_spec(msg["experiment"])
                dev = spec.develop(Genome.from_wire(msg["genome"]))
                netspec = dev.network
                net = CTRNN([netspec], dt=float(msg["dt"]), noise=float(msg["noise"]),
                            seeds=[int(msg["seed"])])
                reply = {"ok": True, "spec": netspec.to_wire(),
                         "interneurons": int(netspec.n_neurons - len(netspec.motor_names)),
                         "connections": int(len(netspec.weight))}
            except Exception as e:  # noqa: BLE001 (any failure is this genome's result)
                reply = {"ok": False, "reason": f"{type(e).__name__}: {e}"[:500]}
            conn.send_bytes(b"C" + msgpack.packb(reply, use_bin_type=True))


class Brain:
    """Parent side of the network process (spawned: never forked after Zenoh opened)."""

    def __init__(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_serve, args=(child,), name="sgoce-robot-brain",
                                daemon=True)
        self.proc.start()
        child.close()
        self.loaded = False
        self._seq = 0  # the number of the last step sent

    @property
    def pid(self) -> int | None:
        return self.proc.pid

    def load(self, experiment: dict, genome_wire: Any, seed: int, dt: float, noise: float,
             timeout_s: float = 60.0) -> dict:
        """Develop ``genome_wire`` and build its network; the reply (``spec``,
        ``interneurons``, ``connections``) or :class:`BrainError`."""
        self.loaded = False
        msg = {"op": "load", "experiment": experiment, "genome": genome_wire, "seed": seed,
               "dt": dt, "noise": noise}
        try:
            self.conn.send_bytes(b"C" + msgpack.packb(msg, use_bin_type=True))
            end = time.monotonic() + timeout_s
            while True:  # a step answered after its tick may still be on its way: skip it
                if not self.conn.poll(max(0.0, end - time.monotonic())):
                    raise BrainError(f"development took more than {timeout_s:g} s")
                data = self.conn.recv_bytes()
                if data[:1] == b"C":
                    break
            reply = msgpack.unpackb(data[1:], raw=False)
        except (EOFError, OSError, BrokenPipeError) as e:
            raise BrainError(f"network process died: {e}") from None
        except ValueError as e:  # a garbled reply
            raise BrainError(f"network process answered nonsense: {e}") from None
        if not reply.get("ok"):
            raise BrainError(reply.get("reason", "development failed"))
        self.loaded = True
        return reply

    def send(self, inputs: np.ndarray) -> None:
        self._seq += 1
        try:
            self.conn.send_bytes(b"S" + self._seq.to_bytes(8, "little")
                                 + np.ascontiguousarray(inputs, float).tobytes())
        except (OSError, EOFError) as e:
            raise BrainError(f"network process died: {e}") from None

    def receive(self, timeout_s: float) -> np.ndarray | None:
        """The motor row of the last :meth:`send`, or None if it did not come in time
        (answers to earlier steps, arriving late, are skipped)."""
        end = time.monotonic() + max(0.0, timeout_s)
        want = b"S" + self._seq.to_bytes(8, "little")
        try:
            while self.conn.poll(max(0.0, end - time.monotonic())):
                data = self.conn.recv_bytes()
                if data[:9] == want:
                    return np.frombuffer(data, float, offset=9)
        except (OSError, EOFError) as e:
            raise BrainError(f"network process died: {e}") from None
        return None

    def kill(self) -> None:
        """Stop the process now (also a stopped one: SIGKILL needs no cooperation)."""
        if self.proc.is_alive() and self.proc.pid:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.join(timeout=2.0)
        self.conn.close()

    def close(self) -> None:
        with contextlib.suppress(OSError, BrokenPipeError):
            self.conn.send_bytes(b"C" + msgpack.packb({"op": "quit"}))
        self.proc.join(timeout=2.0)
        if self.proc.is_alive():
            self.kill()
        else:
            self.conn.close()
