"""Rerun sinks, the default blueprint and the views of a run (coordinator side, no sim).

Sinks (``--rerun SPEC``):

* ``save:PATH.rrd``: write a recording file (view later with ``rerun PATH.rrd``).
* ``grpc[:URL]``: stream to a running viewer or server (default
  ``rerun+http://127.0.0.1:9876/proxy``, i.e. a local ``rerun`` viewer).
* ``serve[:ADDR]``: start a headless Rerun gRPC server, ``rerun --serve-grpc --bind HOST
  --port PORT`` as a child process, and stream to it; viewers connect with ``rerun
  --connect rerun+http://HOST:PORT/proxy``. ``ADDR`` is ``PORT``, ``HOST:PORT`` or
  ``HOST``; the default is ``127.0.0.1:9876``: loopback only, as the SDK's own
  ``serve_grpc`` would bind every interface (docs/security.md). Bind another address
  only on purpose (the stream is unauthenticated).
* ``memory``: keep it in memory (tests); ``off``: nothing.

Entity paths (the blueprint lays them out): ``fitness/island<i>/{best,median}``,
``ring/circle`` (every island's ring, fitness around the circle), ``ring/island<i>`` (bar
chart by slot), ``workers/rate/<worker>`` (evaluations/s), ``workers/failed/<worker>``,
``run/*`` (totals), ``champion/{info,raster,network,body}``, ``log`` (text events).
Timelines: ``event`` (evaluations integrated), ``time`` (wall clock), and ``cycle``
(control cycle of the champion's evaluation, for its body and raster).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .viz_data import (
    decode_poses,
    decode_trace,
    network_drawing,
    quat_rotate,
    raster_segments,
    runs,
)

DEFAULT_GRPC = "rerun+http://127.0.0.1:9876/proxy"
DEFAULT_SERVE = ("127.0.0.1", 9876)

KIND_COLOURS = {0: (150, 150, 150), 1: (255, 140, 0), 2: (34, 160, 60)}
EXC, INH = (220, 50, 40), (40, 90, 220)
ISLAND_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
                  (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127)]
RASTER_WIDTH = 60.0  # the raster's x extent in scene units (cycles scaled to it)


class SinkError(ValueError):
    """A bad ``--rerun`` specification."""


def parse_sink(spec: str) -> tuple[str, Any]:
    """``"save:x.rrd"`` -> ``("save", "x.rrd")``; see the module docstring."""
    kind, _, arg = spec.partition(":")
    kind = kind.strip().lower()
    if kind == "save":
        if not arg:
            raise SinkError("--rerun save:PATH.rrd needs a path")
        return "save", arg
    if kind == "grpc":
        return "grpc", arg or DEFAULT_GRPC
    if kind == "serve":
        host, port = DEFAULT_SERVE
        if arg:
            h, sep, p = arg.rpartition(":")
            if sep:
                host, port = h or host, p
            elif arg.isdigit():
                port = arg
            else:
                host = arg
            try:
                port = int(port)
            except ValueError as exc:
                raise SinkError(f"--rerun serve:{arg}: bad port") from exc
        return "serve", (host.strip("[]"), int(port))
    if kind in ("memory", "off"):
        return kind, None
    raise SinkError(f"--rerun {spec!r}: expected save:PATH.rrd, grpc[:URL], serve[:ADDR], "
                    "memory or off")


def _wait_port(host: str, port: int, timeout: float, proc: subprocess.Popen) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise SinkError(f"rerun server exited with code {proc.returncode}")
        with contextlib.suppress(OSError), socket.create_connection((host, port), 0.2):
            return
        time.sleep(0.1)
    raise SinkError(f"rerun server did not listen on {host}:{port} within {timeout}s")


class Sink:
    """An open Rerun recording (and the server process it started, if any)."""

    def __init__(self, spec: str, app_id: str = "sgoce", recording_id: str | None = None,
                 blueprint: Any = None) -> None:
        import rerun as rr

        self.kind, self.arg = parse_sink(spec)
        self.server: subprocess.Popen | None = None
        self.url: str | None = None
        self.rec = rr.RecordingStream(app_id, recording_id=recording_id,
                                      default_enabled=self.kind != "off")
        self.memory = None
        self.data: bytes = b""
        if self.kind == "save":
            self.rec.save(self.arg, default_blueprint=blueprint)
        elif self.kind == "grpc":
            self.url = self.arg
            self.rec.connect_grpc(self.arg, default_blueprint=blueprint)
        elif self.kind == "serve":
            host, port = self.arg
            self.server = subprocess.Popen(
                [sys.executable, "-m", "rerun_cli", "--serve-grpc", "--bind", host,
                 "--port", str(port)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL, start_new_session=True)
            chost = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
            try:
                _wait_port(chost, port, 15.0, self.server)
            except SinkError:
                self._stop_server()
                raise
            self.url = f"rerun+http://{chost}:{port}/proxy"
            self.rec.connect_grpc(self.url, default_blueprint=blueprint)
            print(f"rerun: serving on {host}:{port}; view with: rerun --connect {self.url}",
                  file=sys.stderr)
        elif self.kind == "memory":
            self.memory = self.rec.memory_recording()
            if blueprint is not None:
                self.rec.send_blueprint(blueprint)

    def _stop_server(self) -> None:
        """Stop the server's whole process group: ``python -m rerun_cli`` is a wrapper
        whose child, the ``rerun`` binary, would outlive a signal sent to the wrapper."""
        if self.server is None:
            return
        group = self.server.pid  # its own session: the group is the wrapper and its child
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(group, sig)
            except (ProcessLookupError, PermissionError):
                break
            end = time.monotonic() + 5.0
            while time.monotonic() < end:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.server.wait(0.05)  # reap the wrapper
                try:
                    os.killpg(group, 0)  # anyone left in the group?
                except (ProcessLookupError, PermissionError):
                    return
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.server.wait(1.0)

    def close(self, keep_server: bool = False) -> None:
        """Flush and disconnect; stops a ``serve`` server unless ``keep_server``."""
        with contextlib.suppress(Exception):
            self.rec.flush()
        if self.memory is not None:
            with contextlib.suppress(Exception):
                self.data = self.memory.drain_as_bytes()  # the recording, as .rrd bytes
        if self.kind in ("save", "grpc", "serve"):
            with contextlib.suppress(Exception):
                self.rec.disconnect()
        if not keep_server:
            self._stop_server()


# ------------------------------------------------------------------------- blueprint
def blueprint(n_islands: int = 1, champion: bool = True, run: bool = True) -> Any:
    """The default layout: run views on the left, the champion's on the right."""
    import rerun.blueprint as rrb

    left = []
    if run:
        rings = [rrb.BarChartView(origin=f"/ring/island{i}", name=f"ring island {i}")
                 for i in range(max(1, n_islands))]
        left = [
            rrb.TimeSeriesView(origin="/fitness", name="best / median fitness per island",
                               time_ranges=None),
            rrb.Horizontal(rrb.Spatial2DView(origin="/ring/circle", name="rings"),
                           rrb.Tabs(*rings) if len(rings) > 1 else rings[0],
                           column_shares=[1, 2]),
            rrb.Horizontal(rrb.TimeSeriesView(origin="/workers/rate", name="evaluations/s"),
                           rrb.TimeSeriesView(origin="/workers/failed",
                                              name="failures per worker"),
                           rrb.TimeSeriesView(origin="/run", name="run totals")),
        ]
    right = []
    if champion:
        right = [
            rrb.Spatial3DView(origin="/champion/body", name="champion body (re-simulated)"),
            rrb.Spatial2DView(origin="/champion/raster", name="champion gait raster"),
            rrb.Horizontal(rrb.Spatial2DView(origin="/champion/network",
                                             name="champion network (substrate)"),
                           rrb.TextDocumentView(origin="/champion/info", name="champion")),
        ]
    if run:
        right.append(rrb.TextLogView(origin="/log", name="events"))
    cols = [rrb.Vertical(*left)] if left else []
    cols += [rrb.Vertical(*right)] if right else []
    return rrb.Blueprint(rrb.Horizontal(*cols), collapse_panels=True)


# ------------------------------------------------------------------------- run views
def style_series(rec: Any, n_islands: int) -> None:
    """Static series styles (colours, names) of the fitness curves."""
    import rerun as rr

    for i in range(n_islands):
        c = ISLAND_COLOURS[i % len(ISLAND_COLOURS)]
        rec.log(f"fitness/island{i}/best", rr.SeriesLines(colors=[c], names=[f"best {i}"],
                                                          widths=[2.0]), static=True)
        faded = tuple(int(v * 0.55 + 255 * 0.45) for v in c)
        rec.log(f"fitness/island{i}/median",
                rr.SeriesLines(colors=[faded], names=[f"median {i}"], widths=[1.0]),
                static=True)


def _finite(a: np.ndarray) -> np.ndarray:
    return a[np.isfinite(a)]


def log_rings(rec: Any, rings: Sequence[np.ndarray]) -> None:
    """Best/median per island (scalars), each ring as a bar chart and on a circle."""
    import rerun as rr

    allf = _finite(np.concatenate([np.asarray(r, float) for r in rings])) if rings else []
    lo = float(np.min(allf)) if len(allf) else 0.0
    hi = float(np.max(allf)) if len(allf) else 1.0
    span = hi - lo if hi > lo else 1.0
    pts, cols, rad = [], [], []
    for i, f in enumerate(rings):
        f = np.asarray(f, float)
        fin = _finite(f)
        if fin.size:
            rec.log(f"fitness/island{i}/best", rr.Scalars([float(fin.max())]))
            rec.log(f"fitness/island{i}/median", rr.Scalars([float(np.median(f))]))
        bars = np.where(np.isfinite(f), f, lo if fin.size else 0.0)
        rec.log(f"ring/island{i}", rr.BarChart(bars, color=ISLAND_COLOURS[i % 8]))
        n = f.size
        a = 2 * math.pi * np.arange(n) / max(n, 1)
        r0 = 1.0 + 0.35 * i
        pts.append(np.stack([r0 * np.cos(a), r0 * np.sin(a)], axis=1))
        u = np.where(np.isfinite(f), (f - lo) / span, -1.0)
        cols.append(_colormap(u))
        rad.append(np.where(u >= 0, 0.02 + 0.05 * u, 0.015))
    if pts:
        rec.log("ring/circle", rr.Points2D(np.concatenate(pts), colors=np.concatenate(cols),
                                           radii=np.concatenate(rad)))


def _colormap(u: np.ndarray) -> np.ndarray:
    """Blue (low) -> yellow (high); negative = failed (dark grey)."""
    lo, hi = np.array([40, 60, 170]), np.array([250, 220, 30])
    c = lo + np.clip(u, 0, 1)[:, None] * (hi - lo)
    c[u < 0] = (70, 70, 70)
    return c.astype(np.uint8)


def log_workers(rec: Any, workers: Mapping[str, Mapping[str, float]]) -> None:
    """Per worker: evaluations/s and cumulative failures (failed results + deadlines)."""
    import rerun as rr

    for wid, w in workers.items():
        part = rr.escape_entity_path_part(wid)
        rec.log(f"workers/rate/{part}", rr.Scalars([float(w["rate"])]))
        rec.log(f"workers/failed/{part}", rr.Scalars([float(w["failed"] + w["expired"])]))


def log_totals(rec: Any, totals: Mapping[str, float]) -> None:
    import rerun as rr

    for k, v in totals.items():
        if v is not None and math.isfinite(float(v)):
            rec.log(f"run/{k}", rr.Scalars([float(v)]))


def log_text(rec: Any, text: str, level: str = "INFO") -> None:
    import rerun as rr

    rec.log("log", rr.TextLog(text, level=level))


# --------------------------------------------------------------------- champion views
def log_network(rec: Any, net: Mapping[str, Any], path: str = "champion/network") -> None:
    """Cells at their substrate positions; red excitatory / blue inhibitory connections."""
    import rerun as rr

    d = network_drawing(net)
    pos = d.positions
    scale = float(np.ptp(pos, axis=0).max()) if pos.size else 1.0
    scale = scale if scale > 0 else 1.0
    strips, colours, radii = [], [], []
    for p, q, w in d.edges:
        a, b = pos[p], pos[q]
        if p == q:  # self connection: a small loop above the cell
            t = np.linspace(0, 2 * math.pi, 12)
            r = 0.03 * scale
            strips.append(np.stack([a[0] + r * np.sin(t), a[1] + r - r * np.cos(t)], axis=1))
        else:
            strips.append(np.stack([a, b]))
        colours.append(EXC if w > 0 else INH)
        radii.append(0.002 * scale * (0.5 + min(abs(w), 4.0)))
    if strips:
        rec.log(f"{path}/connections", rr.LineStrips2D(strips, colors=colours, radii=radii,
                                                       draw_order=1.0))
    else:
        rec.log(f"{path}/connections", rr.Clear(recursive=False))
    kc = np.array([KIND_COLOURS.get(int(k), (0, 0, 0)) for k in d.kind], np.uint8)
    size = np.array([{0: 0.012, 1: 0.02, 2: 0.018}.get(int(k), 0.012) for k in d.kind]) * scale
    rec.log(f"{path}/cells", rr.Points2D(pos, colors=kc, radii=size, labels=d.labels,
                                         show_labels=False, draw_order=2.0))
    # a legend, as labelled points left of the substrate
    lx = float(pos[:, 0].min()) - 0.15 * scale if pos.size else 0.0
    ly = float(pos[:, 1].max()) if pos.size else 0.0
    legend = [("sensor", KIND_COLOURS[2]), ("motoneuron", KIND_COLOURS[1]),
              ("interneuron", KIND_COLOURS[0]), ("excitatory", EXC), ("inhibitory", INH)]
    rec.log(f"{path}/legend", rr.Points2D(
        [[lx, ly - 0.07 * scale * i] for i in range(len(legend))],
        colors=[c for _, c in legend], labels=[n for n, _ in legend],
        radii=[0.015 * scale] * len(legend), show_labels=True))


def log_raster(rec: Any, trace_wire: Mapping, path: str = "champion/raster") -> None:
    """The gait raster (paper Figure 9): one bar per run of raised cycles, per leg."""
    import rerun as rr

    tr = decode_trace(trace_wire)
    T = max(tr.cycles, 1)
    sx = RASTER_WIDTH / T
    segs = raster_segments(tr.leg_up)
    strips = [[[a * sx, row], [max(b - 1, a) * sx + 0.05, row]] for row, a, b in segs]
    if strips:
        rec.log(f"{path}/legs_up", rr.LineStrips2D(strips, colors=[(0, 0, 0)],
                                                   radii=[0.3]))
    else:
        rec.log(f"{path}/legs_up", rr.Clear(recursive=False))
    bad = runs(~tr.stable)
    n = len(tr.legs)
    if bad:
        rec.log(f"{path}/unstable", rr.Boxes2D(
            mins=[[a * sx, -0.5] for a, _ in bad], sizes=[[(b - a) * sx, n] for a, b in bad],
            colors=[(214, 39, 40, 60)], draw_order=-1.0))
    else:
        rec.log(f"{path}/unstable", rr.Clear(recursive=False))
    rec.log(f"{path}/legs", rr.Points2D([[-2.0, r] for r in range(n)], labels=list(tr.legs),
                                        radii=[0.05], show_labels=True))
    ticks = np.linspace(0, T, 6)
    rec.log(f"{path}/axis", rr.Points2D([[t * sx, n + 0.2] for t in ticks], radii=[0.05],
                                        labels=[f"{t * tr.dt:.1f}s" for t in ticks],
                                        show_labels=True))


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
        strips=legs).partition([6] * n))
    front = p.torso_pos + quat_rotate(p.torso_quat, np.array([half[0], 0.0, 0.0]))
    ant = np.stack([np.repeat(front[:, None, :], 2, axis=1), p.tips], axis=2)
    rec.send_columns(f"{path}/antennae", indexes=idx, columns=rr.LineStrips3D.columns(
        strips=ant.reshape(n * 2, 2, 3)).partition([2] * n))
    rec.send_columns(f"{path}/feet", indexes=idx, columns=rr.Points3D.columns(
        positions=p.feet.reshape(n * 6, 3)).partition([6] * n))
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
    for ob in env_result.get("obstacles", []):
        if "circle" in ob:
            x, y, r = ob["circle"]
            rec.log(f"{path}/obstacles", rr.Boxes3D(centers=[[x, y, 0.05]],
                                                    half_sizes=[[r, r, 0.05]]))


def log_champion_info(rec: Any, info: Mapping[str, Any], path: str = "champion/info") -> None:
    import rerun as rr

    lines = [f"# champion: eval {info.get('eval_id')} (island {info.get('island')})", "",
             f"* fitness: `{info.get('fitness')!r}`"]
    if "resim_fitness" in info:
        same = info.get("identical")
        lines.append(f"* re-simulated fitness: `{info['resim_fitness']!r}` "
                     f"({'bit-identical' if same else 'DIFFERENT'})")
    for k, v in sorted(dict(info.get("terms", {})).items()):
        lines.append(f"* {k}: `{v:.6g}`")
    if info.get("network_size"):
        lines.append(f"* network: {info['network_size']}")
    if info.get("genome_text"):
        lines += ["", "```", str(info["genome_text"])[:4000], "```"]
    rec.log(path, rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN))
