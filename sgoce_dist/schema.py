"""Fields of messages and log records, defined once: validation and JSON Schema.

A *spec* is an ordered mapping ``name → Field``. :func:`check` validates a decoded map
against it (raising :class:`Bad` with a reason category and a detail naming the field),
:func:`json_schema` gives the JSON Schema the run log registers for it. The wire protocol
(:mod:`sgoce_dist.protocol`) defines its messages' items this way, and the log
(:mod:`sgoce_dist.coordinator.log`) its records from those same specs, so a field changes
in one place. Fields are checked in the spec's order (a map's ``failed`` before the
fitness it allows to be -inf).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

MAX_INT = 2**63 - 1
MAX_STR = 4096
ID_RE = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
HASH_RE = re.compile(r"^[0-9a-f]{16,128}$")


class Bad(Exception):
    """A field that does not validate: ``reason`` (a short category, used as a counter
    key) and ``detail`` (which field, what was wrong)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class Field:
    """One field.

    Attributes:
        kind: ``int`` (in [lo, hi]), ``float`` (finite), ``str`` (at most ``maxlen``
            characters), ``id`` (``[A-Za-z0-9_.-]{1,64}``), ``hash`` (16-128 hex digits),
            ``bool``, ``map``, ``list``, or ``custom`` (``check`` validates the value).
        lo, hi: range of an ``int``.
        maxlen: longest ``str``.
        optional: the field may be absent (it is checked when present).
        neg_inf: a ``float`` may be -inf: ``"always"``, or ``"if_failed"`` when the map's
            ``failed`` field is True (a failed evaluation's fitness).
        check: ``custom``'s validator ``(value, where, failed) -> None`` (raises Bad).
        json: ``custom``'s JSON Schema (default: any value).
        doc: what the field means (for the schema's ``description``).
    """

    kind: str
    lo: int = 0
    hi: int = MAX_INT
    maxlen: int = MAX_STR
    optional: bool = False
    neg_inf: str = ""
    check: Callable[[Any, str, bool], None] | None = None
    json: Mapping | None = None
    doc: str = ""


def need(d: Mapping, k: str, types: type | tuple, where: str) -> Any:
    """``d[k]``, of one of ``types`` (a bool is not an int)."""
    if k not in d:
        raise Bad("missing_field", f"{where}: missing field {k!r}")
    v = d[k]
    allowed = types if isinstance(types, tuple) else (types,)
    if isinstance(v, bool) and bool not in allowed:
        raise Bad("wrong_type", f"{where}.{k}: expected {types}, got bool")
    if not isinstance(v, types):
        raise Bad("wrong_type", f"{where}.{k}: expected {types}, got {type(v).__name__}")
    return v


def check_float(v: Any, what: str, neg_inf: bool = False) -> float:
    """A finite number (or -inf when ``neg_inf``)."""
    f = float(v)
    if not math.isfinite(f) and not (neg_inf and f == -math.inf):
        raise Bad("non_finite", f"{what}={f} is not finite")
    return f


def check_field(d: Mapping, k: str, f: Field, where: str, failed: bool = False) -> Any:
    """Validate field ``k`` of ``d`` against ``f``; returns the value."""
    kind = f.kind
    if kind == "int":
        v = need(d, k, int, where)
        if not f.lo <= v <= f.hi:
            raise Bad("out_of_range", f"{where}.{k}={v} outside [{f.lo}, {f.hi}]")
        return v
    if kind == "float":
        v = need(d, k, (int, float), where)
        return check_float(v, f"{where}.{k}", f.neg_inf == "always"
                           or (f.neg_inf == "if_failed" and failed))
    if kind == "str":
        v = need(d, k, str, where)
        if len(v) > f.maxlen:
            raise Bad("too_long", f"{where}.{k}: string of {len(v)} chars > {f.maxlen}")
        return v
    if kind == "id":
        v = need(d, k, str, where)
        if not ID_RE.match(v):
            raise Bad("bad_id", f"{where}.{k}={v[:80]!r} is not a valid id")
        return v
    if kind == "hash":
        v = need(d, k, str, where)
        if not HASH_RE.match(v):
            raise Bad("bad_id", f"{where}.{k} is not a hex hash")
        return v
    if kind in ("bool", "map", "list"):
        return need(d, k, {"bool": bool, "map": dict, "list": list}[kind], where)
    if kind == "custom":
        if k not in d:
            raise Bad("missing_field", f"{where}: missing field {k!r}")
        if f.check is not None:
            f.check(d[k], f"{where}.{k}", failed)
        return d[k]
    raise ValueError(f"unknown field kind {kind!r}")


_PLANS: dict[int, tuple[Mapping, tuple]] = {}
_SIMPLE = {"int": 0, "float": 1, "str": 2, "bool": 3, "map": 4, "list": 5}


def _plan(spec: Mapping[str, Field]) -> tuple:
    hit = _PLANS.get(id(spec))
    if hit is None or hit[0] is not spec:
        hit = _PLANS[id(spec)] = (spec, tuple(
            (k, f, _SIMPLE.get(f.kind, -1)) for k, f in spec.items()))
    return hit[1]


def _plainly_valid(d: Mapping, spec: Mapping[str, Field], where: str) -> bool:
    """True when every field of ``d`` passes by exact type tests alone (the common case,
    several times cheaper than :func:`check_field`); anything else (a non-finite float,
    an int where a float goes, a bool where an int goes, a bad value) says False and
    :func:`check` then decides, with its error. It accepts nothing :func:`check` refuses."""
    failed = False   # as check: a custom field sees the "failed" field checked before it
    try:
        for k, f, code in _plan(spec):
            if k not in d:
                if f.optional:
                    continue
                return False
            v = d[k]
            t = type(v)
            if code == 0:
                if t is not int or not f.lo <= v <= f.hi:
                    return False
            elif code == 1:
                if t is not float or v - v != 0.0:   # inf and nan give nan
                    return False
            elif code == 2:
                if t is not str or len(v) > f.maxlen:
                    return False
            elif code == 3:
                if t is not bool:
                    return False
                if k == "failed":
                    failed = v
            elif code == 4:
                if t is not dict:
                    return False
            elif code == 5:
                if t is not list:
                    return False
            elif f.kind == "custom":
                if f.check is not None:
                    f.check(v, f"{where}.{k}", failed)
            else:
                check_field(d, k, f, where, failed)
    except Bad:
        return False
    return True


def check(d: Mapping, spec: Mapping[str, Field], where: str) -> None:
    """Validate every field of ``spec`` in ``d`` (absent optional fields are skipped;
    fields ``spec`` does not name are left alone: minor versions add fields)."""
    if type(d) is dict and _plainly_valid(d, spec, where):
        return
    failed = False
    for k, f in spec.items():
        if f.optional and k not in d:
            continue
        v = check_field(d, k, f, where, failed)
        if k == "failed":
            failed = v is True


_JSON = {"int": "integer", "float": "number", "str": "string", "id": "string",
         "hash": "string", "bool": "boolean", "map": "object", "list": "array"}


def field_schema(f: Field) -> dict:
    """The JSON Schema of one field."""
    if f.kind == "custom":
        out = dict(f.json or {})
    else:
        out = {"type": _JSON[f.kind]}
        if f.kind == "int":
            out.update(minimum=f.lo, maximum=f.hi)
        elif f.kind == "str":
            out["maxLength"] = f.maxlen
        elif f.kind == "id":
            out["pattern"] = ID_RE.pattern
        elif f.kind == "hash":
            out["pattern"] = HASH_RE.pattern
        elif f.kind == "float" and f.neg_inf:
            out["description"] = "-inf allowed" + (" when failed" if f.neg_inf ==
                                                    "if_failed" else "")
    if f.doc:
        out["description"] = f.doc + (f"; {out['description']}" if "description" in out
                                      else "")
    return out


def json_schema(spec: Mapping[str, Field], doc: str = "") -> dict:
    """The JSON Schema of a map of ``spec`` (further fields allowed)."""
    out = {"type": "object",
           "properties": {k: field_schema(f) for k, f in spec.items()},
           "required": [k for k, f in spec.items() if not f.optional],
           "additionalProperties": True}
    if doc:
        out["description"] = doc
    return out


def describe(f: Field) -> str:
    """What a field accepts, in words (for the generated field tables of the docs)."""
    if f.kind == "int":
        hi = "2^63 - 1" if f.hi == MAX_INT else ("2^64 - 1" if f.hi == 2**64 - 1 else f.hi)
        what = f"integer in [{f.lo}, {hi}]"
    elif f.kind == "float":
        what = "finite number" + {"always": " or -inf", "if_failed": " (-inf when failed)"
                                  }.get(f.neg_inf, "")
    elif f.kind == "custom":
        t = (f.json or {}).get("type", "any")
        names = {"object": "map", "array": "list", "number": "number", "null": "nil"}
        what = " or ".join(names.get(x, x) for x in (t if isinstance(t, list) else [t]))
    else:
        what = {"str": f"string ≤ {f.maxlen} chars", "id": "id `[A-Za-z0-9_.-]{1,64}`",
                "hash": "hex hash (16-128 digits)", "bool": "boolean", "map": "map",
                "list": "list"}[f.kind]
    return what + (", optional" if f.optional else "")


def markdown(tables: Mapping[str, Mapping[str, Field]]) -> str:
    """A Markdown table of every field of ``tables`` (name → spec)."""
    rows = ["| where | field | accepts | meaning |", "|---|---|---|---|"]
    for where, spec in tables.items():
        rows += [f"| `{where}` | `{k}` | {describe(f)} | {f.doc} |" for k, f in spec.items()]
    return "\n".join(rows) + "\n"
