"""Variation operators: grammar closure (property tests), sizes, parameter mutation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.core.grammar import (
    GRAM1,
    GRAM2,
    GRAM3,
    GRAM3_DRAW,
    GRAMP,
    GRAMT,
    Grammar,
    Production,
    unconstrained,
)
from sgoce_dist.core.instructions import BIAS, TAU
from sgoce_dist.core.operators import (
    DefaultVariation,
    GenomeError,
    GenomeSpec,
    crossover,
    crossover_info,
    mutate_params,
    param_slots,
    parameter_mutation,
    reflect,
    subtree_mutation,
)
from sgoce_dist.core.tree import Genome, Tree, parse_tree

FREE64 = unconstrained(64)
GRAMMARS = [GRAM1, GRAMT, GRAMP, GRAM2, GRAM3, GRAM3_DRAW, FREE64]
IDS = [g.name for g in GRAMMARS]
SEEDS = st.integers(0, 2**32 - 1)


def _checked(tree: Tree, g: Grammar) -> None:
    """Derives from g (annotations included), respects max_nodes, consistent ends."""
    g.validate(tree)
    fresh = Tree(tree.ops, tree.arities, tree.params, tree.variables)
    assert fresh.ends == tree.ends
    if g.max_nodes is not None:
        assert len(tree) <= g.max_nodes


@pytest.mark.parametrize("g", GRAMMARS, ids=IDS)
@settings(max_examples=25, deadline=None)
@given(seed=SEEDS)
def test_crossover_derives_from_grammar(g: Grammar, seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b = g.generate(rng), g.generate(rng)
    child, info = crossover_info(a, b, rng, g.max_nodes)
    _checked(child, g)
    if info.node_a is not None:
        i, j = info.node_a, info.node_b
        assert a.variables[i] == b.variables[j] == info.variable
        sub = b.subtree(j)
        assert child.ops[:i] == a.ops[:i]
        assert child.ops[i:i + len(sub)] == sub.ops
        assert child.params[i:i + len(sub)] == sub.params
        assert child.ops[i + len(sub):] == a.ops[a.ends[i]:]


@pytest.mark.parametrize("g", GRAMMARS, ids=IDS)
@settings(max_examples=25, deadline=None)
@given(seed=SEEDS)
def test_subtree_mutation_derives_from_grammar(g: Grammar, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = g.generate(rng)
    for _ in range(3):
        t = subtree_mutation(t, g, rng)
        _checked(t, g)


@pytest.mark.parametrize("g", GRAMMARS, ids=IDS)
@settings(max_examples=15, deadline=None)
@given(seed=SEEDS)
def test_vary_chain_derives_from_grammar(g: Grammar, seed: int) -> None:
    """Many generations of vary() (high operator rates) stay in the language."""
    spec = GenomeSpec.single(g)
    rng = np.random.default_rng(seed)
    pop = [spec.random_genome(rng) for _ in range(6)]
    cfg = DefaultVariation(p_crossover=0.8, p_mutation=0.6, binom_n=8, param_sigma=0.5)
    for _ in range(30):
        a, b = pop[int(rng.integers(6))], pop[int(rng.integers(6))]
        child = spec.vary(a, b, rng, cfg)
        spec.validate(child)
        _checked(child.subprograms[0], g)
        pop[int(rng.integers(6))] = child


def test_crossover_respects_max_nodes_and_falls_back() -> None:
    g = unconstrained(40)
    rng = np.random.default_rng(3)
    big = [t for t in (g.generate(rng) for _ in range(400)) if len(t) >= 30][:10]
    assert len(big) >= 4
    for a in big:
        for b in big:
            c = crossover(a, b, rng, g.max_nodes)
            assert len(c) <= 40
            g.validate(c)
    # incompatible variables: A returned unchanged
    a, b = GRAM1.generate(rng), GRAMT.generate(rng)
    child, info = crossover_info(a, b, rng, None)
    assert child is a and info.node_a is None


def test_crossover_no_fitting_subtree_returns_parent() -> None:
    """Subtrees that would overflow the bound are never used; no fit at all: A back."""
    g = unconstrained(6)
    a = g.parse("SIMULT4[NOLINK NOLINK NOLINK NOLINK]")
    b = g.parse("DIVIDE(a=0.1,r=0.2)[SIMULT3[WAIT WAIT WAIT] DIE]")
    rng = np.random.default_rng(0)
    for _ in range(50):
        c = crossover(a, b, rng, max_nodes=5)
        assert len(c) <= 5
        g.validate(c)
    child, info = crossover_info(a, b, rng, max_nodes=0)
    assert child is a and info.node_a is None


def test_reflect() -> None:
    assert reflect(0.5, 0.0, 1.0) == 0.5
    assert reflect(1.25, 0.0, 1.0) == pytest.approx(0.75)
    assert reflect(-0.25, 0.0, 1.0) == pytest.approx(0.25)
    assert reflect(2.25, 0.0, 1.0) == pytest.approx(0.25)   # two reflections
    assert reflect(-1.75, 0.0, 1.0) == pytest.approx(0.25)
    assert reflect(3.0, 2.0, 2.0) == 2.0
    rng = np.random.default_rng(0)
    for v in rng.normal(0, 50, size=2000):
        r = reflect(float(v), -math.pi, math.pi)
        assert -math.pi <= r <= math.pi


def test_parameter_mutation_in_range_and_binomial_count() -> None:
    rng = np.random.default_rng(11)
    t = GRAM1.generate(rng)
    while len(param_slots(t, GRAM1)) < 20:
        t = GRAM1.generate(rng)
    slots = param_slots(t, GRAM1)
    counts = []
    for _ in range(3000):
        m = parameter_mutation(t, GRAM1, rng, sigma=0.3)
        GRAM1.validate(m)
        assert m.ops == t.ops and m.variables == t.variables
        changed = sum(m.params[i][k] != t.params[i][k] for i, k, _, _ in slots)
        counts.append(changed)
    counts = np.array(counts)
    assert abs(counts.mean() - 3.0) < 0.1          # Binomial(6, 0.5): mean 3
    assert abs(counts.var() - 1.5) < 0.2           # variance 1.5
    assert abs((counts == 0).mean() - 1 / 64) < 0.01


def test_parameter_mutation_sigma_scales_with_range() -> None:
    rng = np.random.default_rng(5)
    g = GRAM3
    mid = (TAU.lo + TAU.hi) / 2
    t = g.parse(f"SIMULT3[SETBIAS(b=0.0) SETTAU(tau={mid!r}) "
                "SIMULT4[NOLINK NOLINK NOLINK NOLINK]]")
    deltas = {"b": [], "tau": []}
    for _ in range(4000):
        m = parameter_mutation(t, g, rng, binom_n=2, binom_p=1.0, sigma=0.05)
        deltas["b"].append(m.params[1][0] - 0.0)
        deltas["tau"].append(m.params[2][0] - mid)
    assert np.std(deltas["b"]) == pytest.approx(0.05 * (BIAS.hi - BIAS.lo), rel=0.06)
    assert np.std(deltas["tau"]) == pytest.approx(0.05 * (TAU.hi - TAU.lo), rel=0.06)


def test_parameter_mutation_caps_and_skips_integers() -> None:
    g = Grammar("JG", "S", {"S": (Production("SIMULT3", ("X", "X", "X")),),
                            "X": (Production("JP"), Production("SETBIAS"))})
    t = g.parse("SIMULT3[JP(k=3) SETBIAS(b=1.0) JP(k=7)]")
    assert [(i, k) for i, k, _, _ in param_slots(t, g)] == [(2, 0)]
    rng = np.random.default_rng(0)
    for _ in range(200):
        m = parameter_mutation(t, g, rng)
        assert m.params[1] == (3.0,) and m.params[3] == (7.0,)
        g.validate(m)
    # no real parameters at all: nothing changes, count 0
    nolink = GRAMT.parse("SIMULT8[" + " ".join(["NOLINK"] * 8) + "]")
    out, n = mutate_params([nolink], [GRAMT], rng, binom_n=6, binom_p=1.0)
    assert out[0] is nolink and n == 0


def test_genome_spec_validate_messages() -> None:
    fixed = parse_tree("JP(k=1)")
    rng = np.random.default_rng(0)
    spec = GenomeSpec(Genome((fixed, GRAM1.generate(rng))), ((1, GRAM1),))
    g = spec.random_genome(rng)
    spec.validate(g)
    assert g.subprograms[0] == fixed
    bad = g.replace(1, parse_tree(g.subprograms[1].to_text()))  # unannotated
    with pytest.raises(GenomeError, match=r"subprogram 1: GRAM1: node 0 'DIVIDE'.*None"):
        spec.validate(bad)
    wrong = g.replace(1, GRAM3.generate(rng))
    with pytest.raises(GenomeError, match=r"subprogram 1: .*node 0 'SIMULT3'.*Start1"):
        spec.validate(wrong)
    with pytest.raises(GenomeError, match="subprogram 0 is fixed"):
        spec.validate(g.replace(0, parse_tree("JP(k=2)")))
    with pytest.raises(GenomeError, match="3 subprograms, spec expects 2"):
        spec.validate(Genome((fixed, fixed, fixed)))
    with pytest.raises(ValueError, match="out of range"):
        GenomeSpec(Genome((fixed,)), ((1, GRAM1),))


def test_genome_spec_two_evolved_subprograms() -> None:
    rng = np.random.default_rng(2)
    fixed = parse_tree("JP(k=1)")
    spec = GenomeSpec(Genome((fixed, GRAM2.generate(rng), GRAM3.generate(rng))),
                      ((1, GRAM2), (2, GRAM3)))
    pop = [spec.random_genome(rng) for _ in range(5)]
    for _ in range(100):
        c = spec.vary(pop[int(rng.integers(5))], pop[int(rng.integers(5))], rng)
        spec.validate(c)
        pop[int(rng.integers(5))] = c


def test_vary_is_a_pure_function_of_the_generator_state() -> None:
    spec = GenomeSpec.single(GRAM1)
    rng = np.random.default_rng(9)
    a, b = spec.random_genome(rng), spec.random_genome(rng)
    c1 = spec.vary(a, b, np.random.default_rng(42))
    c2 = spec.vary(a, b, np.random.default_rng(42))
    assert c1 == c2 and c1.content_hash() == c2.content_hash()


def _reference_mutate_params(trees, grammars, rng, binom_n=6, binom_p=0.5, sigma=0.1):
    """mutate_params as defined: slots numbered tree by tree, node by node, parameter by
    parameter; binomial count, choice of the slots, normals applied in slot order."""
    from sgoce_dist.core.treeops import param_slots, reflect

    count = int(rng.binomial(binom_n, binom_p))
    if count == 0:
        return list(trees), 0
    flat = [(t_idx, s) for t_idx, (t, g) in enumerate(zip(trees, grammars, strict=True))
            for s in param_slots(t, g)]
    count = min(count, len(flat))
    if count == 0:
        return list(trees), 0
    chosen = sorted(rng.choice(len(flat), size=count, replace=False).tolist())
    noise = rng.normal(0.0, 1.0, size=count).tolist()
    params = [list(map(list, t.params)) for t in trees]
    for c, slot in enumerate(chosen):
        t_idx, (i, k, lo, hi) = flat[slot]
        params[t_idx][i][k] = reflect(params[t_idx][i][k] + noise[c] * sigma * (hi - lo),
                                      lo, hi)
    touched = {flat[s][0] for s in chosen}
    return [Tree(t.ops, t.arities, tuple(map(tuple, params[j])), t.variables)
            if j in touched else t
            for j, t in enumerate(trees)], count


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4), st.floats(0.05, 1.0))
def test_mutate_params_equals_its_definition_over_several_trees(seed, n, p):
    from sgoce_dist.core.grammar import GRAM1, GRAMP, GRAMT

    gens = np.random.default_rng(seed)
    grams = [(GRAM1, GRAMT, GRAMP)[k % 3] for k in range(n)]
    trees = [g.generate(gens) for g in grams]
    a, b = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1)
    got, nc = mutate_params(trees, grams, a, binom_p=p)
    want, nw = _reference_mutate_params(trees, grams, b, binom_p=p)
    assert nc == nw and [t.params for t in got] == [t.params for t in want]
    # untouched trees are the same objects
    assert all(g is t for g, t, w in zip(got, trees, want, strict=True) if w is t)
    assert a.random() == b.random()
