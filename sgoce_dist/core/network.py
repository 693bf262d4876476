"""Frozen network specification: the phenotype that development produces.

A network has ``n_neurons`` dynamic neurons (interneurons and motoneurons, indices
``0..n_neurons-1``) and ``n_inputs`` sensory cells (no dynamics; their output is the
normalised sensor value). Connections are stored sparsely as parallel arrays
(``pre``, ``post``, ``weight``): ``pre`` indexes the *source* in the concatenated
output vector ``[x_neurons, x_inputs]`` (so ``pre >= n_neurons`` means a sensory
cell), ``post`` indexes the target neuron. Sparse storage keeps the CTRNN's sums
in a fixed order per network, so a network gives bit-identical results alone or in
a batch.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np


def _frozen(a: np.ndarray, dtype: type) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=dtype).copy()
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class NetworkSpec:
    """A developed recurrent network of leaky integrators.

    Attributes:
        tau: (n_neurons,) time constants, > 0.
        bias: (n_neurons,) mean biases b_j.
        pre: (n_conn,) source index into ``[neurons, inputs]``.
        post: (n_conn,) target neuron index.
        weight: (n_conn,) synaptic weights.
        input_names: name of the sensor feeding each sensory cell (e.g. ``"angle.L1"``).
        motor_names: name of the actuator each motoneuron drives (e.g. ``"PS.L1"``).
        motor_index: (n_motors,) neuron index of each motoneuron, aligned with motor_names.
        positions: (n_neurons + n_inputs, 2) substrate positions (neurons, then inputs).
        module: (n_neurons + n_inputs,) module id of every cell.
        kind: (n_neurons + n_inputs,) 0 = interneuron, 1 = motoneuron, 2 = sensory cell.
    """

    tau: np.ndarray
    bias: np.ndarray
    pre: np.ndarray
    post: np.ndarray
    weight: np.ndarray
    input_names: tuple[str, ...]
    motor_names: tuple[str, ...]
    motor_index: np.ndarray
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    module: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))

    def __post_init__(self) -> None:
        for name, dtype in (("tau", np.float64), ("bias", np.float64), ("weight", np.float64),
                            ("pre", np.int32), ("post", np.int32), ("motor_index", np.int32),
                            ("positions", np.float64), ("module", np.int32), ("kind", np.int8)):
            object.__setattr__(self, name, _frozen(getattr(self, name), dtype))
        n, m = self.n_neurons, self.n_inputs
        if self.bias.shape != (n,):
            raise ValueError(f"NetworkSpec.bias has shape {self.bias.shape}, expected ({n},)")
        if not (self.pre.shape == self.post.shape == self.weight.shape) or self.pre.ndim != 1:
            raise ValueError("NetworkSpec.pre/post/weight must be 1-D arrays of equal length")
        if self.pre.size and (self.pre.min() < 0 or self.pre.max() >= n + m):
            raise ValueError(f"NetworkSpec.pre out of range [0, {n + m})")
        if self.post.size and (self.post.min() < 0 or self.post.max() >= n):
            raise ValueError(f"NetworkSpec.post out of range [0, {n})")
        if np.any(~(self.tau > 0)):
            raise ValueError("NetworkSpec.tau must be > 0 everywhere")
        if len(self.motor_names) != self.motor_index.size:
            raise ValueError("NetworkSpec.motor_names and motor_index differ in length")
        if self.motor_index.size and (self.motor_index.min() < 0 or self.motor_index.max() >= n):
            raise ValueError("NetworkSpec.motor_index out of range")
        for name in ("tau", "bias", "weight"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"NetworkSpec.{name} contains non-finite values")

    @property
    def n_neurons(self) -> int:
        """Number of dynamic neurons (interneurons + motoneurons)."""
        return int(self.tau.size)

    @property
    def n_inputs(self) -> int:
        """Number of sensory cells."""
        return len(self.input_names)

    @property
    def n_connections(self) -> int:
        """Number of connections."""
        return int(self.weight.size)

    def to_wire(self) -> dict:
        """A msgpack-ready dict (lists and scalars only) that round-trips exactly."""
        return {
            "tau": self.tau.tolist(), "bias": self.bias.tolist(), "pre": self.pre.tolist(),
            "post": self.post.tolist(), "weight": self.weight.tolist(),
            "input_names": list(self.input_names), "motor_names": list(self.motor_names),
            "motor_index": self.motor_index.tolist(), "positions": self.positions.tolist(),
            "module": self.module.tolist(), "kind": self.kind.tolist(),
        }

    @classmethod
    def from_wire(cls, d: dict) -> NetworkSpec:
        """Inverse of :meth:`to_wire`; raises ValueError on malformed input."""
        try:
            return cls(
                tau=np.asarray(d["tau"], float), bias=np.asarray(d["bias"], float),
                pre=np.asarray(d["pre"], np.int64), post=np.asarray(d["post"], np.int64),
                weight=np.asarray(d["weight"], float),
                input_names=tuple(str(s) for s in d["input_names"]),
                motor_names=tuple(str(s) for s in d["motor_names"]),
                motor_index=np.asarray(d["motor_index"], np.int64),
                positions=np.asarray(d.get("positions", []), float).reshape(-1, 2),
                module=np.asarray(d.get("module", []), np.int64),
                kind=np.asarray(d.get("kind", []), np.int64),
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed NetworkSpec wire form: {exc!r}") from exc

    def content_hash(self) -> str:
        """Stable hex digest of the dynamics-relevant content."""
        h = hashlib.sha256()
        for a in (self.tau, self.bias, self.pre, self.post, self.weight, self.motor_index):
            h.update(a.tobytes())
        h.update("\x00".join(self.input_names + ("|",) + self.motor_names).encode())
        return h.hexdigest()[:32]
