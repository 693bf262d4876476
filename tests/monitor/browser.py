"""Headless Chromium driven over its DevTools protocol, for screenshots of Rerun's web
viewer (software WebGL). Every process started here runs in its own process group and is
killed with it."""

from __future__ import annotations

import asyncio
import base64
import contextlib
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def find_browser() -> str | None:
    return next((p for b in BROWSERS if (p := shutil.which(b))), None)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def kill_group(p: subprocess.Popen) -> None:
    """SIGTERM, then SIGKILL, the process group of ``p`` (its own session)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            return
        end = time.monotonic() + 5
        while time.monotonic() < end:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(0.1)
            try:
                os.killpg(p.pid, 0)
            except ProcessLookupError:
                return


@contextlib.contextmanager
def group(cmd: list[str], log: Path, env: dict | None = None) -> Iterator[subprocess.Popen]:
    with open(log, "wb") as out:
        p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=out, env=env,
                             start_new_session=True)
    try:
        yield p
    finally:
        kill_group(p)


def wait_http(url: str, timeout: float, proc: subprocess.Popen) -> bytes:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"{proc.args[0]} exited with {proc.returncode}")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                return r.read()
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"nothing served at {url} within {timeout} s")


def decode(png: bytes) -> np.ndarray:
    """(H, W, 3) int array of a PNG."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), int)


def same(a: np.ndarray, b: np.ndarray, tol: float = 0.002) -> bool:
    """Whether two screenshots differ in at most ``tol`` of their pixels."""
    return a.shape == b.shape and float((a != b).any(axis=2).mean()) <= tol


class DevTools:
    """One page of a headless Chromium, over its DevTools websocket."""

    def __init__(self, ws) -> None:
        self.ws, self.n = ws, 0

    async def call(self, method: str, **params) -> dict:
        self.n += 1
        await self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            m = json.loads(await self.ws.recv())
            if m.get("id") == self.n:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m["result"]

    async def screenshot(self) -> bytes:
        return base64.b64decode((await self.call("Page.captureScreenshot",
                                                 format="png"))["data"])


def chromium_cmd(browser: str, port: int, profile: Path, size: tuple[int, int]) -> list[str]:
    return [browser, "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--no-first-run", "--disable-gpu-sandbox",
            f"--remote-debugging-port={port}", f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}", "about:blank"]


def shoot_until(browser: str, url: str, ready, workdir: Path, size=(1600, 1000),
                timeout: float = 240.0, every: float = 5.0) -> tuple[bytes, float]:
    """Load ``url``; screenshot every ``every`` s until ``ready(image)`` holds and the
    screenshot equals the one before (the recording has finished streaming in and the
    view has settled). Returns the last screenshot (PNG) and the seconds it took."""
    import websockets

    port = free_port()
    with group(chromium_cmd(browser, port, workdir / "profile", size),
               workdir / "chromium.log") as proc:
        tabs = json.loads(wait_http(f"http://127.0.0.1:{port}/json", 60, proc))
        ws_url = next(t["webSocketDebuggerUrl"] for t in tabs if t["type"] == "page")

        async def run() -> tuple[bytes, float]:
            async with websockets.connect(ws_url, max_size=2**28) as ws:
                dt = DevTools(ws)
                await dt.call("Emulation.setDeviceMetricsOverride", width=size[0],
                              height=size[1], deviceScaleFactor=1, mobile=False)
                t0 = time.monotonic()
                await dt.call("Page.navigate", url=url)
                last = None
                while time.monotonic() - t0 < timeout:
                    await asyncio.sleep(every)
                    png = await dt.screenshot()
                    (workdir / "last.png").write_bytes(png)
                    img = decode(png)
                    if ready(img) and last is not None and same(img, last):
                        return png, time.monotonic() - t0
                    last = img
                raise TimeoutError(f"the view was not ready within {timeout} s "
                                   f"(last screenshot kept in {workdir})")

        return asyncio.run(run())
