"""Rerun views of one champion: network, gait raster, 3-D body, card (coordinator side).

Used by the live monitor, ``sgoce inspect --rerun`` and ``sgoce replay --rerun``. Everything
drawn comes from plain data (the developed network's wire form, the re-simulation's trace
and poses), so nothing here imports the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..wireforms import decode_poses, decode_trace
from .viz_data import network_drawing, quat_rotate, raster_segments

KIND_COLOURS = {0: (150, 150, 150), 1: (255, 140, 0), 2: (34, 160, 60)}
EXC, INH = (220, 50, 40), (40, 90, 220)
RASTER_WIDTH = 24.0
"""The raster's x extent in scene units (cycles scaled to it): 4 units per leg row, so the
default layout shows six readable rows rather than a strip."""
UNSTABLE = (214, 39, 40, 70)
NETWORK_KEY = ("sensor green, motoneuron orange, interneuron grey; arrows excitatory red / "
               "inhibitory blue, width ~ |w|")


def raster_bounds(n_legs: int = 6) -> tuple[tuple[float, float], tuple[float, float]]:
    """The (x, y) ranges that frame a raster of ``n_legs`` rows with its labels."""
    return (-3.0, RASTER_WIDTH + 1.0), (-1.2, n_legs + 1.0)


def log_network(rec: Any, net: Mapping[str, Any], path: str = "champion/network") -> None:
    """Cells at their substrate positions; each connection an arrow from source to target
    (red excitatory, blue inhibitory, width ~ |w|, its weight as the hover label)."""
    import rerun as rr

    d = network_drawing(net)
    pos = d.positions
    scale = float(np.ptp(pos, axis=0).max()) if pos.size else 1.0
    scale = scale if scale > 0 else 1.0
    origins, vectors, colours, radii, labels = [], [], [], [], []
    loops, loop_colours = [], []
    for p, q, w in d.edges:
        a, b = pos[p], pos[q]
        colour = EXC if w > 0 else INH
        if p == q:  # self connection: a small loop above the cell
            t = np.linspace(0, 2 * math.pi, 12)
            r = 0.03 * scale
            loops.append(np.stack([a[0] + r * np.sin(t), a[1] + r - r * np.cos(t)], axis=1))
            loop_colours.append(colour)
            continue
        v = b - a
        norm = float(np.hypot(*v))
        shrink = min(0.02 * scale, 0.3 * norm) / norm if norm > 0 else 0.0
        origins.append(a)
        vectors.append(v * (1.0 - shrink))  # the head stops short of the target cell
        colours.append(colour)
        radii.append(0.0015 * scale * (0.5 + min(abs(w), 4.0)))
        labels.append(f"{w:+.3g}")
    if vectors:
        rec.log(f"{path}/connections", rr.Arrows2D(
            origins=origins, vectors=vectors, colors=colours, radii=radii, labels=labels,
            show_labels=False, draw_order=1.0))
    else:
        rec.log(f"{path}/connections", rr.Clear(recursive=False))
    if loops:
        rec.log(f"{path}/self_loops", rr.LineStrips2D(loops, colors=loop_colours,
                                                      radii=[0.003 * scale], draw_order=1.0))
    else:
        rec.log(f"{path}/self_loops", rr.Clear(recursive=False))
    kc = np.array([KIND_COLOURS.get(int(k), (0, 0, 0)) for k in d.kind], np.uint8)
    size = np.array([{0: 0.012, 1: 0.02, 2: 0.018}.get(int(k), 0.012) for k in d.kind]) * scale
    rec.log(f"{path}/cells", rr.Points2D(pos, colors=kc, radii=size, labels=d.labels,
                                         show_labels=False, draw_order=2.0))
    # the key: one labelled point per colour, in a column well left of the substrate
    lx = float(pos[:, 0].min()) - 0.5 * scale if pos.size else 0.0
    ly = float(pos[:, 1].min()) if pos.size else 0.0
    key = [("sensor", KIND_COLOURS[2]), ("motoneuron", KIND_COLOURS[1]),
           ("interneuron", KIND_COLOURS[0]), ("excitatory", EXC), ("inhibitory", INH)]
    rec.log(f"{path}/key", rr.Points2D(
        [[lx, ly + 0.22 * scale * i] for i in range(len(key))],
        colors=[c for _, c in key], labels=[n for n, _ in key],
        radii=[0.015 * scale] * len(key), show_labels=True))


def log_raster(rec: Any, trace_wire: Mapping, path: str = "champion/raster") -> None:
    """The gait raster (paper Figure 9): a bar per run of raised cycles, per leg; unstable
    cycles as a shaded band behind them; a cursor at the current cycle (``cycle``
    timeline)."""
    import rerun as rr

    tr = decode_trace(trace_wire)
    T = max(tr.cycles, 1)
    sx = RASTER_WIDTH / T
    n = len(tr.legs)
    segs = raster_segments(tr.leg_up)
    strips = [[[a * sx, row], [max(b - 1, a) * sx + 0.05, row]] for row, a, b in segs]
    if strips:
        rec.log(f"{path}/legs_up", rr.LineStrips2D(strips, colors=[(0, 0, 0)], radii=[0.3],
                                                   draw_order=2.0))
    else:
        rec.log(f"{path}/legs_up", rr.Clear(recursive=False))
    bad = np.flatnonzero(~tr.stable)
    if bad.size:  # shading: a vertical line one cycle wide per unstable cycle (2-D boxes
        # are drawn as outlines only, and a thick horizontal line has round caps)
        x = (bad + 0.5) * sx
        rec.log(f"{path}/unstable", rr.LineStrips2D(
            np.stack([np.column_stack([x, np.full(x.size, -0.5)]),
                      np.column_stack([x, np.full(x.size, n - 0.5)])], axis=1),
            colors=[UNSTABLE], radii=[sx / 2], draw_order=0.0))
    else:
        rec.log(f"{path}/unstable", rr.Clear(recursive=False))
    rec.log(f"{path}/legs", rr.Points2D([[-1.5, r] for r in range(n)], labels=list(tr.legs),
                                        radii=[0.05], show_labels=True))
    ticks = np.linspace(0, T, 6)
    rec.log(f"{path}/axis", rr.Points2D([[t * sx, n + 0.2] for t in ticks], radii=[0.05],
                                        labels=[f"{t * tr.dt:.1f}s" for t in ticks],
                                        show_labels=True))
    cyc = np.arange(T)
    x = (cyc * sx)[:, None]
    cursor = np.stack([np.hstack([x, np.full_like(x, -0.6)]),
                       np.hstack([x, np.full_like(x, n - 0.4)])], axis=1)
    rec.send_columns(f"{path}/cursor", indexes=[rr.TimeColumn("cycle", sequence=cyc)],
                     columns=rr.LineStrips2D.columns(
                         strips=cursor, colors=np.tile([31, 119, 180], (T, 1)),
                         radii=np.full(T, 0.08)).partition([1] * T))


def log_body(rec: Any, env_result: Mapping, body: Mapping, times: Mapping[str, Any],
             path: str = "champion/body") -> None:
    """The re-simulated body over the evaluation, on the ``cycle`` timeline (columns).

    ``times``: other timeline values every row also gets (``{"event": k}``), so that the
    last pose shows on those timelines.
    """
    import rerun as rr

    p = decode_poses(env_result["poses"])
    n = p.n
    if n == 0:
        return
    quat_xyzw = p.torso_quat[:, [1, 2, 3, 0]]
    half = np.asarray(body["torso_half"], float)
    idx = [rr.TimeColumn("cycle", sequence=np.arange(n))]
    for tl, v in times.items():
        if tl == "time":
            idx.append(rr.TimeColumn("time", timestamp=np.full(n, int(v), np.int64)
                                     .astype("datetime64[ns]")))
        else:
            idx.append(rr.TimeColumn(tl, sequence=np.full(n, int(v))))
    rec.send_columns(f"{path}/torso", indexes=idx, columns=rr.Boxes3D.columns(
        centers=p.torso_pos, quaternions=quat_xyzw, half_sizes=np.tile(half, (n, 1)),
        colors=np.tile([120, 120, 200], (n, 1)), fill_mode=["solid"] * n))
    legs = np.stack([p.hips, p.feet], axis=2).reshape(n * 6, 2, 3)
    rec.send_columns(f"{path}/legs", indexes=idx, columns=rr.LineStrips3D.columns(
        strips=legs, radii=np.full(n * 6, 0.006),
        colors=np.tile([60, 60, 60], (n * 6, 1))).partition([6] * n))
    front = p.torso_pos + quat_rotate(p.torso_quat, np.array([half[0], 0.0, 0.0]))
    ant = np.stack([np.repeat(front[:, None, :], 2, axis=1), p.tips], axis=2)
    rec.send_columns(f"{path}/antennae", indexes=idx, columns=rr.LineStrips3D.columns(
        strips=ant.reshape(n * 2, 2, 3), radii=np.full(n * 2, 0.003)).partition([2] * n))
    rec.send_columns(f"{path}/feet", indexes=idx, columns=rr.Points3D.columns(
        positions=p.feet.reshape(n * 6, 3), radii=np.full(n * 6, 0.014),
        colors=np.tile([20, 20, 20], (n * 6, 1))).partition([6] * n))
    tr = decode_trace(env_result["trace"])
    if tr.cycles > 1:
        com = tr.com.copy()
        com[:, 2] = 0.0
        rec.log(f"{path}/path", rr.LineStrips3D([com], colors=[(31, 119, 180)], radii=[0.004]))
    lo = np.minimum(p.torso_pos.min(axis=0), p.feet.reshape(-1, 3).min(axis=0)) - 0.3
    hi = np.maximum(p.torso_pos.max(axis=0), p.feet.reshape(-1, 3).max(axis=0)) + 0.3
    rec.log(f"{path}/ground", rr.Boxes3D(mins=[[lo[0], lo[1], -0.002]],
                                         sizes=[[hi[0] - lo[0], hi[1] - lo[1], 0.002]],
                                         colors=[(200, 200, 190)], fill_mode="solid"))
    log_obstacles(rec, env_result.get("obstacles", []), f"{path}/obstacles")


def log_obstacles(rec: Any, obstacles: list, path: str, height: float = 0.1) -> None:
    """Circles as cylinders, polygons as solid prisms (a triangle fan of each convex piece)."""
    import rerun as rr

    circles = [ob["circle"] for ob in obstacles if "circle" in ob]
    if circles:
        c = np.asarray(circles, float)
        rec.log(f"{path}/circles", rr.Cylinders3D(
            lengths=np.full(len(c), height), radii=c[:, 2],
            centers=np.column_stack([c[:, :2], np.full(len(c), height / 2)]),
            colors=[(140, 110, 80)], fill_mode="solid"))
    verts, tris = [], []
    for ob in obstacles:
        if "polygon" not in ob:
            continue
        v = np.asarray(ob["polygon"], float)
        k, base = len(v), sum(len(x) for x in verts)
        verts.append(np.vstack([np.column_stack([v, np.zeros(k)]),
                                np.column_stack([v, np.full(k, height)])]))
        for i in range(1, k - 1):  # top and bottom fans
            tris += [[base, base + i + 1, base + i], [base + k, base + k + i, base + k + i + 1]]
        for i in range(k):  # sides
            j = (i + 1) % k
            tris += [[base + i, base + j, base + k + j], [base + i, base + k + j, base + k + i]]
    if verts:
        rec.log(f"{path}/polygons", rr.Mesh3D(vertex_positions=np.vstack(verts),
                                              triangle_indices=np.asarray(tris, np.uint32),
                                              albedo_factor=(140, 110, 80)))


def champion_card(info: Mapping[str, Any]) -> str:
    """The champion card's markdown: id, fitness, its re-simulation check, terms, genome."""
    lines = [f"# champion: eval {info.get('eval_id')} (island {info.get('island')})", "",
             f"* fitness: `{info.get('fitness')!r}`"]
    if "resim_fitness" in info:
        same = info.get("identical")
        lines.append(f"* re-simulated fitness: `{info['resim_fitness']!r}` "
                     f"({'bit-identical' if same else 'DIFFERENT'})")
    elif info.get("resim_pending"):
        lines.append("* re-simulated fitness: (re-simulating)")
    for k, v in sorted(dict(info.get("terms", {})).items()):
        lines.append(f"* {k}: `{v:.6g}`")
    if info.get("network_size"):
        lines.append(f"* network: {info['network_size']}")
    if info.get("genome_text"):
        lines += ["", "```", str(info["genome_text"])[:4000], "```"]
    return "\n".join(lines)


def log_champion_info(rec: Any, info: Mapping[str, Any], path: str = "champion/info") -> None:
    import rerun as rr

    rec.log(path, rr.TextDocument(champion_card(info), media_type=rr.MediaType.MARKDOWN))
