"""Snapshot genomes referring to the genomes the log's requests carried, resolved back
exactly."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from sgoce_dist.coordinator.genomes import (
    REF,
    GenomeTable,
    expand,
    genome_key,
    referred,
    request_key,
)
from sgoce_dist.core.evolve import EAConfig, EvalResult, Evolver

from ..core.test_evolve import SPEC3


def test_key_is_the_content_not_the_object():
    w = {"subprograms": [{"o": ["GROW", "DIE"], "a": [0, 1], "p": [[0.5], []], "v": [None] * 2}]}
    same = msgpack.unpackb(msgpack.packb(w))
    assert genome_key(w) == genome_key(same) and len(genome_key(w)) == 16
    other = {"subprograms": [{**w["subprograms"][0], "p": [[0.25], []]}]}
    assert genome_key(other) != genome_key(w)


def run_with_requests(steps: int, seed: int = 3) -> tuple[Evolver, GenomeTable, list[bytes]]:
    """An Evolver driven for ``steps`` rounds, every asked genome logged in a request
    record with its key (as the coordinator does); half of what is in flight is told."""
    ev = Evolver(EAConfig(pop_size=8, window=4, n_islands=2, migration_interval=5),
                 SPEC3, seed, 200)
    table, requests, held = GenomeTable(), [], []
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        while (t := ev.ask()) is not None:
            w = t.genome.to_wire()
            requests.append(msgpack.packb({"key": table.stored(w), "eval_id": t.eval_id,
                                           "genome": w, "new": True}))
            held.append(t)
        rng.shuffle(held)
        k = len(held) // 2 + 1
        for t in held[:k]:
            ev.tell(t.eval_id, EvalResult(float(rng.random())))
        held = held[k:]
    return ev, table, requests


def test_a_snapshot_refers_to_what_requests_carried_and_expands_back_exactly():
    ev, table, requests = run_with_requests(6)
    state = ev.snapshot()
    small = table.compact(state)
    members = [w for r in state["islands"] for w in r["genomes"] if w is not None]
    assert members and all(set(w) == {REF} for r in small["islands"] for w in r["genomes"]
                           if w is not None)   # ring members all went out in requests
    assert small["champion"]["genome"].keys() == {REF}
    assert small["digest"] == state["digest"] and small["buffer"] == state["buffer"]
    want = referred(small)
    store = {}
    for r in requests:                           # what resume does: keys first
        if request_key(r) in want:
            m = msgpack.unpackb(r)
            store[m["key"]] = m["genome"]
    assert store.keys() == want
    full = expand(small, store)
    assert full == state
    restored = Evolver(ev.config, SPEC3, 3, 200)  # it restores as the full snapshot does
    restored.restore(msgpack.unpackb(msgpack.packb(full), strict_map_key=False))
    assert restored.state_digest() == ev.state_digest()
    gone = next(iter(want))
    with pytest.raises(KeyError, match="not in the log"):
        expand(small, {k: v for k, v in store.items() if k != gone})


def test_genomes_no_request_carried_stay_in_full():
    ev, _table, _requests = run_with_requests(4)
    state = ev.snapshot()
    assert GenomeTable().compact(state) == state     # a log that holds nothing yet
    table = GenomeTable()
    first = next(w for r in state["islands"] for w in r["genomes"] if w is not None)
    table.stored(first)
    small = table.compact(state)
    assert referred(small) == {genome_key(first)}


def test_request_key_reads_only_the_key():
    w = {"subprograms": []}
    rec = msgpack.packb({"key": genome_key(w), "eval_id": 1, "genome": w})
    assert request_key(rec) == genome_key(w)
    assert request_key(msgpack.packb({"eval_id": 1, "genome": {}})) is None   # older logs
    assert request_key(b"\xc1garbage") is None
    assert request_key(msgpack.packb([1, 2])) is None



def test_a_request_record_packs_its_genome_once_and_reads_back_whole():
    w = {"subprograms": [{"o": ["GROW", "DIE"], "a": [0, 1], "p": [[0.5], []], "v": [None] * 2}]}
    fields = {"eval_id": 7, "attempt": 0, "island": 1, "seed": 2**63, "worker": "", "new": True}
    table = GenomeTable()
    data = table.request(fields, msgpack.packb(w))
    assert msgpack.unpackb(data) == {"key": genome_key(w), **fields, "genome": w}
    assert request_key(data) == genome_key(w) and table.written == {genome_key(w)}
    assert table.compact({"islands": [{"genomes": [w, None]}]}) == \
        {"islands": [{"genomes": [{REF: genome_key(w)}, None]}]}


def test_a_snapshot_made_with_the_tables_form_is_its_compacted_snapshot():
    for n in (4, 6):
        ev, table, _requests = run_with_requests(n)
        assert ev.snapshot(genome_form=table.form) == table.compact(ev.snapshot())
        assert ev.snapshot(genome_form=GenomeTable().form) == ev.snapshot()


def test_a_request_record_has_the_bytes_of_its_fields_packed_one_by_one():
    w = {"subprograms": [{"o": ["GROW"], "a": [0], "p": [[0.5]], "v": [None]}]}
    packed = msgpack.packb(w)
    for fields in ({"eval_id": 7, "attempt": 0, "worker": "", "new": True},
                   {f"f{i}": i for i in range(20)}):
        pack = msgpack.Packer().pack
        want = msgpack.Packer().pack_map_header(len(fields) + 2) + pack("key") + \
            pack(genome_key(w)) + b"".join(pack(k) + pack(v) for k, v in fields.items()) + \
            pack("genome") + packed
        assert GenomeTable().request(fields, packed) == want
