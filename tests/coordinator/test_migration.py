"""Two coordinators (one island each) exchange migrants over Zenoh (migrants/<island>)."""

from __future__ import annotations

import pytest

from .helpers import check_complete, free_port, write_experiment

pytestmark = pytest.mark.timeout(60)


def test_two_coordinators_exchange_migrants(procs, tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.005)
    ep_a, ep_b = (f"tcp/127.0.0.1:{free_port()}" for _ in range(2))
    common = ["--budget", "300", "--workers", "1", "--run", "mig", "--quiet",
              "--migrate-every", "50", "--log-level", "INFO"]
    a = procs.start(["evolve", str(exp), *common, "--id", "ca", "--listen", ep_a,
                     "--island-base", "0", "--migrate-to", "1", "--out", str(tmp_path / "a"),
                     "--seed", "1"], tmp_path / "a.log")
    b = procs.start(["evolve", str(exp), *common, "--id", "cb", "--listen", ep_b,
                     "--connect", ep_a, "--island-base", "1", "--migrate-to", "0",
                     "--out", str(tmp_path / "b"), "--seed", "2"], tmp_path / "b.log")
    assert a.wait(timeout=40) == 0, (tmp_path / "a.log").read_text()
    assert b.wait(timeout=40) == 0, (tmp_path / "b.log").read_text()
    for me, other, isl in (("a", "cb", 0), ("b", "ca", 1)):
        f = check_complete(tmp_path / me / "run.mcap", 308)
        mig = [m for t, m in f["records"] if t == "/migration"]
        out = [m for m in mig if m["direction"] == "out"]
        assert len(out) == 6 and all(m["src_island"] == isl for m in out)
        inc = [m for m in mig if m["direction"] == "in"]
        # what arrives depends on timing (unordered by nature): while the other
        # coordinator runs, its emigrants are integrated here
        assert inc and all(m["coordinator"] == other and m["dst_island"] == isl for m in inc)
        assert any(e["type"] == "migrate" and e["source"] == "external"
                   for m in inc for e in m["events"])
