"""Grammars: generation derives from the grammar, validation and parse errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.core.grammar import (
    GRAM1,
    GRAM2,
    GRAM3,
    GRAMMARS,
    GRAMP,
    GRAMT,
    GrammarError,
    grammar_by_name,
    parse_genome,
    unconstrained,
)
from sgoce_dist.core.tree import Genome, Tree, TreeError, parse_tree

ALL = [GRAM1, GRAMT, GRAMP, GRAM2, GRAM3, unconstrained(64)]


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(ALL))
def test_generated_trees_derive_from_their_grammar(seed, grammar):
    t = grammar.generate(np.random.default_rng(seed))
    grammar.validate(t)
    assert t.variables[0] == grammar.start
    assert grammar.max_nodes is None or len(t) <= grammar.max_nodes
    # text form parses back to exactly the same annotated tree
    assert grammar.parse(t.to_text()) == t


def test_gram1_shape():
    t = GRAM1.generate(np.random.default_rng(0))
    assert t.ops[:2] == ("DIVIDE", "DIVIDE")
    # 7 DIVIDEs (3 levels) then 8 neurons
    assert t.ops.count("DIVIDE") == 7
    assert t.ops.count("SIMULT3") + t.ops.count("DIE") == 8
    assert set(t.ops) <= {"DIVIDE", "SIMULT3", "DIE", "SETBIAS", "DEFBIAS", "SETTAU", "DEFTAU",
                          "SIMULT4", "GROW", "DRAW", "NOLINK"}


def test_gramt_and_gram3_have_only_their_instructions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        assert set(GRAMT.generate(rng).ops) <= {"SIMULT8", "GROW2", "NOLINK"}
        assert set(GRAM3.generate(rng).ops) <= {"SIMULT3", "SETBIAS", "DEFBIAS", "SETTAU",
                                                "DEFTAU", "SIMULT4", "GROW2", "NOLINK"}


def test_validation_error_names_node_and_expected_variable():
    with pytest.raises(GrammarError) as e:
        GRAM1.parse("DIVIDE(a=0.1,r=0.2)[DIE DIE]")
    msg = str(e.value)
    assert "node 1" in msg and "'DIE'" in msg and "Level1" in msg and "DIVIDE(Level2, Level2)" \
        in msg
    with pytest.raises(GrammarError, match="node 0 'GROW2'.*Start2"):
        GRAMT.parse("GROW2(a=0.0,r=1.0,w=1.0)")
    # a Link that is not allowed in GRAM3 (DRAW)
    with pytest.raises(GrammarError, match="'DRAW'.*variable 'Link'"):
        GRAM3.parse("SIMULT3[DEFBIAS DEFTAU SIMULT4[NOLINK NOLINK NOLINK "
                    "DRAW(a=0.0,r=1.0,w=1.0)]]")


def test_validation_parameter_out_of_range():
    with pytest.raises(GrammarError, match=r"'SETBIAS': parameter b=10.0 outside"):
        GRAM3.parse("SIMULT3[SETBIAS(b=10.0) DEFTAU SIMULT4[NOLINK NOLINK NOLINK NOLINK]]")


def test_validate_detects_wrong_labels():
    t = GRAMT.generate(np.random.default_rng(2))
    wrong = Tree(t.ops, t.arities, t.params, ("Start2",) + ("Link",) * (len(t) - 1))
    with pytest.raises(GrammarError, match="labelled with variable 'Link'.*'Link2'"):
        GRAMT.validate(wrong)
    with pytest.raises(GrammarError):
        GRAMT.validate(parse_tree(t.to_text()))  # unannotated (None) labels


def test_max_nodes_enforced():
    g = unconstrained(8)
    with pytest.raises(GrammarError, match="max 8"):
        g.parse("SIMULT4[WAIT WAIT WAIT SIMULT4[WAIT WAIT WAIT WAIT]]")


def test_parse_errors():
    with pytest.raises(TreeError, match="takes parameters"):
        parse_tree("DIVIDE(a=0.1)[DIE DIE]")
    with pytest.raises(ValueError, match="unknown instruction 'FOO'"):
        parse_tree("FOO")
    with pytest.raises(TreeError, match="unexpected end"):
        parse_tree("DIVIDE(a=0.1,r=0.2)[DIE")
    with pytest.raises(TreeError, match="trailing text"):
        parse_tree("DIE DIE")
    with pytest.raises(TreeError, match="has 1 children"):
        parse_tree("DIE[WAIT]")
    with pytest.raises(TreeError, match="unexpected character"):
        parse_tree("DIE;")
    with pytest.raises(TreeError, match="'a' given twice"):
        parse_tree("DIVIDE(a=0.1,a=0.2,r=0.3)[DIE DIE]")


def test_parse_genome_annotates_listed_subprograms():
    t = GRAM1.generate(np.random.default_rng(3))
    text = "\n".join(["# a comment"] + [f"{k}: JP(k=6)" for k in range(6)] + [f"6: {t}"])
    g = parse_genome(text, {6: GRAM1})
    assert g.subprograms[6] == t and g.subprograms[0].variables == (None,)
    assert parse_genome(g.to_text(), {6: GRAM1}) == g
    with pytest.raises(TreeError, match="numbered"):
        parse_genome("0: WAIT\n2: WAIT")
    with pytest.raises(TreeError, match="defined twice"):
        parse_genome("0: WAIT\n0: WAIT")


def test_grammar_by_name():
    assert grammar_by_name("GRAM1") is GRAM1
    assert set(GRAMMARS) == {"GRAM1", "GRAMT", "GRAMP", "GRAM2", "GRAM3", "GRAM3+DRAW"}
    assert grammar_by_name("FREE32").max_nodes == 32
    with pytest.raises(ValueError, match="unknown grammar"):
        grammar_by_name("GRAM9")


def test_generation_is_deterministic():
    a = GRAMP.generate(np.random.default_rng(9))
    b = GRAMP.generate(np.random.default_rng(9))
    assert a == b and Genome((a,)).content_hash() == Genome((b,)).content_hash()


def _reference_generate(g, rng, var=None, budget=None):
    """Grammar.generate as defined: each node's production by
    ``rng.choice(n, p=w / w.sum())`` over those whose smallest tree fits."""
    var = g.start if var is None else var
    budget = (g.max_nodes if g.max_nodes is not None else 1 << 30) if budget is None else budget
    mins, ops, ars, pars, vs = g.min_sizes, [], [], [], []

    def grow(v, b):
        options = [p for p in g.rules[v] if 1 + sum(mins[c] for c in p.children) <= b]
        w = np.array([p.weight for p in options], dtype=float)
        prod = options[int(rng.choice(len(options), p=w / w.sum()))]
        ops.append(prod.op)
        ars.append(len(prod.children))
        pars.append(g.random_params(prod.op, rng))
        vs.append(v)
        used, rest = 1, sum(mins[c] for c in prod.children)
        for c in prod.children:
            rest -= mins[c]
            used += grow(c, int(b - used - rest))
        return used

    grow(var, budget)
    return Tree(tuple(ops), tuple(ars), tuple(pars), tuple(vs))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.05, 20.0), st.integers(8, 200))
def test_generate_draws_as_rng_choice_with_weights(seed, weight, budget):
    """The cached cdfs pick the production rng.choice(p=...) picks, with the same draws
    (the stream after the tree agrees too), for weighted and budget-bound grammars."""
    for g in (GRAM1, GRAMT, unconstrained(256, continuation_weight=weight)):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        bud = budget if g.max_nodes is not None else None
        assert g.generate(a, budget=bud) == _reference_generate(g, b, budget=bud)
        assert a.random() == b.random()


def test_random_params_are_the_draws_of_uniform_and_integers():
    from sgoce_dist.core.grammar import GRAMMARS, unconstrained
    from sgoce_dist.core.instructions import INSTRUCTIONS

    for g in (*GRAMMARS.values(), unconstrained(64)):
        for k, op in enumerate(INSTRUCTIONS):
            a, b = np.random.default_rng(k), np.random.default_rng(k)
            for _ in range(50):
                want = tuple(float(b.integers(int(p.lo), int(p.hi) + 1)) if p.integer
                             else float(b.uniform(p.lo, p.hi)) for p in g.param_specs(op))
                assert g.random_params(op, a) == want
