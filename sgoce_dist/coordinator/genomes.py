"""Genomes in the run log stored once, by content hash.

Every snapshot holds the whole population, so logging it as is repeats each genome in
every snapshot it survives (in a 10 000-evaluation walk stage, 71 % of the log's bytes
were snapshots). The coordinator logs a snapshot with each genome replaced by a reference
``{"$genome": KEY}``, and a ``/genome`` record ``{"key": KEY, "genome": WIRE}`` the first
time this log needs KEY, just before the snapshot that refers to it. KEY is the first 32
hex digits of the BLAKE2b hash of the genome's msgpack wire form. Readers resolve the
references with :func:`expand` (``sgoce resume``); a log is self-contained (a resumed
log writes the genomes its own snapshots need).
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


class GenomeTable:
    """What one log has stored: compacts the snapshots written to it."""

    def __init__(self) -> None:
        self.written: set[str] = set()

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

