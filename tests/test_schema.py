"""Fields defined once: the checks and the JSON Schema come from the same table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist import protocol as P
from sgoce_dist.schema import Bad, Field, check, json_schema

SPEC = {"id": Field("id"), "n": Field("int", 1, 9), "failed": Field("bool"),
        "x": Field("float", neg_inf="if_failed"), "s": Field("str", maxlen=3),
        "h": Field("hash", optional=True)}
GOOD = {"id": "w1", "n": 3, "failed": False, "x": 0.5, "s": "abc"}


@pytest.mark.parametrize(("over", "reason"), [
    ({"id": "a/b"}, "bad_id"), ({"n": 0}, "out_of_range"), ({"n": True}, "wrong_type"),
    ({"n": "3"}, "wrong_type"), ({"failed": 1}, "wrong_type"), ({"x": math.nan}, "non_finite"),
    ({"x": -math.inf}, "non_finite"), ({"s": "abcd"}, "too_long"), ({"h": "xyz"}, "bad_id"),
])
def test_each_kind_refuses_with_its_reason(over, reason):
    check(GOOD, SPEC, "m")
    with pytest.raises(Bad) as e:
        check({**GOOD, **over}, SPEC, "m")
    assert e.value.reason == reason and "m." in e.value.detail


def test_missing_optional_and_failed_fields():
    with pytest.raises(Bad, match="missing field 's'"):
        check({k: v for k, v in GOOD.items() if k != "s"}, SPEC, "m")
    check({**GOOD, "h": "ab" * 8, "extra": object()}, SPEC, "m")  # optional; extras allowed
    check({**GOOD, "failed": True, "x": -math.inf}, SPEC, "m")     # a failed fitness


def test_json_schema_by_hand():
    sch = json_schema({"n": Field("int", 1, 9), "h": Field("hash", optional=True)})
    assert sch == {"type": "object", "additionalProperties": True, "required": ["n"],
                   "properties": {"n": {"type": "integer", "minimum": 1, "maximum": 9},
                                  "h": {"type": "string", "pattern": r"^[0-9a-f]{16,128}$"}}}


def test_the_log_records_of_wire_items_share_their_fields():
    from sgoce_dist.coordinator.log import RECORDS, SCHEMAS

    for k, f in P.RESULT_ITEM.items():
        if k not in ("trace", "info"):
            assert RECORDS["/result"][k] is f
    assert SCHEMAS["/result"]["properties"]["attempt"] == {
        "type": "integer", "minimum": 1, "maximum": 1000,
        "description": "attempt number (re-issues count up)"}
    assert set(SCHEMAS) == set(RECORDS)
    assert SCHEMAS["/request"]["required"] == ["eval_id", "attempt", "worker", "new"]


@pytest.mark.parametrize(("marker", "tables"), [
    ("protocol", P.FIELD_TABLES), ("log", None)])
def test_the_docs_field_tables_are_the_specs(marker, tables):
    """docs/runtime.md's field tables are generated from the specs (regenerate with
    ``python -m sgoce_dist.protocol`` / ``python -m sgoce_dist.coordinator.records``)."""
    from pathlib import Path

    from sgoce_dist.coordinator.log import RECORDS
    from sgoce_dist.schema import markdown

    doc = (Path(__file__).resolve().parents[1] / "docs" / "runtime.md").read_text()
    start, end = f"<!-- fields:{marker} -->\n", f"<!-- /fields:{marker} -->"
    block = doc[doc.index(start) + len(start):doc.index(end)]
    assert block == markdown(RECORDS if tables is None else tables)


def _full(d, spec, where):
    """check() without its fast path: every field through check_field, in order."""
    from sgoce_dist.schema import check_field

    failed = False
    for k, f in spec.items():
        if f.optional and k not in d:
            continue
        v = check_field(d, k, f, where, failed)
        if k == "failed":
            failed = v is True


def _outcome(fn, d, spec):
    try:
        fn(d, spec, "w")
    except Bad as e:
        return ("bad", e.reason, e.detail)
    except Exception as e:  # noqa: BLE001 (the same non-Bad errors, e.g. a huge int)
        return ("error", type(e).__name__)
    return ("ok",)


VALUES = st.one_of(
    st.integers(-2**70, 2**70), st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(), st.text(max_size=6), st.none(), st.just({}), st.just([]),
    st.just({"u": math.inf}), st.just({"u": 1.0}), st.builds(np.float64, st.floats()),
    st.just("0123456789abcdef"), st.just("w1.x"))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(["items", "spec"]), st.dictionaries(
    st.sampled_from(["eval_id", "attempt", "failed", "fitness", "terms", "reason", "t_recv",
                     "t_start", "t_end", "id", "n", "x", "s", "h", "info"]), VALUES))
def test_the_fast_path_decides_as_the_field_by_field_check(which, over):
    """Whatever the values, check() accepts, and refuses with the same reason and detail,
    exactly what the field-by-field check does (on valid items and broken ones)."""
    item = {"eval_id": 4, "attempt": 1, "failed": False, "fitness": 0.5, "terms": {"u": 0.5},
            "reason": "", "t_recv": 1.0, "t_start": 1.0, "t_end": 2.0}
    spec, base = (P.RESULT_ITEM, item) if which == "items" else (SPEC, GOOD)
    d = {**base, **over}
    assert _outcome(check, d, spec) == _outcome(_full, d, spec)
