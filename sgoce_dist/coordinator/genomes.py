"""Genomes in the run log stored once, by content key.

Every snapshot holds the whole population, so logging it as is repeats each genome in
every snapshot it survives (in a 10 000-evaluation walk stage, 71 % of the log's bytes
were snapshots). So each ``/request`` record carries its genome's KEY (its first field),
and a snapshot refers to every genome a request of the same log carried as
``{"$genome": KEY}``; the others (offspring generated but not yet asked, immigrants) stay
in full. KEY is the 64-bit BLAKE2b hash (16 hex digits) of the genome's msgpack wire
form: a collision within one log is unlikely (about 3e-8 for a million genomes) and
harmless, since a restored Evolver checks its populations against the snapshot's digest.
Readers resolve the references with :func:`expand` (``sgoce resume``, which reads each
request's key with :func:`request_key` and decodes only the requests it needs).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from typing import Any

import msgpack

REF = "$genome"


def genome_key(wire: Mapping) -> str:
    """The content key of a genome's wire form."""
    return _key(msgpack.packb(wire, use_bin_type=True))


def _key(packed: bytes) -> str:
    return hashlib.blake2b(packed, digest_size=8).hexdigest()


_KEY, _GENOME = msgpack.packb("key"), msgpack.packb("genome")


def _map_header(n: int) -> bytes:
    return msgpack.Packer().pack_map_header(n) if n >= 16 else bytes((0x80 | n,))


def _header_len(n: int) -> int:
    """Bytes of the msgpack header of a map of ``n`` entries."""
    return 1 if n < 16 else 3 if n < 65536 else 5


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
    """The genomes one log holds (in its requests): compacts its snapshots."""

    def __init__(self) -> None:
        self.written: set[str] = set()

    def stored(self, wire: Mapping) -> str:
        """The key of a genome a record of this log is about to carry in full."""
        key = genome_key(wire)
        self.written.add(key)
        return key

    def request(self, fields: Mapping, packed: bytes) -> bytes:
        """The msgpack bytes of the ``/request`` record ``{"key": KEY, **fields,
        "genome": GENOME}``, ``packed`` being the genome's msgpack bytes
        (``Genome.packed``): they give KEY and are spliced into the record as they are."""
        key = _key(packed)
        self.written.add(key)
        n = len(fields)
        body = msgpack.packb(fields if type(fields) is dict else dict(fields),
                             use_bin_type=True)
        kb = key.encode()   # 16 hex digits: a msgpack fixstr (up to 31 bytes)
        head = bytes((0xA0 | len(kb),)) + kb if len(kb) < 32 else msgpack.packb(key)
        return b"".join((_map_header(n + 2), _KEY, head, body[_header_len(n):], _GENOME,
                         packed))

    def form(self, genome: Any) -> Any:
        """What a compacted snapshot holds for ``genome`` (a ``core.tree.Genome``): its
        reference when this log holds it, else its wire form (as :meth:`compact`, keyed by
        the genome's cached msgpack bytes, which are its wire form's)."""
        key = _key(genome.packed)
        return {REF: key} if key in self.written else genome.to_wire()

    def compact(self, state: Mapping) -> dict:
        """``state`` with the genomes this log holds as references."""
        def ref(w: Mapping) -> Any:
            key = genome_key(w)
            return {REF: key} if key in self.written else w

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
