"""What the live view shows, read back from the monitor's calls (no viewer needed): rates
over a window, the champion card a viewer picks on the ``event`` timeline, the colour map,
the progress panel."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.coordinator import viz_rerun as V
from sgoce_dist.coordinator import viz_run as R
from sgoce_dist.coordinator.monitor import Monitor

from .test_monitor import NULL_EXP, SIM_EXP, drive


class FakeRec:
    """Records every ``log`` call with the timeline values current at the call."""

    def __init__(self) -> None:
        self.time: dict[str, int] = {}
        self.rows: list[tuple[dict, str, object]] = []

    def set_time(self, timeline: str, *, sequence=None, timestamp=None) -> None:
        self.time[timeline] = int(sequence if sequence is not None
                                  else np.datetime64(timestamp, "ns").astype(np.int64))

    def disable_timeline(self, timeline: str) -> None:
        self.time.pop(timeline, None)

    def log(self, path: str, arch, static: bool = False) -> None:
        self.rows.append(({} if static else dict(self.time), path, arch))

    def send_columns(self, path: str, indexes, columns) -> None:
        self.rows.append(({"columns": True}, path, columns))

    def flush(self) -> None:
        pass

    def latest_at(self, path: str, timeline: str, t: int):
        """What a viewer shows for ``path`` at ``t``: the latest row at or before ``t``,
        the later-logged row winning a tie."""
        best = None
        for i, (tp, p, arch) in enumerate(self.rows):
            if (p == path and timeline in tp and tp[timeline] <= t
                    and (best is None or (tp[timeline], i) >= best[0])):
                best = ((tp[timeline], i), arch)
        return None if best is None else best[1]

    def scalars(self, path: str) -> list[float]:
        return [a.scalars.as_arrow_array().to_pylist()[0]
                for _tp, p, a in self.rows if p == path and hasattr(a, "scalars")]


class FakeSink(V.Sink):
    def __init__(self) -> None:  # no Rerun recording: calls land in FakeRec
        self.rec, self.server, self.memory = FakeRec(), None, None

    def close(self, keep_server: bool = False) -> None:
        pass


def text(arch) -> str:
    return arch.text.as_arrow_array().to_pylist()[0]


def test_rate_window_is_counted_over_the_window_and_never_spikes():
    w = R.RateWindow(window_s=30.0, min_span_s=1.0)
    s = 1_000_000_000
    w.add(0, 0)
    assert w.rate is None
    w.add(s // 2, 5)
    assert w.rate is None  # half a second: too short to be a rate
    w.add(10 * s, 90)
    assert w.rate == pytest.approx(9.0)
    w.add(10 * s + 1_000_000, 95)  # a close-time sample 1 ms later
    assert w.rate == pytest.approx(95 / 10.001)
    w.add(60 * s, 600)  # the samples older than 30 s go, the newest before them stays
    assert w.samples[0] == (10 * s + 1_000_000, 95)
    assert w.rate == pytest.approx(505 / 49.999)


def test_rates_at_close_stay_near_the_true_rate():
    """100 results 0.1 s apart (10 evaluations/s), then the summary 1 ms after the last:
    no logged rate may read like hundreds per second."""
    sink = FakeSink()
    mon = Monitor(sink, resim=False, interval_s=1.0)
    t0 = 1_700_000_000 * 10**9
    clock = iter(range(t0, t0 + 10**12, 100_000_000))
    real = mon.write
    mon.write = lambda topic, obj, t_ns=None: real(topic, obj, next(clock))
    drive(mon, NULL_EXP, budget=80)
    real("/summary", {"integrated": mon.integrated, "done": True}, mon._t + 1_000_000)
    mon.close()
    run = sink.rec.scalars("rate/run")
    worker = sink.rec.scalars("rate/worker/w0")
    assert run and worker
    true = mon.integrated / ((mon._t - t0) / 1e9)  # records (not results) are 0.1 s apart
    assert max(run) < 1.5 * true and max(worker) < 1.5 * true, (max(run), max(worker), true)
    assert sink.rec.latest_at("progress", "event", mon.integrated) is not None
    card = text(sink.rec.latest_at("progress", "event", mon.integrated))
    assert f"**{mon.integrated} / {mon.integrated} evaluations** (100.0 %)" in card
    assert "ETA: done" in card


def test_the_champion_card_a_viewer_shows_carries_the_resimulation_check():
    pytest.importorskip("mujoco")
    sink = FakeSink()
    mon = Monitor(sink, interval_s=0.0)
    ev = drive(mon, SIM_EXP, budget=6)
    mon.close()
    assert mon.resim_results and all(r["identical"] for r in mon.resim_results)
    champ = ev.snapshot()["champion"]["eval_id"]
    shown = text(sink.rec.latest_at("champion/info", "event", mon.integrated))
    assert f"eval {champ} " in shown
    assert "bit-identical" in shown, shown
    # the card and the network of each champion share one stamp: the event it was found
    stamps = [tp["event"] for tp, p, _a in sink.rec.rows if p == "champion/info"]
    assert stamps.count(mon.champion["event"]) == 2  # its first card, then the checked one


def test_colormap_is_viridis_with_red_for_failed_and_never_grey():
    c = R.colormap(np.array([0.0, 1.0, -1.0, np.nan]))
    assert c[0].tolist() == [68, 1, 84] and c[1].tolist() == [253, 231, 37]
    assert c[2].tolist() == list(R.FAILED) and c[3].tolist() == list(R.EMPTY)
    ramp = R.colormap(np.linspace(0, 1, 201)).astype(int)
    spread = ramp.max(axis=1) - ramp.min(axis=1)  # grey = all channels alike
    assert spread.min() > 60, spread.min()
    lum = ramp @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(lum) > 0)  # brightness rises monotonically with fitness


def test_progress_text():
    t = R.progress_text(150, 600, 400, 200, 2.5, 0.75, 2, 16)
    assert "**150 / 600 evaluations** (25.0 %)" in t
    assert "offspring events: 0 / 400" in t  # still in the initial population
    assert "ETA: 180 s" in t  # (600 - 150) / 2.5
    assert "workers: 2, in flight: 16" in t
    assert "evaluations/s (last 30 s): -" in R.progress_text(3, 600, 400, 200, None,
                                                           -np.inf, None, None)


def test_islands_are_named_run_wide():
    """A coordinator holding islands 2 and 3 of a run draws them as islands 2 and 3."""
    sink = FakeSink()
    mon = Monitor(sink, resim=False, interval_s=0.0)
    real = mon.write

    def write(topic, obj, t_ns=None):
        real(topic, {**obj, "island_base": 2} if topic == "/run" else obj, t_ns)

    mon.write = write
    drive(mon, NULL_EXP, budget=20)
    mon.close()
    paths = {p for _tp, p, _a in sink.rec.rows}
    assert {"fitness/island2/best", "fitness/island3/best", "ring/island2",
            "ring/island3", "ring/circle/island2", "ring/circle/island3",
            "ring/circle/key2"} <= paths  # nothing another coordinator's islands would use
    assert not any(p.startswith(("fitness/island0", "ring/island0", "ring/circle/island0"))
                   for p in paths)
    assert mon.champion["island"] in (2, 3)


def test_another_coordinators_island_gets_a_tab_once_migrants_come_from_it(monkeypatch):
    layouts, sent = [], []
    real = V.blueprint
    monkeypatch.setattr(V, "blueprint", lambda *a, **k: layouts.append(k.get("islands"))
                        or real(*a, **k))
    sink = FakeSink()
    sink.rec.send_blueprint = sent.append
    mon = Monitor(sink, resim=False, interval_s=0.0)
    exp = {**SIM_EXP, "evaluator": {"kind": "null"}}
    mon.write("/run", {"run": "r", "experiment": exp, "seed": 0, "budget": 1,
                       "island_base": 0}, 1)
    for _ in range(2):  # the same island twice: one new layout
        mon.write("/migration", {"direction": "in", "src_island": 3, "dst_island": 0,
                                 "migrants": []}, 2)
    mon.close()
    assert len(sent) == 1 and layouts == [[0, 3]]
