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

Entity paths (the blueprint lays them out; drawn by :mod:`.viz_run` and
:mod:`.viz_champion`): ``fitness/island<i>/{best,median}``,
``ring/circle/{island<i>,key<i>}`` (every island's ring, fitness around the circle, by
run-wide island index), ``ring/island<i>`` (bar chart by slot),
``progress`` (text), ``rate/{run,worker/<worker>}`` (evaluations/s over a sliding window),
``count/*`` and ``problems/*`` (totals, per-worker failures), ``champion/{info,raster,
network,body}``, ``log`` (text events). Timelines: ``event`` (evaluations integrated, the
default), ``time`` (wall clock), and ``cycle`` (control cycle of the champion's
evaluation, for its body and the raster's cursor).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from typing import Any

from .viz_run import RATE_WINDOW_S

DEFAULT_GRPC = "rerun+http://127.0.0.1:9876/proxy"
DEFAULT_SERVE = ("127.0.0.1", 9876)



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
                 blueprint: Any = None, outlive: bool = False) -> None:
        """``outlive``: a ``serve`` server meant to run on after this process (``close``
        with ``keep_server``); otherwise it is started through
        :mod:`~sgoce_dist.coordinator.guard` and stops when this process ends, however
        it ends."""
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
            cmd = [sys.executable, "-m", "rerun_cli", "--serve-grpc", "--bind", host,
                   "--port", str(port)]
            guard = [] if outlive else [sys.executable, "-m", "sgoce_dist.coordinator.guard",
                                        "--"]
            self.server = subprocess.Popen(
                guard + cmd, stdin=subprocess.DEVNULL if outlive else subprocess.PIPE,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
            chost = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
            try:
                _wait_port(chost, port, 15.0, self.server)
                self.url = f"rerun+http://{chost}:{port}/proxy"
                self.rec.connect_grpc(self.url, default_blueprint=blueprint)
            except BaseException:  # a failed start, or Ctrl-C / SIGTERM while it starts:
                self._stop_server()  # nobody else holds this object to stop it later
                raise
            print(f"rerun: serving on {host}:{port}; view with: rerun --connect {self.url}",
                  file=sys.stderr)
        elif self.kind == "memory":
            self.memory = self.rec.memory_recording()
            if blueprint is not None:
                self.rec.send_blueprint(blueprint)

    def _stop_server(self) -> None:
        """Stop the server's whole process group (the guard, ``python -m rerun_cli`` and
        its child, the ``rerun`` binary, which would outlive a signal sent to its
        wrapper)."""
        if self.server is None:
            return
        group = self.server.pid  # its own session: the guard (if any), the wrapper, its child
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
def blueprint(n_islands: int = 1, champion: bool = True, run: bool = True,
              island_base: int = 0, islands: list[int] | None = None) -> Any:
    """The default layout: run views on the left, the champion's on the right; the
    ``event`` timeline selected. Islands are named by their run-wide index (a coordinator
    of a multi-coordinator run holds islands ``island_base ..``); ``islands``, if given,
    are the ring tabs to show (its own and those it exchanges migrants with)."""
    import rerun.blueprint as rrb

    left = []
    if run:
        tabs = islands if islands else range(island_base, island_base + max(1, n_islands))
        rings = [rrb.BarChartView(origin=f"/ring/island{i}", name=f"ring, island {i}")
                 for i in tabs]
        left = [
            rrb.TimeSeriesView(origin="/fitness", name="best / median fitness per island",
                               time_ranges=None),
            rrb.Horizontal(rrb.Spatial2DView(origin="/ring/circle",
                                             name="rings (colour = fitness, red = failed)"),
                           rrb.Tabs(*rings) if len(rings) > 1 else rings[0]),
            rrb.Horizontal(rrb.TextDocumentView(origin="/progress", name="progress"),
                           rrb.TimeSeriesView(origin="/rate", name=f"evaluations/s "
                                              f"({RATE_WINDOW_S:.0f} s window)"),
                           column_shares=[1, 2]),
            rrb.Horizontal(rrb.TimeSeriesView(origin="/count", name="evaluations"),
                           rrb.TimeSeriesView(origin="/problems",
                                              name="failures, rejections, re-issues")),
        ]
    right = []
    if champion:
        from .viz_champion import NETWORK_KEY, raster_bounds

        (x0, x1), (y0, y1) = raster_bounds()
        right = [
            rrb.Spatial3DView(origin="/champion/body", name="champion body (re-simulated)",
                              eye_controls=rrb.EyeControls3D(
                                  kind=rrb.Eye3DKind.Orbital, position=[-0.35, -0.5, 0.3],
                                  look_target=[0.0, 0.0, 0.0],
                                  tracking_entity="/champion/body/torso")),
            rrb.Spatial2DView(origin="/champion/raster", name="champion gait raster "
                              "(bars: foot raised; shaded: unstable)",
                              visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1],
                                                               y_range=[y0, y1])),
            rrb.Horizontal(rrb.Spatial2DView(origin="/champion/network",
                                             name=f"champion network ({NETWORK_KEY})"),
                           rrb.TextDocumentView(origin="/champion/info", name="champion")),
        ]
    if run:
        right.append(rrb.TextLogView(origin="/log", name="events"))
    cols = [rrb.Vertical(*left)] if left else []
    cols += [rrb.Vertical(*right)] if right else []
    timeline = "event" if run else "cycle"
    return rrb.Blueprint(rrb.Horizontal(*cols), rrb.TimePanel(timeline=timeline),
                         collapse_panels=True)


