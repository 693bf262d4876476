"""The coordinator's robot desk: which evaluations go to robots, one trial per robot,
results logged beside the simulated ones, robots that vanish or stay silent."""

from __future__ import annotations

import math

import pytest

from sgoce_dist import protocol as P
from sgoce_dist.coordinator.robots import RobotDesk, RobotPlan, RobotPlanError

BASE = {"experiment": {"name": "t"}, "setup": {"builder": "locomotion"},
        "evaluator": {"kind": "sim"}}


def desk(**robot):
    logged = []
    plan = RobotPlan.of({**BASE, "robot": robot})
    return RobotDesk(plan, "r", "c0", lambda t, m: logged.append((t, m))), logged


def tok(wid):
    return P.WorkerToken(wid, "robot", 1, P.VERSION)


def sim(f):
    return {"fitness": f, "terms": {"distance": f}, "failed": False}


def test_plan_replaces_the_evaluator_and_checks_its_keys():
    plan = RobotPlan.of({**BASE, "robot": {"evaluator": {"duration_cycles": 50}}})
    assert plan.send == "champions" and plan.experiment["evaluator"] == {
        "duration_cycles": 50, "kind": "robot"}
    assert "robot" not in plan.experiment and plan.hash == P.config_hash(plan.experiment)
    assert RobotPlan.of(BASE) is None
    for bad, words in [({"send": "all"}, "send"), ({"send": "every"}, "every"),
                       ({"evaluator": {"kind": "sim"}}, "kind"),
                       ({"evaluator": {"duration_cycle": 5}}, "unknown key"),
                       ({"deadline_s": 0}, "deadline_s"), ({"wait": 1}, "unknown key")]:
        with pytest.raises(RobotPlanError, match=words):
            RobotPlan.of({**BASE, "robot": bad})


def test_champions_only_the_latest_waits_and_one_trial_per_robot():
    d, logged = desk()
    for eid, f in enumerate([0.1, 0.05, 0.3, 0.2, 0.4]):
        d.offer(eid, {"g": eid}, 100 + eid, sim(f))
    assert [q["eval_id"] for q in d.queue] == [4]  # 0 and 2 were superseded by 4
    assert d.pump(now=0.0) == []  # no robot yet
    d.joined(tok("sect.1"), "k1")
    (key, payload), = d.pump(now=0.0)
    assert key == P.key_worker_eval("r", "sect.1")
    msg = P.decode(payload, "eval_req", run="r")
    assert msg["config"] == d.plan.hash and msg["items"][0]["seed"] == 104
    assert msg["items"][0]["deadline"] == 600.0
    d.offer(5, {"g": 5}, 105, sim(0.9))
    assert d.pump(now=1.0) == [] and d.busy()  # the robot is busy: 5 waits
    res = {"eval_id": 4, "attempt": 1, "fitness": 0.25, "terms": {"distance": 0.25},
           "failed": False, "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0,
           "info": {"gait": "tripod"}}
    assert d.handle({"t": "eval_res", "worker": "sect.1", "items": [res]})
    rec = [m for t, m in logged if t == "/robot_result"][0]
    assert rec["eval_id"] == 4 and rec["sim"]["fitness"] == 0.4
    assert rec["gap"] == pytest.approx(0.25 - 0.4) and rec["info"]["gait"] == "tripod"
    assert [P.decode(p, "eval_req")["items"][0]["eval_id"] for _, p in d.pump()] == [5]
    assert not d.handle({"t": "eval_res", "worker": "w-sim.1", "items": [res]})


def test_every_kth_nacks_vanishing_and_deadlines():
    d, logged = desk(send="every", every=3, deadline_s=10)
    for eid in range(7):
        d.offer(eid, {}, eid, sim(eid / 10))
    d.offer(9, {}, 9, {"fitness": -math.inf, "terms": {}, "failed": True})  # failed: skipped
    assert [q["eval_id"] for q in d.queue] == [0, 3, 6]
    d.joined(tok("a.1"), "ka")
    d.joined(tok("b.1"), "kb")
    assert len(d.pump(now=0.0)) == 2
    assert d.handle({"t": "eval_nack", "worker": "a.1",
                     "items": [{"eval_id": 0, "attempt": 1, "reason": "robot e-stop latched"}]})
    assert not d.left("k-unknown") and d.left("kb")  # b vanished with eval 3
    d.pump(now=5.0)  # a takes 6
    d.expire(now=14.0)
    assert d.robots["a.1"].trial is not None
    d.expire(now=16.0)
    recs = [m for t, m in logged if t == "/robot_result"]
    assert [(m["eval_id"], m["failed"]) for m in recs] == [(0, True), (3, True), (6, True)]
    assert "refused: robot e-stop" in recs[0]["reason"] and "vanished" in recs[1]["reason"]
    assert "no answer within 10 s" in recs[2]["reason"] and recs[2]["gap"] is None
    assert not d.busy()
