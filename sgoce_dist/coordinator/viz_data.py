"""Drawing geometry for the monitor, replay and export (numpy only; the trace and pose
wire forms are :mod:`sgoce_dist.wireforms`).

Never imports ``sgoce_dist.sim`` or MuJoCo: the coordinator draws what the re-simulation
child (:mod:`sgoce_dist.sim.resim`) sends back as plain msgpack data, and what it can
compute itself with ``core`` (the developed network).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import msgpack
import numpy as np

KIND_NAMES = {0: "interneuron", 1: "motoneuron", 2: "sensor"}


def quat_rotate(q_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector(s) ``v`` (3,) by each quaternion of ``q_wxyz`` (n, 4) -> (n, 3)."""
    w, x, y, z = (q_wxyz[:, i] for i in range(4))
    u = np.stack([x, y, z], axis=1)
    t = 2.0 * np.cross(u, np.broadcast_to(v, u.shape))
    return v + w[:, None] * t + np.cross(u, t)


def raster_segments(leg_up: np.ndarray) -> list[tuple[int, int, int]]:
    """Runs of raised cycles as ``(row, first, last_exclusive)``."""
    out = []
    for row in range(leg_up.shape[0]):
        s = np.concatenate(([0], leg_up[row].astype(np.int8), [0]))
        d = np.diff(s)
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        out += [(row, int(a), int(b)) for a, b in zip(starts, ends, strict=True)]
    return out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True as ``(first, last_exclusive)``."""
    return [(a, b) for _, a, b in raster_segments(np.asarray(mask, bool)[None, :])]


@dataclass(frozen=True)
class NetDrawing:
    """A network at its cells' substrate positions."""

    positions: np.ndarray       # (n_cells, 2)
    kind: np.ndarray            # (n_cells,) 0 inter, 1 motor, 2 sensor
    labels: list[str]           # per cell ("" for interneurons)
    edges: list[tuple[int, int, float]]  # (source cell, target cell, weight)


def network_drawing(net: Mapping[str, Any]) -> NetDrawing:
    """Cells and connections of a ``NetworkSpec.to_wire()`` dict."""
    n = len(net["tau"])
    m = len(net["input_names"])
    pos = np.asarray(net.get("positions", []), float).reshape(-1, 2)
    if pos.shape[0] != n + m:  # no positions recorded: a circle
        a = np.linspace(0, 2 * math.pi, n + m, endpoint=False)
        pos = np.stack([np.cos(a), np.sin(a)], axis=1)
    kind = np.asarray(net.get("kind", []), np.int64)
    if kind.size != n + m:
        kind = np.array([0] * n + [2] * m)
        for i in net["motor_index"]:
            kind[int(i)] = 1
    labels = [""] * (n + m)
    for name, i in zip(net["motor_names"], net["motor_index"], strict=True):
        labels[int(i)] = str(name)
    for j, name in enumerate(net["input_names"]):
        labels[n + j] = str(name)
    edges = [(int(p), int(q), float(w))
             for p, q, w in zip(net["pre"], net["post"], net["weight"], strict=True)]
    return NetDrawing(pos, kind, labels, edges)


def dot_text(net: Mapping[str, Any], name: str = "network") -> str:
    """Graphviz DOT of a network (cells at their substrate positions, ``pos`` in points).

    Nodes: ``n<i>`` (interneurons/motoneurons, i < n_neurons) and ``s<j>`` (sensors);
    edges are coloured red (excitatory, w > 0) or blue (inhibitory, w < 0), labelled by w.
    """
    d = network_drawing(net)
    n = len(net["tau"])
    ids = [f"n{i}" if i < n else f"s{i - n}" for i in range(len(d.kind))]
    shape = {0: "circle", 1: "doublecircle", 2: "box"}
    colour = {0: "gray40", 1: "darkorange", 2: "forestgreen"}
    lines = [f"digraph {_dot_id(name)} {{", '  graph [overlap=false, splines=true];',
             '  node [fontsize=9, width=0.3, fixedsize=false];']
    for i, nid in enumerate(ids):
        k = int(d.kind[i])
        lab = d.labels[i] or nid
        extra = ""
        if i < n:
            extra = f', tooltip="tau={net["tau"][i]:.4g} bias={net["bias"][i]:.4g}"'
        x, y = d.positions[i]
        lines.append(f'  {nid} [label="{_esc(lab)}", shape={shape.get(k, "circle")}, '
                     f'color={colour.get(k, "black")}, pos="{x * 72:.2f},{y * 72:.2f}!"'
                     f', kind="{KIND_NAMES.get(k, k)}"{extra}];')
    for p, q, w in d.edges:
        c = "red" if w > 0 else "blue" if w < 0 else "gray"
        lines.append(f'  {ids[p]} -> {ids[q]} [color={c}, label="{w:.3g}", '
                     f'penwidth={0.5 + min(abs(w), 4.0) * 0.5:.2f}];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def _esc(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _dot_id(s: str) -> str:
    return '"' + _esc(s) + '"'


def messages(stream: Any) -> Iterator[Any]:
    """msgpack objects from a pipe as they arrive (``read1``: no waiting for a full buffer)."""
    unpacker = msgpack.Unpacker(raw=False, strict_map_key=False, max_buffer_size=1 << 30)
    while True:
        chunk = stream.read1(1 << 16)
        if not chunk:
            return
        unpacker.feed(chunk)
        yield from unpacker
