"""The live view in a real browser: a run's recording served by ``rerun --serve-web``,
loaded in headless Chromium (software WebGL), its default layout screenshotted at the end
of the run and checked by colour: the viewer loaded, the fitness plot has its curve, the
body, the rings' colour key and the network are drawn."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from sgoce_dist.coordinator.monitor import Monitor
from sgoce_dist.core.experiment import validate_experiment

from ..coordinator.test_monitor import drive
from .browser import decode, find_browser, free_port, group, shoot_until, wait_http

BROWSER = find_browser()
pytestmark = [
    pytest.mark.skipif(BROWSER is None, reason="no Chromium on this machine (.ci/run installs "
                       "it with apt-get; elsewhere: apt-get install chromium)"),
    pytest.mark.timeout(420),
]
RERUN = Path(sys.executable).parent / "rerun"
EXP = validate_experiment({
    "experiment": {"name": "browser"}, "setup": {"builder": "locomotion"},
    "evolution": {"pop_size": 10, "radius": 2},
    "evaluator": {"kind": "sim", "fitness": "locomotion", "duration_cycles": 300},
})
FITNESS_BLUE = (31, 119, 180)   # island 0's best curve (viz_run.ISLAND_COLOURS)
VIRIDIS_TOP = (253, 231, 37)    # the rings' key, best end
EXC, INH = (220, 50, 40), (40, 90, 220)


def region(img: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    h, w, _ = img.shape
    return img[int(y0 * h):int(y1 * h), int(x0 * w):int(x1 * w)]


def count(img: np.ndarray, colour: tuple[int, int, int], tol: int = 30) -> int:
    return int((np.abs(img - np.array(colour)).max(axis=2) <= tol).sum())


def bluish(img: np.ndarray) -> int:
    """Pixels of the lit torso (base colour 120, 120, 200): clearly more blue than red/green."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((b > r + 40) & (b > g + 40) & (r > 60)).sum())


# the default layout, as fractions of the window: run views left, the champion's right
FITNESS = (0.0, 0.5, 0.05, 0.23)
BODY = (0.5, 1.0, 0.05, 0.23)
RINGS = (0.0, 0.25, 0.25, 0.44)
NETWORK = (0.5, 0.75, 0.46, 0.64)


def ready(img: np.ndarray) -> bool:
    return count(region(img, *FITNESS), FITNESS_BLUE, 20) > 100 and \
        bluish(region(img, *BODY)) > 500


def test_default_layout_at_the_end_of_a_run(tmp_path):
    pytest.importorskip("websockets")
    pytest.importorskip("mujoco")
    rrd = tmp_path / "run.rrd"
    mon = Monitor(f"save:{rrd}", interval_s=0.0)
    drive(mon, EXP, budget=20)
    mon.close()
    assert mon.resim_results and all(r["identical"] for r in mon.resim_results)
    web, grpc = free_port(), free_port()
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    cmd = [str(RERUN), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
           "--port", str(grpc), str(rrd)]
    with group(cmd, tmp_path / "rerun.log", env) as server:
        wait_http(f"http://127.0.0.1:{web}/", 60, server)
        url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}"
               "%2Frelay")
        png, took = shoot_until(BROWSER, url, ready, tmp_path)
    (tmp_path / "end_of_run.png").write_bytes(png)
    with pytest.raises(ProcessLookupError):  # the server's whole group is gone
        os.killpg(server.pid, 0)
    img = decode(png)
    assert img.std() > 20, "the page is blank"
    for name, box in (("fitness", FITNESS), ("body", BODY), ("rings", RINGS),
                      ("network", NETWORK)):
        assert region(img, *box).std() > 10, f"the {name} panel is blank"
    assert count(region(img, *FITNESS), FITNESS_BLUE, 20) > 100, "no fitness curve"
    assert bluish(region(img, *BODY)) > 500, "no body"
    assert count(region(img, *RINGS), VIRIDIS_TOP) > 10, "no colour key by the rings"
    net = region(img, *NETWORK)
    assert count(net, EXC) > 50 and count(net, INH) > 50, "no network links"
    print(f"view ready after {took:.0f} s")
