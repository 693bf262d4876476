"""Snapshot genomes stored once by content key, and resolved back exactly."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from sgoce_dist.coordinator.genomes import REF, GenomeTable, expand, genome_key
from sgoce_dist.core.evolve import EAConfig, EvalTask, Evolver

from ..core.test_checkpoint import drive
from ..core.test_evolve import SPEC3


def test_key_is_the_content_not_the_object():
    w = {"subprograms": [{"o": ["GROW", "DIE"], "a": [0, 1], "p": [[0.5], []], "v": [None] * 2}]}
    same = msgpack.unpackb(msgpack.packb(w))
    assert genome_key(w) == genome_key(same) and len(genome_key(w)) == 32
    other = {"subprograms": [{**w["subprograms"][0], "p": [[0.25], []]}]}
    assert genome_key(other) != genome_key(w)


def test_snapshots_refer_to_genomes_written_once_and_expand_back_exactly():
    cfg = EAConfig(pop_size=12, window=6, n_islands=2, migration_interval=9)
    ev = Evolver(cfg, SPEC3, 7, 240)
    held: list[EvalTask] = []
    drive(ev, np.random.default_rng(1), held, 5)
    table, written = GenomeTable(), []
    first = ev.snapshot()
    small = table.compact(first, lambda topic, rec: written.append((topic, rec)))
    members = [w for r in first["islands"] for w in r["genomes"] if w is not None]
    members += [p[3] for p in first["pending"]] + [first["champion"]["genome"]]
    keys = {genome_key(w) for w in members}
    assert [t for t, _ in written] == ["/genome"] * len(keys)        # each one once
    assert {rec["key"] for _, rec in written} == keys
    assert all(w is None or set(w) == {REF} for r in small["islands"] for w in r["genomes"])
    store = {rec["key"]: rec["genome"] for _, rec in written}
    assert expand(small, store) == first
    assert small["digest"] == first["digest"] and small["buffer"] == first["buffer"]
    # the next snapshot writes only the genomes that are new since
    drive(ev, np.random.default_rng(2), held, 3)
    second = ev.snapshot()
    n_before = len(written)
    small2 = table.compact(second, lambda topic, rec: written.append((topic, rec)))
    new = {rec["key"] for _, rec in written[n_before:]}
    assert new and not new & keys
    store.update({rec["key"]: rec["genome"] for _, rec in written[n_before:]})
    full = expand(small2, store)
    assert full == second
    restored = Evolver(cfg, SPEC3, 7, 240)   # it restores as the full snapshot does
    restored.restore(msgpack.unpackb(msgpack.packb(full), strict_map_key=False))
    assert restored.state_digest() == ev.state_digest()
    gone = next(w[REF] for r in small2["islands"] for w in r["genomes"] if w)
    with pytest.raises(KeyError, match="not in the log"):
        expand(small2, {k: v for k, v in store.items() if k != gone})


def test_genomes_a_request_carried_are_not_stored_again_and_are_found_by_key():
    from sgoce_dist.coordinator.genomes import referred, request_key

    cfg = EAConfig(pop_size=8, window=4)
    ev = Evolver(cfg, SPEC3, 3, 60)
    table, requests, written = GenomeTable(), [], []
    held: list[EvalTask] = []
    for _ in range(6):      # every asked genome goes out in a /request with its key
        while (t := ev.ask()) is not None:
            w = t.genome.to_wire()
            requests.append(msgpack.packb({"key": table.stored(w), "eval_id": t.eval_id,
                                           "genome": w, "new": True}))
            held.append(t)
        for t in held[: len(held) // 2 + 1]:
            ev.tell(t.eval_id, flaky_result(t))
        held = held[len(held) // 2 + 1:]
    state = ev.snapshot()
    small = table.compact(state, lambda topic, rec: written.append(rec))
    want = referred(small)
    by_request = {request_key(r) for r in requests}
    # only the genomes no request carried (offspring generated, not asked) are written
    assert {rec["key"] for rec in written} == want - by_request
    store = {rec["key"]: rec["genome"] for rec in written}
    for r in requests:
        if request_key(r) in want:
            m = msgpack.unpackb(r)
            store[m["key"]] = m["genome"]
    assert expand(small, store) == state
    assert request_key(msgpack.packb({"eval_id": 1, "genome": {}})) is None   # older logs
    assert request_key(b"\xc1garbage") is None


def flaky_result(t: EvalTask):
    from sgoce_dist.core.evolve import EvalResult

    return EvalResult(float(t.eval_id % 7))
