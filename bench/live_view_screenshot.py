"""Screenshot of a saved recording in Rerun's web viewer (headless Chromium), as in
``docs/monitoring.md``: ``python bench/live_view_screenshot.py RUN.rrd OUT.png``.

The same machinery as the browser test (``tests/monitor/browser.py``): the recording is
served by ``rerun --serve-web --bind 127.0.0.1``, the page screenshotted once the fitness
plot and the body are drawn and two screenshots agree; prints how long the view took.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.monitor.browser import find_browser, free_port, group, shoot_until, wait_http  # noqa: E402
from tests.monitor.test_browser import RERUN, ready  # noqa: E402


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    rrd, out = Path(sys.argv[1]).resolve(), Path(sys.argv[2])
    browser = find_browser()
    if browser is None:
        print("no Chromium found (apt-get install chromium)", file=sys.stderr)
        return 2
    web, grpc = free_port(), free_port()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cmd = [str(RERUN), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port",
               str(web), "--port", str(grpc), str(rrd)]
        with group(cmd, work / "rerun.log", {**os.environ, "RERUN_ANALYTICS": "0"}) as srv:
            wait_http(f"http://127.0.0.1:{web}/", 60, srv)
            url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}"
                   "%2Frelay")
            png, took = shoot_until(browser, url, ready, work)
    out.write_bytes(png)
    print(f"{out}: the view was ready after {took:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
