"""Flat trees and genomes: structure, text / wire round trips, content hash."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.core.grammar import GRAM1, GRAMP, GRAMT, unconstrained
from sgoce_dist.core.tree import Genome, Tree, TreeError, parse_tree

GRAMMARS = [GRAM1, GRAMT, GRAMP, unconstrained(64)]


def test_structure_helpers():
    t = parse_tree("DIVIDE(a=0.5,r=0.25)[SIMULT3[DEFBIAS DEFTAU WAIT[NOLINK]] DIE]")
    assert t.ops == ("DIVIDE", "SIMULT3", "DEFBIAS", "DEFTAU", "WAIT", "NOLINK", "DIE")
    assert t.arities == (2, 3, 0, 0, 1, 0, 0)
    assert t.ends == (7, 6, 3, 4, 6, 6, 7)
    assert t.children(0) == [1, 6] and t.children(1) == [2, 3, 4] and t.children(4) == [5]
    assert t.subtree(1).to_text() == "SIMULT3[DEFBIAS DEFTAU WAIT[NOLINK]]"
    r = t.replace(1, parse_tree("DIE"))
    assert r.to_text() == "DIVIDE(a=0.5,r=0.25)[DIE DIE]"
    assert t.with_params(0, (0.1, 0.2)).params[0] == (0.1, 0.2)


def test_exact_float_text():
    v = 0.1 + 0.2  # 0.30000000000000004
    t = parse_tree(f"SETBIAS(b={v!r})")
    assert t.params[0][0] == v and parse_tree(t.to_text()) == t
    assert parse_tree("SETBIAS(b=-1e-300)").params[0][0] == -1e-300


def test_malformed_trees():
    with pytest.raises(TreeError, match="incomplete"):
        Tree(("DIVIDE", "DIE"), (2, 0), ((0.0, 0.0), ()), (None, None))
    with pytest.raises(TreeError, match="outside the tree"):
        Tree(("DIE", "DIE"), (0, 0), ((), ()), (None, None))
    with pytest.raises(TreeError, match="parameters"):
        Tree(("SETBIAS",), (0,), ((),), (None,))
    with pytest.raises(TreeError, match="malformed tree wire"):
        Tree.from_wire({"o": ["DIE"]})
    with pytest.raises(TreeError):
        Genome(())


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(GRAMMARS))
def test_round_trips(seed, grammar):
    t = grammar.generate(np.random.default_rng(seed))
    # text (unannotated parse keeps structure and exact parameters)
    u = parse_tree(t.to_text())
    assert (u.ops, u.arities, u.params) == (t.ops, t.arities, t.params)
    assert grammar.parse(t.to_text()) == t
    # wire, through msgpack
    w = msgpack.unpackb(msgpack.packb(t.to_wire(), use_bin_type=True), raw=False)
    assert Tree.from_wire(w) == t
    g = Genome((parse_tree("JP(k=1)"), t))
    gw = msgpack.unpackb(msgpack.packb(g.to_wire(), use_bin_type=True), raw=False)
    g2 = Genome.from_wire(gw)
    assert g2 == g and g2.content_hash() == g.content_hash()


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_content_hash_stable_and_discriminating(seed):
    rng = np.random.default_rng(seed)
    t = GRAM1.generate(rng)
    a = Genome((t,))
    b = Genome((Tree.from_wire(t.to_wire()),))
    assert a.content_hash() == b.content_hash() and len(a.content_hash()) == 32
    # changing one parameter changes the hash
    i = next(k for k, p in enumerate(t.params) if p)
    changed = t.with_params(i, tuple(v + 1e-9 for v in t.params[i]))
    assert Genome((changed,)).content_hash() != a.content_hash()


def test_content_hash_is_stable_across_runs():
    g = Genome((parse_tree("DIVIDE(a=0.5,r=0.25)[DIE WAIT]"),))
    assert g.content_hash() == Genome.from_wire(g.to_wire()).content_hash()
    # pinned value: the hash is part of logs and must not drift between versions
    assert g.content_hash() == "16e74d1fd412eff737c7a7a7582f53bb"


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(GRAMMARS), st.integers(1, 20))
def test_packed_forms_are_msgpack_of_the_wire_forms(seed, grammar, n):
    """Genome.packed, assembled from cached subprogram bytes, is packb(to_wire()) for
    any number of subprograms (the array header changes form at 16)."""
    rng = np.random.default_rng(seed)
    trees = tuple(grammar.generate(rng) for _ in range(n))
    g = Genome(trees)
    assert all(t.packed == msgpack.packb(t.to_wire()) for t in trees)
    assert g.packed == msgpack.packb(g.to_wire())
    assert Genome.from_wire(msgpack.unpackb(g.packed)) == g


def test_packed_array_header_forms():
    t = parse_tree("DIE")
    for n in (15, 16, 65535, 65536):
        g = Genome((t,) * n)
        assert g.packed == msgpack.packb(g.to_wire()), n
