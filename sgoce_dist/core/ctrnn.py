"""Batched continuous-time recurrent neural network (leaky integrators), paper §2.

Model (docs/core.md)::

    tau_i dm_i/dt = -m_i + sum_j w_ij x_j          x_j = sigma(m_j + B_j)

with ``sigma`` the logistic function and ``B_j`` uniform on ``[b_j - delta, b_j + delta)``,
resampled every control step. The sensor drive ``I_i`` of the paper is carried by the
connections whose ``pre`` is a sensory cell: a sensory cell's output is its (normalised)
input value, it has no dynamics.

Exponential Euler, exact for a drive held constant over the step, hence stable for any
``tau > 0`` (even ``tau << dt``): with ``a_i = exp(-dt / tau_i)``,

    m_i <- a_i * m_i + (1 - a_i) * s_i,      s_i = sum_j w_ij x_j

(``1 - a_i`` is computed as ``-expm1(-dt / tau_i)``, accurate for ``tau >> dt``).

Update order of one :meth:`CTRNN.step` (time ``t`` -> ``t + dt``):

1. ``x_src = [x(t) of the neurons, inputs(t)]`` -- ``x(t)`` is the output computed at the
   end of the previous step (the *previous state*), ``inputs(t)`` the sensor values given
   to this call;
2. ``s = W x_src`` (connection sums, :func:`numpy.bincount` in connection order);
3. ``m(t + dt) = a * m(t) + (1 - a) * s``;
4. draw ``B(t + dt) = b + delta * (2u - 1)``, ``u ~ U[0, 1)`` (none when ``delta == 0``);
5. ``x(t + dt) = sigma(m(t + dt) + B(t + dt))``; the motoneurons' ``x(t + dt)`` is returned.

Initial state (after construction and :meth:`CTRNN.reset`): ``m = 0`` and
``x = sigma(b)`` (mean bias, no draw), so a sensor value given to the first step already
acts on the first returned motor output.

Batching: all networks' neurons are flattened into one vector (network ``b`` at offset
``off_b``); every network has its own ``Generator(PCG64(seed_b))`` that pre-draws its bias
noise in fixed blocks of :data:`NOISE_BLOCK` steps (``n_b * NOISE_BLOCK`` doubles
``u`` by ``Generator.random``, step-major; ``B = b + delta * (2u - 1)``). Sums are
accumulated by ``bincount`` in connection order, element-wise operations are per element,
so a network's trajectory is bit-identical alone or in any batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sgoce_dist.core.network import NetworkSpec

NOISE_BLOCK = 256
"""Steps of bias noise drawn at once per network (fixed: part of the noise stream)."""


def logistic(z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Logistic ``1 / (1 + exp(-z))``, computed as ``0.5 + 0.5 tanh(z / 2)`` (no overflow)."""
    out = np.multiply(z, 0.5, out=out)
    np.tanh(out, out=out)
    out *= 0.5
    out += 0.5
    return out


def exp_euler_coefficients(tau: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(decay, gain) = (exp(-dt / tau), 1 - exp(-dt / tau))``, the gain via ``expm1``."""
    r = -dt / np.asarray(tau, dtype=np.float64)
    return np.exp(r), -np.expm1(r)


def exp_euler_step(m: np.ndarray, decay: np.ndarray, gain: np.ndarray,
                   drive: np.ndarray) -> np.ndarray:
    """One exponential-Euler step in place: ``m = decay * m + gain * drive``.

    Args:
        m: potentials, updated in place and returned.
        decay, gain: from :func:`exp_euler_coefficients`, same shape as ``m``.
        drive: the connection sums ``s`` (float64); overwritten with ``gain * drive``.
    """
    m *= decay
    drive *= gain
    m += drive
    return m


def _concat(parts: list[np.ndarray], dtype: type) -> np.ndarray:
    return np.concatenate(parts + [np.zeros(0, dtype)]).astype(dtype)


class CTRNN:
    """A batch of networks of different sizes stepped together.

    Args:
        specs: the networks.
        dt: control step (same unit as ``tau``), > 0.
        noise: half-width ``delta`` of the uniform bias noise; 0 disables it.
        seeds: one seed per network for its noise generator (default ``0, 1, ...``).
    """

    def __init__(self, specs: Sequence[NetworkSpec], dt: float, noise: float = 0.0,
                 seeds: Sequence[int] | None = None) -> None:
        specs = list(specs)
        if not dt > 0 or not np.isfinite(dt):
            raise ValueError(f"CTRNN dt must be a finite number > 0, got {dt!r}")
        if not noise >= 0 or not np.isfinite(noise):
            raise ValueError(f"CTRNN noise must be a finite number >= 0, got {noise!r}")
        seeds = list(range(len(specs))) if seeds is None else [int(s) for s in seeds]
        if len(seeds) != len(specs):
            raise ValueError(f"CTRNN got {len(seeds)} seeds for {len(specs)} networks")
        self.specs = specs
        self.seeds = seeds
        self.dt = float(dt)
        self.noise = float(noise)
        self.batch_size = len(specs)
        self.max_inputs = max((s.n_inputs for s in specs), default=0)
        self.max_motors = max((len(s.motor_names) for s in specs), default=0)

        n = np.array([s.n_neurons for s in specs], dtype=np.int64)
        self._off = np.concatenate(([0], np.cumsum(n))).astype(np.int64)
        total = int(self._off[-1])
        self._total = total
        tau = np.concatenate([s.tau for s in specs] + [np.zeros(0)])
        self._bias = np.concatenate([s.bias for s in specs] + [np.zeros(0)])
        self._decay, self._gain = exp_euler_coefficients(tau, self.dt)

        pre_g, post_g, w, in_idx, mot_g, mot_pos = [], [], [], [], [], []
        in_off = total
        for b, s in enumerate(specs):
            nb, off = s.n_neurons, int(self._off[b])
            pre = s.pre.astype(np.int64)
            pre_g.append(np.where(pre < nb, off + pre, in_off + (pre - nb)))
            post_g.append(off + s.post.astype(np.int64))
            w.append(s.weight)
            in_idx.append(b * self.max_inputs + np.arange(s.n_inputs, dtype=np.int64))
            mot_g.append(off + s.motor_index.astype(np.int64))
            mot_pos.append(b * self.max_motors + np.arange(s.motor_index.size, dtype=np.int64))
            in_off += s.n_inputs
        cat = _concat
        self._pre, self._post, self._w = cat(pre_g, np.int64), cat(post_g, np.int64), cat(w, float)
        self._in_idx, self._mot_g = cat(in_idx, np.int64), cat(mot_g, np.int64)
        self._mot_pos = cat(mot_pos, np.int64)
        self._has_padding = self._mot_pos.size < self.batch_size * self.max_motors

        # Preallocated state and scratch.
        self._m = np.zeros(total)
        self._src = np.zeros(in_off)           # [x of all neurons, all sensory cells]
        self._x = self._src[:total]            # view: x lives inside the source vector
        self._inputs = self._src[total:]
        self._z = np.zeros(total)
        self._zeros = np.zeros(total)
        self._contrib = np.zeros(self._w.size)
        self._motor_buf = np.zeros(self._mot_g.size)
        self._noise_buf = np.zeros((NOISE_BLOCK, total)) if self.noise > 0 else None
        self._scratch = np.zeros(NOISE_BLOCK * int(n.max(initial=0)) if self.noise > 0 else 0)
        self._noise_row = NOISE_BLOCK
        self._B = self._bias.copy()
        self._rngs: list[np.random.Generator] = []
        self.reset()

    def reset(self, potentials: Sequence[np.ndarray] | None = None) -> None:
        """Back to ``m = 0`` (or ``potentials``: one ``(n_neurons,)`` array per network),
        ``x = sigma(m + b)``; noise generators re-seeded from ``seeds``."""
        if potentials is None:
            self._m[:] = 0.0
        else:
            if len(potentials) != self.batch_size:
                raise ValueError(f"CTRNN.reset: {len(potentials)} potential arrays for "
                                 f"{self.batch_size} networks")
            for b, p in enumerate(potentials):
                lo, hi = int(self._off[b]), int(self._off[b + 1])
                p = np.asarray(p, dtype=np.float64)
                if p.shape != (hi - lo,):
                    raise ValueError(f"CTRNN.reset: network {b} potentials have shape "
                                     f"{p.shape}, expected ({hi - lo},)")
                self._m[lo:hi] = p
        self._B[:] = self._bias
        np.add(self._m, self._bias, out=self._x)
        logistic(self._x, out=self._x)
        self._inputs[:] = 0.0
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in self.seeds]
        self._noise_row = NOISE_BLOCK

    def skip(self, cycles: int) -> None:
        """Position every noise stream as if ``cycles`` steps had run since the last reset
        (the states ``m``, ``x`` are left alone: :meth:`load` sets them). A network
        continued this way from a saved state draws the same noise as one never stopped."""
        if cycles < 0:
            raise ValueError(f"CTRNN.skip: cycles must be >= 0, got {cycles}")
        if self._noise_buf is None:
            return
        blocks = cycles // NOISE_BLOCK
        for b, rng in enumerate(self._rngs):
            # Generator.random draws one 64-bit output per double: advance by those.
            rng.bit_generator.advance(blocks * NOISE_BLOCK * int(self._off[b + 1] - self._off[b]))
        self._refill_noise()
        self._noise_row = cycles % NOISE_BLOCK

    def state(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Network ``b``'s potentials ``m`` and outputs ``x`` (copies): with :meth:`load`
        and :meth:`skip`, all a later step depends on."""
        lo, hi = int(self._off[b]), int(self._off[b + 1])
        return self._m[lo:hi].copy(), self._x[lo:hi].copy()

    def load(self, b: int, m: np.ndarray, x: np.ndarray) -> None:
        """Set network ``b``'s potentials and outputs (from :meth:`state`)."""
        lo, hi = int(self._off[b]), int(self._off[b + 1])
        if np.shape(m) != (hi - lo,) or np.shape(x) != (hi - lo,):
            raise ValueError(f"CTRNN.load: network {b} has {hi - lo} neurons, got states of "
                             f"shapes {np.shape(m)} and {np.shape(x)}")
        self._m[lo:hi] = m
        self._x[lo:hi] = x

    def _refill_noise(self) -> None:
        buf = self._noise_buf
        for b, rng in enumerate(self._rngs):
            lo, hi = int(self._off[b]), int(self._off[b + 1])
            u = self._scratch[:NOISE_BLOCK * (hi - lo)].reshape(NOISE_BLOCK, hi - lo)
            rng.random(out=u)  # u in [0, 1), step-major, contiguous
            buf[:, lo:hi] = u
        buf *= 2.0
        buf -= 1.0           # exact: v = 2u - 1 in [-1, 1)
        buf *= self.noise    # |delta * v| <= delta after rounding
        self._noise_row = 0

    def step(self, inputs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Advance every network by one control step ``dt``.

        Args:
            inputs: ``(batch_size, max_inputs)``; row ``b``, columns ``[0, n_inputs_b)`` in
                the order of ``specs[b].input_names`` (padding ignored).
            out: optional ``(batch_size, max_motors)`` float64 array to write into.

        Returns:
            ``(batch_size, max_motors)`` motoneuron outputs ``x`` after the step, row ``b`` in
            the order of ``specs[b].motor_names``, padding 0 (``out`` if given, else new).
        """
        inputs = np.asarray(inputs, dtype=np.float64)
        if inputs.shape != (self.batch_size, self.max_inputs):
            raise ValueError(f"CTRNN.step inputs have shape {inputs.shape}, expected "
                             f"({self.batch_size}, {self.max_inputs})")
        inputs.take(self._in_idx, out=self._inputs)  # the method: no Python wrapper
        self._src.take(self._pre, out=self._contrib)
        self._contrib *= self._w
        if self._w.size:
            drive = np.bincount(self._post, weights=self._contrib, minlength=self._total)
        else:
            drive = self._zeros
            drive[:] = 0.0
        exp_euler_step(self._m, self._decay, self._gain, drive)
        if self._noise_buf is not None:
            if self._noise_row == NOISE_BLOCK:
                self._refill_noise()
            np.add(self._bias, self._noise_buf[self._noise_row], out=self._B)
            self._noise_row += 1
        np.add(self._m, self._B, out=self._z)
        logistic(self._z, out=self._x)

        if out is None:
            out = np.zeros((self.batch_size, self.max_motors))
        else:
            if out.shape != (self.batch_size, self.max_motors) or out.dtype != np.float64 \
                    or not out.flags.c_contiguous:
                raise ValueError(f"CTRNN.step out must be a C-contiguous float64 array of "
                                 f"shape ({self.batch_size}, {self.max_motors})")
            if self._has_padding:
                out.fill(0.0)
        self._x.take(self._mot_g, out=self._motor_buf)
        out.reshape(-1)[self._mot_pos] = self._motor_buf
        return out

    def _split(self, v: np.ndarray) -> list[np.ndarray]:
        return [v[self._off[b]:self._off[b + 1]].copy() for b in range(self.batch_size)]

    @property
    def outputs(self) -> list[np.ndarray]:
        """Per network, ``x`` of all its neurons after the last step (copies)."""
        return self._split(self._x)

    @property
    def potentials(self) -> list[np.ndarray]:
        """Per network, the membrane potentials ``m`` of all its neurons (copies)."""
        return self._split(self._m)

    @property
    def noisy_bias(self) -> list[np.ndarray]:
        """Per network, the biases ``B`` used for the current ``x`` (copies)."""
        return self._split(self._B)
