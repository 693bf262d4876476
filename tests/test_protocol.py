"""The wire protocol: validation turns any malformed message into a Rejection, never a crash."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist import protocol as P
from sgoce_dist.protocol import messages as M


def req(**over):
    items = [{"eval_id": 3, "attempt": 1, "seed": 7, "genome": {"subprograms": []},
              "deadline": 1e9}]
    m = P.make_eval_request("run1", "c0", "w1", "ab" * 16, items)
    m.update(over)
    return m


DEEP: list = [1]
for _ in range(20):
    DEEP = [DEEP]


def res_item(**over):
    it = {"eval_id": 3, "attempt": 1, "fitness": 0.5, "terms": {"x": 0.5}, "failed": False,
          "reason": "", "t_recv": 1.0, "t_start": 1.0, "t_end": 2.0}
    it.update(over)
    return it


def test_roundtrip_request_and_result():
    m = P.decode(P.pack(req()), "eval_req", run="run1")
    assert m and m["items"][0]["eval_id"] == 3
    r = P.decode(P.pack(P.make_eval_result("run1", "c0", "w1", [res_item()])), "eval_res")
    assert r and P.check_result_item(r["items"][0]) is None


@pytest.mark.parametrize("data,reason", [
    (b"\xc1\xc1garbage", "malformed"),
    (msgpack.packb([1, 2, 3]), "malformed"),
    (msgpack.packb({"t": "eval_req"}), "malformed"),                    # no version
    (P.pack({**req(), "v": [2, 0]}), "version"),                        # other major
    (P.pack({**req(), "t": "eval_res"}), "wrong_type"),                 # wrong message type
    (P.pack(req(worker="bad/id")), "bad_id"),
    (P.pack(req(config="nothex")), "bad_id"),
    (P.pack(req(items=[])), "empty"),
    (P.pack(req(items=[{"eval_id": "3"}])), "wrong_type"),
    (P.pack(req(items=[{"eval_id": True, "attempt": 1, "seed": 1, "genome": {},
                        "deadline": 1.0}])), "wrong_type"),             # bool is not an int
    (P.pack(req(items=[{"eval_id": -1, "attempt": 1, "seed": 1, "genome": {},
                        "deadline": 1.0}])), "out_of_range"),
    (P.pack(req(items=[{"eval_id": 1, "attempt": 1, "seed": 1, "genome": {},
                        "deadline": math.nan}])), "non_finite"),
    (P.pack(req(items=[{"eval_id": 1, "attempt": 1, "seed": 1, "genome": DEEP,
                        "deadline": 1.0}])), "bad_genome"),
    (b"\x00" * (P.MAX_REQUEST_BYTES + 1), "oversized"),
])
def test_request_rejections(data, reason):
    r = P.decode(data, "eval_req")
    assert isinstance(r, P.Rejection) and not r
    assert r.reason == reason, r


def test_wrong_run_and_minor_version():
    assert P.decode(P.pack(req()), "eval_req", run="other").reason == "wrong_run"
    assert P.decode(P.pack({**req(), "v": [1, 99]}), "eval_req")  # newer minor: accepted


@pytest.mark.parametrize("over,reason", [
    ({"fitness": math.nan}, "non_finite"),
    ({"fitness": math.inf}, "non_finite"),
    ({"fitness": -math.inf}, "non_finite"),          # only a failed result may be -inf
    ({"terms": {"x": math.nan}}, "non_finite"),
    ({"terms": {"x": "1"}}, "wrong_type"),
    ({"failed": 0}, "wrong_type"),
    ({"attempt": 0}, "out_of_range"),
    ({"reason": "x" * 5000}, "too_long"),
    ({"terms": {f"t{i}": 1.0 for i in range(100)}}, "too_many"),
])
def test_result_item_rejections(over, reason):
    r = P.check_result_item(res_item(**over))
    assert r is not None and r.reason == reason


def test_failed_result_may_be_minus_inf():
    assert P.check_result_item(res_item(fitness=-math.inf, failed=True, reason="x")) is None


def test_config_hash_checked():
    exp = {"experiment": {"name": "x"}, "setup": {}, "evaluator": {"kind": "null"}}
    h = P.config_hash(exp)
    assert P.decode(P.pack(P.make_config(h, exp)), "config")
    bad = P.make_config(h, {**exp, "setup": {"k": 1}})
    assert P.decode(P.pack(bad), "config").reason == "hash_mismatch"


def test_worker_token_keys():
    k = P.key_alive_worker("r", "w1.0a1b2c3d", "sim", 4)
    assert k == f"sgoce/r/alive/worker/w1.0a1b2c3d/sim/4/{P.PROTOCOL_MAJOR}.{P.PROTOCOL_MINOR}"
    assert P.parse_worker_token("r", k) == P.WorkerToken("w1.0a1b2c3d", "sim", 4, P.VERSION)
    old = P.parse_worker_token("r", "sgoce/r/alive/worker/w1/sim/4/1.0")  # minor: accepted
    assert old == P.WorkerToken("w1", "sim", 4, (1, 0))
    assert P.parse_worker_token("r", "sgoce/r/alive/worker/w1/sim/4/2.0").reason == "version"
    assert P.parse_worker_token("r", "sgoce/r/alive/worker/w1/sim/x/1.0").reason == "bad_key"
    assert P.parse_worker_token("r", "sgoce/q/alive/worker/w1/sim/1/1.0").reason == "bad_key"
    with pytest.raises(ValueError):
        P.check_id("a/b")
    assert P.key_worker_eval("r", "w") == "sgoce/r/worker/w/eval"
    assert P.key_results("r", "c") == "sgoce/r/results/c"
    assert P.key_config("r", "ab") == "sgoce/r/config/ab"
    assert P.key_migrants("r", 3) == "sgoce/r/migrants/3"


def test_rejection_counter_counts():
    c = P.RejectionCounter()
    c.add(P.Rejection("x", "d"))
    c.add(P.Rejection("x", "d"))
    c.add(P.Rejection("y", "d"))
    assert c.as_dict() == {"x": 2, "y": 1} and c.total == 3


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_decode_never_raises_on_bytes(data):
    for t in ("eval_req", ("eval_res", "eval_nack"), "config", "migrants"):
        checked(P.decode(data, t))


# What decode may answer for a bad message; "invalid" is its catch-all for a checker that
# raised, i.e. a bug in a checker, so no input may produce it.
DECODE_REASONS = {"oversized", "malformed", "version", "wrong_type", "wrong_run",
                  "missing_field", "bad_id", "bad_genome", "empty", "hash_mismatch",
                  "non_finite", "out_of_range", "too_long", "too_many"}


def checked(r):
    """``r`` as decode must return it: a message, or a rejection with a known reason."""
    assert isinstance(r, dict) or (isinstance(r, P.Rejection) and r.reason in DECODE_REASONS
                                   and r.detail), r
    return r


_scalars = (st.none() | st.booleans() | st.integers(-2**63, 2**64 - 1) | st.floats()
            | st.text(max_size=5))
_json = st.recursive(_scalars,
                     lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c,
                                                                         max_size=4),
                     max_leaves=20)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["v", "t", "run", "coord", "worker", "config", "items",
                                        "hash", "experiment", "migrants"]), _json))
def test_decode_never_raises_on_maps(d):
    d.setdefault("v", [1, 0])
    for t in ("eval_req", "eval_res", "eval_nack", "config", "migrants"):
        d["t"] = t
        r = checked(P.decode(P.pack(d), t))
        if r and t == "eval_res":
            for it in r["items"]:
                P.check_result_item(it)


def test_leaving_nack_may_be_empty_and_leaving_must_be_a_bool():
    ok = P.decode(P.pack(P.make_eval_nack("r", "c0", "w.0000abcd", [], leaving=True)),
                  "eval_nack", run="r")
    assert ok and ok["leaving"] is True and ok["items"] == []
    empty = P.decode(P.pack(P.make_eval_nack("r", "c0", "w", [])), "eval_nack", run="r")
    assert not empty and empty.reason == "empty"
    item = [{"eval_id": 1, "attempt": 1, "reason": "x"}]
    bad = {**P.make_eval_nack("r", "c0", "w", item), "leaving": "yes"}
    rej = P.decode(P.pack(bad), "eval_nack", run="r")
    assert not rej and rej.reason == "wrong_type"


@pytest.mark.parametrize(("ep", "needle"), [
    ("127.0.0.1:7447", "no protocol: write it as <protocol>/<host>:<port>, e.g. "
                       "tcp/127.0.0.1:7447"),
    ("myhost", "e.g. tcp/myhost:7447"),
    ("tpc/127.0.0.1:7447", "unknown protocol 'tpc'"),
    ("tcp/127.0.0.1", "expected tcp/<host>:<port>"),
    ("tcp/127.0.0.1:99999", "port in 0..65535"),
    ("unixsock-stream/", "no socket path"),
])
def test_bad_endpoints_are_explained(ep, needle):
    with pytest.raises(ValueError, match="endpoint") as e:
        P.check_endpoint(ep)
    assert needle in str(e.value)


def test_good_endpoints_pass():
    for ep in ("tcp/127.0.0.1:7447", "tls/router.lab:7447", "tcp/[::1]:0",
               "quic/10.0.0.2:7447?iface=eth0", "unixsock-stream//tmp/z.sock"):
        assert P.check_endpoint(ep) == ep


def _res_item(**extra):
    return {"eval_id": 0, "attempt": 1, "fitness": 1.0, "terms": {}, "failed": False,
            "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0, **extra}


def test_result_items_may_carry_a_trace_and_info():
    ok = _res_item(trace={"dt": 0.01, "T": 3, "legs": ["L1"], "leg_up": b"\x00"},
                   info={"gait": "tripod", "interneurons": 12})
    assert P.check_result_item(ok) is None
    for bad, reason in [
        (_res_item(trace={"x": b"\x00" * (P.MAX_TRACE_BYTES + 1)}), "oversized"),
        (_res_item(trace={"x": {"nested": 1}}), "wrong_type"),
        (_res_item(trace={"x": float("nan")}), "non_finite"),
        (_res_item(trace=[1, 2]), "wrong_type"),
        (_res_item(info={"gait": "x" * 300}), "too_long"),
        (_res_item(info={f"k{i}": 1 for i in range(P.MAX_INFO + 1)}), "wrong_type"),
        (_res_item(info={"k": float("inf")}), "wrong_type"),
        (_res_item(info={"k": [1]}), "wrong_type"),
    ]:
        assert P.check_result_item(bad).reason == reason, bad


def test_estop_and_gate_messages():
    m = P.decode(P.pack(P.make_estop("r", "sect.1", "op", "leg caught")), "estop", run="r")
    assert m and m["by"] == "op" and m["reason"] == "leg caught"
    assert P.decode(P.pack(P.make_gate("r", "sect.1", "op")), "gate", run="r")
    assert P.decode(P.pack(P.make_estop("other", "sect.1", "op")), "estop",
                    run="r").reason == "wrong_run"
    bad = P.make_estop("r", "sect/1", "op")
    assert P.decode(P.pack(bad), "estop").reason == "bad_id"
    assert P.decode(P.pack(P.make_gate("r", "s", "x" * 200)), "gate").reason == "too_long"
    assert P.decode(P.pack(P.make_gate("r", "s", "op")), "estop").reason == "wrong_type"


def test_pack_splices_packed_values_as_their_decoded_forms_would_pack():
    """A request whose genomes are Packed bytes packs to exactly the bytes of the same
    request with the genomes' wire dicts, a map's Packed entries last (so workers decode
    the same request)."""
    g1 = {"subprograms": [{"o": ["DIE"], "a": [0], "p": [[]], "v": [None]}]}
    g2 = {"subprograms": []}
    items = [{"eval_id": i, "attempt": 1, "seed": 2**63 - i, "deadline": 1.5, "genome": g}
             for i, g in enumerate([g1, g2, g1])]
    plain = P.make_eval_request("r", "c0", "w.0", "h" * 16, items)
    spliced = P.make_eval_request("r", "c0", "w.0", "h" * 16, [
        {**it, "genome": P.Packed(msgpack.packb(it["genome"]))} for it in items])
    assert P.pack(spliced) == P.pack(plain) == msgpack.packb(plain)
    assert P.pack({"a": (1, P.Packed(b"\xc0"))}) == msgpack.packb({"a": [1, None]})
    # Packed entries come after the plain ones, whatever the dict's order; wide maps
    wide = {"g": P.Packed(b"\x01"), **{f"k{i}": i for i in range(20)}}
    assert msgpack.unpackb(P.pack(wide)) == {"g": 1, **{f"k{i}": i for i in range(20)}}
    assert P.pack(wide) == msgpack.packb({**{f"k{i}": i for i in range(20)}, "g": 1})


_LEAF = st.one_of(st.integers(), st.floats(), st.text(max_size=3), st.none(), st.booleans())
_NESTED = st.recursive(_LEAF, lambda c: st.one_of(
    st.lists(c, max_size=4), st.dictionaries(st.one_of(st.text(max_size=2), st.integers()),
                                             c, max_size=3)), max_leaves=30)


@settings(max_examples=300, deadline=None)
@given(st.one_of(_NESTED, st.builds(lambda ts: {"subprograms": ts}, st.lists(
    st.dictionaries(st.sampled_from(["o", "a", "p", "v", 1]), _NESTED, max_size=4),
    max_size=3))))
def test_the_wire_shape_fast_path_accepts_nothing_the_depth_walk_refuses(g):
    if M._wire_shaped(g):
        assert M._depth_ok(g, 0)


def test_the_wire_shape_fast_path_takes_real_genomes():
    from sgoce_dist.core.grammar import GRAM1
    from sgoce_dist.core.tree import Genome, parse_tree

    g = Genome((parse_tree("JP(k=1)"), GRAM1.generate(np.random.default_rng(0))))
    assert M._wire_shaped(msgpack.unpackb(g.packed))
    deep: list = []
    for _ in range(40):
        deep = [deep]
    assert not M._wire_shaped({"subprograms": [{"p": deep}]})
    assert not M._depth_ok({"subprograms": [{"p": deep}]}, 0)
