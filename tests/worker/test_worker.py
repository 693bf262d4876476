"""The worker as a real process over real Zenoh, driven by a test-side 'coordinator'."""

from __future__ import annotations

import contextlib
import math
import queue
import re
import signal
import subprocess
import sys
import time

import msgpack
import pytest
import zenoh

from sgoce_dist import protocol as P
from sgoce_dist.worker.evaluators import make_evaluator

from ..coordinator.helpers import env, free_port

pytestmark = pytest.mark.timeout(60)

EXP = {"experiment": {"name": "w"}, "setup": {"builder": "locomotion"},
       "evaluator": {"kind": "null", "nan_fraction": 0.0}}
GENOME = {"subprograms": [{"o": ["DIE"], "a": [0], "p": [[]], "v": [None]}]}


def test_null_evaluator_is_deterministic_and_safe():
    ev = make_evaluator(EXP)
    a, b = ev(GENOME, 1), ev(GENOME, 1)
    assert a == b and 0 <= a["fitness"] < 1 and not a["failed"]
    assert ev(GENOME, 2)["fitness"] != a["fitness"]
    nan = make_evaluator({**EXP, "evaluator": {"kind": "null", "nan_fraction": 1.0}})
    r = nan(GENOME, 1)
    assert r["failed"] and r["reason"] == "non-finite fitness" and r["fitness"] == -math.inf
    boom = make_evaluator({**EXP, "evaluator": {"kind": "null", "fail_fraction": 1.0}})
    assert "injected failure" in boom(GENOME, 1)["reason"]
    with pytest.raises(ValueError):
        make_evaluator({**EXP, "evaluator": {"kind": "nope"}})


def test_sleep_evaluator_takes_its_time():
    ev = make_evaluator({**EXP, "evaluator": {"kind": "sleep", "seconds": 0.05}})
    t = time.perf_counter()
    ev(GENOME, 0)
    assert time.perf_counter() - t >= 0.05


@pytest.fixture
def harness(tmp_path, request):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    cfg = P.zenoh_config(listen=[ep])
    results: queue.SimpleQueue = queue.SimpleQueue()
    tokens: queue.SimpleQueue = queue.SimpleQueue()
    h = P.config_hash(EXP)
    payload = P.pack(P.make_config(h, EXP))
    queries = []
    logf = open(tmp_path / "worker.log", "wb")  # noqa: SIM115
    with zenoh.open(cfg) as s:
        def on_q(q):
            queries.append(str(q.key_expr))
            if str(q.key_expr) == P.key_config("r", h):
                q.reply(str(q.key_expr), payload)

        decls = coordinator_side(s, on_q, results, tokens)
        p = subprocess.Popen([sys.executable, "-m", "sgoce_dist.cli", "worker", "--connect", ep,
                              "--run", "r", "--id", "w1", "--slots", "2",
                              *getattr(request, "param", [])], env=env(),
                             stdout=logf, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            tok = tokens.get(timeout=15)
            wid = tok.split("/")[4]
            WID[0] = wid
            yield {"s": s, "results": results, "hash": h, "token": tok, "proc": p, "wid": wid,
                   "queries": queries, "log": tmp_path / "worker.log"}
        finally:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            for d in decls:
                d.undeclare()
            logf.close()


def coordinator_side(s, on_query, results: queue.SimpleQueue, tokens: queue.SimpleQueue):
    """What a coordinator declares for run ``r`` (id ``c0``): the config queryable, the
    results subscriber and the worker-token subscriber, feeding ``results`` / ``tokens``."""
    return [s.declare_queryable(P.key_config_all("r"), on_query),
            s.declare_subscriber(P.key_results("r", "c0"),
                                 lambda smp: results.put(bytes(smp.payload.to_bytes()))),
            s.liveliness().declare_subscriber(P.key_alive_workers("r"),
                                              lambda smp: tokens.put(str(smp.key_expr)),
                                              history=True)]


WID = ["w1"]  # the harness worker's address (its label "w1" + "." + its session)


def send(s, msg_or_bytes, wid=None):
    data = msg_or_bytes if isinstance(msg_or_bytes, bytes) else P.pack(msg_or_bytes)
    # BLOCK, as the coordinator sends: Zenoh's default for puts (DROP) may drop a message,
    # e.g. the 16 MiB one below, when the link's queue is full
    s.put(P.key_worker_eval("r", wid or WID[0]), data,
          congestion_control=zenoh.CongestionControl.BLOCK)


def request(h, ids, attempt=1, **over):
    items = [{"eval_id": i, "attempt": attempt, "seed": i, "genome": GENOME, "deadline": 1e12}
             for i in ids]
    m = P.make_eval_request("r", "c0", WID[0], h, items)
    m.update(over)
    return m


def get_results(q, n, timeout=10):
    out, t_end = [], time.monotonic() + timeout
    while len(out) < n and time.monotonic() < t_end:
        try:
            m = P.decode(q.get(timeout=0.2), ("eval_res", "eval_nack"))
        except queue.Empty:
            continue
        assert m, m
        out += [(m["t"], m["worker"], it) for it in m["items"]]
    return out


def test_worker_announces_fetches_config_once_and_evaluates(harness):
    wid = harness["wid"]
    assert re.fullmatch(r"w1\.[0-9a-f]{8}", wid)  # the label and this process's session
    v = f"{P.PROTOCOL_MAJOR}.{P.PROTOCOL_MINOR}"
    assert harness["token"] == f"sgoce/r/alive/worker/{wid}/sim/2/{v}"
    s, h = harness["s"], harness["hash"]
    send(s, request(h, [0, 1, 2]))
    send(s, request(h, [3, 4], attempt=2))
    out = get_results(harness["results"], 5)
    assert sorted(it["eval_id"] for _, _, it in out) == [0, 1, 2, 3, 4]
    assert all(t == "eval_res" and w == wid for t, w, _ in out)
    it = next(it for _, _, it in out if it["eval_id"] == 3)
    assert it["attempt"] == 2 and it["t_recv"] <= it["t_start"] <= it["t_end"]
    ref = make_evaluator(EXP)(GENOME, 3)
    assert it["fitness"] == ref["fitness"]
    assert harness["queries"] == [P.key_config("r", h)]   # fetched once, then cached


@pytest.mark.parametrize("harness", [["--coalesce-ms", "500"]], indirect=True)
def test_results_finishing_together_share_a_message(harness):
    """Six one-item requests sent at once: their results wait up to 0.5 s for each other,
    so they come back in fewer messages than requests (each would go alone otherwise)."""
    s, h = harness["s"], harness["hash"]
    for i in range(6):
        send(s, request(h, [i]))
    msgs, ids, t_end = 0, [], time.monotonic() + 10
    while len(ids) < 6 and time.monotonic() < t_end:
        try:
            m = P.decode(harness["results"].get(timeout=0.2), "eval_res")
        except queue.Empty:
            continue
        msgs += 1
        ids += [it["eval_id"] for it in m["items"]]
    assert sorted(ids) == list(range(6)) and msgs <= 3, (msgs, ids)


def test_items_past_their_deadline_are_dropped_unanswered(harness):
    s, h = harness["s"], harness["hash"]
    m = request(h, [20, 21])
    m["items"][0]["deadline"] = time.time() - 5.0   # the coordinator re-issued it already
    send(s, m)
    out = get_results(harness["results"], 1)
    assert [(t, it["eval_id"]) for t, _, it in out] == [("eval_res", 21)]
    text = harness["log"].read_text()
    assert "dropped 1 evaluations" in text and "past their deadline" in text


def test_a_batch_that_would_start_after_its_deadline_is_not_evaluated():
    from sgoce_dist.worker.evaluators import pool_evaluate
    from sgoce_dist.worker.node import Worker

    calls = []

    def ev(genomes, seeds):
        calls.append(seeds)
        return [{"fitness": 1.0}] * len(seeds)

    assert Worker._timed(ev, [GENOME], [1], time.time() - 1)[0] is None and calls == []
    assert Worker._timed(ev, [GENOME], [1], time.time() + 60)[0] == [{"fitness": 1.0}]
    # in a pool process the evaluator is not even built
    assert pool_evaluate("h", {"evaluator": {"kind": "nope"}}, [GENOME], [1], 0.0)[0] is None
    w = Worker(run="r", wid="w")
    items = [{"eval_id": i, "deadline": d} for i, d in enumerate((10.0, 30.0, 20.0))]
    assert [it["eval_id"] for it in w._live(items, 20.0)] == [1, 2] and w.dropped == 1


def test_worker_survives_bad_messages(harness):
    s, h = harness["s"], harness["hash"]
    bad = [b"\xc1\xc1\xc1", msgpack.packb("hello"), P.pack({**request(h, [9]), "v": [7, 0]}),
           P.pack({**request(h, [9]), "t": "eval_res"}), b"\x00" * (P.MAX_REQUEST_BYTES + 10),
           P.pack(request(h, [9], worker="someone-else")),
           P.pack(request(h, [9], items=[{"eval_id": "x"}])),
           P.pack(request(h, [9], items=[{"eval_id": 9, "attempt": 1, "seed": 1,
                                          "genome": GENOME, "deadline": math.nan}]))]
    for b in bad:
        send(s, b)
    send(s, request("0" * 32, [10]))                 # a config nobody serves: nack
    send(s, request(h, [11]))
    out = get_results(harness["results"], 2, timeout=30)
    kinds = {(t, it["eval_id"]) for t, _, it in out}
    assert kinds == {("eval_nack", 10), ("eval_res", 11)}
    assert harness["proc"].poll() is None
    harness["proc"].send_signal(signal.SIGTERM)
    harness["proc"].wait(timeout=5)
    text = harness["log"].read_text()
    for reason in ("malformed", "version", "wrong_type", "oversized", "wrong_worker",
                   "non_finite"):
        assert f"({reason}," in text, reason
    assert "speaks protocol 7.0" in text


def test_sigterm_hands_back_queued_work_at_once_and_running_work_after_the_drain(tmp_path):
    """A 1-slot worker holding a running 30 s evaluation and a queued one: SIGTERM hands
    the queued one back at once (leaving nack), the running one when --drain-s (1 s) is
    over, and the process exits 0 without waiting for the evaluation."""
    exp = {"experiment": {"name": "w"}, "setup": {"builder": "locomotion"},
           "evaluator": {"kind": "sleep", "seconds": 30.0}}
    ep = f"tcp/127.0.0.1:{free_port()}"
    results: queue.SimpleQueue = queue.SimpleQueue()
    tokens: queue.SimpleQueue = queue.SimpleQueue()
    h = P.config_hash(exp)
    payload = P.pack(P.make_config(h, exp))
    with zenoh.open(P.zenoh_config(listen=[ep])) as s:
        decls = coordinator_side(s, lambda q: q.reply(str(q.key_expr), payload), results,
                                 tokens)
        p = subprocess.Popen([sys.executable, "-m", "sgoce_dist.cli", "worker", "--connect", ep,
                              "--run", "r", "--id", "lv", "--drain-s", "1"], env=env(),
                             stdout=subprocess.DEVNULL, stderr=open(tmp_path / "w.log", "wb"),  # noqa: SIM115
                             start_new_session=True)
        try:
            wid = tokens.get(timeout=15).split("/")[4]
            for eid in (0, 1):  # two messages: two tasks for the single slot
                items = [{"eval_id": eid, "attempt": 1, "seed": eid, "genome": GENOME,
                          "deadline": 1e12}]
                s.put(P.key_worker_eval("r", wid),
                      P.pack(P.make_eval_request("r", "c0", wid, h, items)))
                time.sleep(0.5)  # the config fetched, eval 0 running, then eval 1 queued
            t0 = time.monotonic()
            p.send_signal(signal.SIGTERM)
            got = []
            while len({it["eval_id"] for _, it in got}) < 2 and time.monotonic() - t0 < 10:
                with contextlib.suppress(queue.Empty):
                    m = P.decode(results.get(timeout=0.2), ("eval_res", "eval_nack"))
                    assert m and m["t"] == "eval_nack" and m.get("leaving") is True, m
                    got += [(time.monotonic() - t0, it) for it in m["items"]]
            when = {it["eval_id"]: t for t, it in got}
            assert set(when) == {0, 1}, (got, (tmp_path / "w.log").read_text())
            assert when[1] < 0.8 and 0.9 < when[0] < 5.0, got
            assert "not finished within 1 s" in next(it["reason"] for _, it in got
                                                     if it["eval_id"] == 0)
            assert p.wait(timeout=5) == 0
            assert time.monotonic() - t0 < 6
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
            for d in decls:
                d.undeclare()



def test_a_malformed_endpoint_is_one_line_and_exit_2():
    for args, needle in ((["--connect", "127.0.0.1:7447"], "e.g. tcp/127.0.0.1:7447"),
                         (["--connect", "tcp/127.0.0.1:1", "--zenoh-set", "a/b=x"],
                          "the value is not JSON")):
        r = subprocess.run([sys.executable, "-m", "sgoce_dist.cli", "worker", *args],
                           env=env(), capture_output=True, text=True, timeout=30)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


def test_a_worker_says_when_nothing_is_reachable(tmp_path):
    log = tmp_path / "w.log"
    with open(log, "wb") as f:
        p = subprocess.Popen([sys.executable, "-m", "sgoce_dist.cli", "worker", "--connect",
                              f"tcp/127.0.0.1:{free_port()}", "--run", "r"], env=env(),
                             stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
        try:
            t_end = time.monotonic() + 20
            while time.monotonic() < t_end and "nothing reachable" not in log.read_text():
                time.sleep(0.1)
            assert "nothing reachable at tcp/127.0.0.1:" in log.read_text()
        finally:
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=10)


def test_an_embedded_worker_whose_parent_died_before_it_connected_exits():
    """--parent-pid names a process that is not its parent (as when the coordinator died
    before listening): the worker must not retry forever as an orphan."""
    r = subprocess.run([sys.executable, "-m", "sgoce_dist.cli", "worker", "--connect",
                        f"tcp/127.0.0.1:{free_port()}", "--run", "r", "--parent-pid", "1"],
                       env=env(), capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and "parent 1 gone before anything was reachable" in r.stderr
