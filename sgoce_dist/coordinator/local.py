"""This machine's side of a run: free loopback ports, and the local ``sgoce worker``
processes ``evolve`` starts (each in its own session) and stops (SIGTERM, then SIGKILL)."""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import socket
import subprocess
import sys
import time


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint_free(endpoint: str) -> bool:
    """False when a ``tcp/HOST:PORT`` endpoint's address is already bound here (other
    endpoint forms are left to Zenoh)."""
    proto, _, addr = endpoint.partition("/")
    host, _, port = addr.rpartition(":")
    if proto != "tcp" or not port.isdigit() or int(port) == 0:
        return True
    host = host.strip("[]") or "0.0.0.0"
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Zenoh: TIME_WAIT is free
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            return exc.errno != errno.EADDRINUSE
    return True


def spawn_workers(n: int, endpoint: str, run: str, slots: int, lease_ms: int | None,
                  zenoh_config: str | None, log_level: str,
                  extra: list[str] | None = None) -> list[subprocess.Popen]:
    """Start ``n`` ``sgoce worker`` processes for ``run`` connected to ``endpoint``, each in
    its own session, each told this process's pid (they exit when it is gone)."""
    procs = []
    for i in range(n):
        cmd = [sys.executable, "-m", "sgoce_dist.cli", "worker", "--connect", endpoint,
               "--run", run, "--slots", str(slots), "--id", f"{run[:40]}-w{i}-{os.getpid()}",
               "--parent-pid", str(os.getpid()), "--log-level", log_level]
        if lease_ms:
            cmd += ["--lease-ms", str(lease_ms)]
        if zenoh_config:
            cmd += ["--zenoh-config", zenoh_config]
        cmd += extra or []
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True))
    return procs


def stop_workers(procs: list[subprocess.Popen], grace: float = 3.0) -> None:
    """SIGTERM every worker still running (they hand back what they hold and leave), then
    SIGKILL any still there after ``grace`` s."""
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(signal.SIGTERM)
    t_end = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.05, t_end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
