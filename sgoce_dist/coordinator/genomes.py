"""Genomes in the run log stored once, by content hash.

Every snapshot holds the whole population, so logging it as is repeats each genome in
every snapshot it survives (in a 10 000-evaluation walk stage, 71 % of the log's bytes
were snapshots). The coordinator logs each ``/request`` with its genome's KEY (its first
field) and a snapshot with each genome replaced by a reference ``{"$genome": KEY}``; a
genome no request of this log carried (an offspring not asked yet, an immigrant) gets a
``/genome`` record ``{"key": KEY, "genome": WIRE}`` just before the first snapshot that
refers to it. KEY is the 128-bit BLAKE2b hash (32 hex digits) of the genome's msgpack wire
form. Readers resolve the references with :func:`expand` (``sgoce resume``, which finds
the requests it needs by :func:`request_key` without decoding the others); a log is
self-contained (a resumed log stores again what its own snapshots refer to).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from typing import Any

import msgpack

REF = "$genome"


def genome_key(wire: Mapping) -> str:
    """The content key of a genome's wire form."""
    data = msgpack.packb(wire, use_bin_type=True)
    return hashlib.blake2b(data, digest_size=16).hexdigest()


def _map_genomes(state: Mapping, f: Callable[[Any], Any]) -> dict:
    """A copy of an Evolver snapshot with ``f`` applied to each genome it holds (the
    rings' members, the pending offspring, the champion); None stays None."""
    def g(w: Any) -> Any:
        return None if w is None else f(w)

    out = dict(state)
    out["islands"] = [{**r, "genomes": [g(w) for w in r["genomes"]]} for r in state["islands"]]
    if "pending" in state:
        out["pending"] = [[*p[:3], g(p[3]), *p[4:]] for p in state["pending"]]
    if state.get("champion") is not None:
        out["champion"] = {**state["champion"], "genome": g(state["champion"]["genome"])}
    return out


def request_key(data: bytes) -> str | None:
    """The ``key`` of a msgpack-encoded ``/request`` record, read without decoding its
    genome (None for a record without one: a log written before keys)."""
    u = msgpack.Unpacker(raw=False, strict_map_key=False)
    u.feed(data)
    try:
        for _ in range(u.read_map_header()):
            if u.unpack() == "key":
                key = u.unpack()
                return key if isinstance(key, str) else None
            u.skip()
    except (ValueError, msgpack.UnpackException):
        return None
    return None


class GenomeTable:
    """What one log has stored: compacts the snapshots written to it."""

    def __init__(self) -> None:
        self.written: set[str] = set()

    def stored(self, wire: Mapping) -> str:
        """The key of a genome a record of this log is about to carry in full."""
        key = genome_key(wire)
        self.written.add(key)
        return key

    def compact(self, state: Mapping, write: Callable[[str, dict], None]) -> dict:
        """``state`` with its genomes as references; ``write("/genome", ...)`` is called
        first for each genome this log does not hold yet."""
        def ref(w: Mapping) -> dict:
            key = genome_key(w)
            if key not in self.written:
                write("/genome", {"key": key, "genome": w})
                self.written.add(key)
            return {REF: key}

        return _map_genomes(state, ref)


def expand(state: Mapping, table: Mapping[str, Any]) -> dict:
    """``state`` with its references replaced by the genomes of ``table`` (key → wire
    form); genomes given in full stay as they are. KeyError names a missing key."""
    def full(w: Any) -> Any:
        if isinstance(w, Mapping) and REF in w:
            key = w[REF]
            if key not in table:
                raise KeyError(f"genome {key} is referred to but not in the log")
            return table[key]
        return w

    return _map_genomes(state, full)


def referred(state: Mapping) -> set[str]:
    """The keys a compacted snapshot refers to."""
    keys: set[str] = set()

    def note(w: Any) -> Any:
        if isinstance(w, Mapping) and REF in w:
            keys.add(str(w[REF]))
        return w

    _map_genomes(state, note)
    return keys
