"""Development semantics: hand-computed cases, guard rails, mirror symmetry, properties.

Conventions of the expected values (see docs/core.md): network neurons are the
motoneurons (setup order) then the interneurons (cell-id order: precursors in setup order,
then daughters in birth order); inputs (sensory cells) come after the neurons, so a
connection from the first sensory cell has ``pre == n_neurons``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.core.development import DevelopmentError, develop
from sgoce_dist.core.grammar import GRAM1, unconstrained
from sgoce_dist.core.setups import LEGS, locomotion_setup
from sgoce_dist.core.substrate import (
    DevConfig,
    Module,
    Motoneuron,
    Precursor,
    SensorCell,
    Setup,
    SetupError,
)
from sgoce_dist.core.tree import Genome, parse_tree

NOPRUNE = DevConfig(prune=False)
PI = repr(math.pi)
HALF_PI = repr(math.pi / 2)


def genome(*texts: str) -> Genome:
    return Genome(tuple(parse_tree(t) for t in texts))


def links(dev) -> set[tuple[int, int, float]]:
    n = dev.network
    return {(int(p), int(q), float(w)) for p, q, w in zip(n.pre, n.post, n.weight, strict=True)}


def single(precursors=None, sensors=(), motors=(), bounds=(-5.0, -5.0, 5.0, 5.0)) -> Setup:
    precursors = precursors or (Precursor("P", 0, (0.0, 0.0), 0.0, 1, 0),)
    return Setup("test", (Module(0, "m0", bounds),), tuple(sensors), tuple(motors),
                 tuple(precursors))


# -- hand-computed cases ------------------------------------------------------------------
def test_divide_copies_in_out_and_self_connections():
    # P at (0,0), frame phi=0, h=+1; sensor S at (-2,0); motoneuron M at (2,0).
    # step 1 DRAW a=pi r=2: target (-2, 2.4e-16), nearest source S      -> S->P 0.5
    # step 2 GROW a=0 r=2: target (2,0) = M                              -> P->M 1.5
    # step 3 GROW a=0 r=0: target (0,0) = P itself (self-connection)    -> P->P -1.0
    # step 4 DIVIDE a=pi/2 r=1: daughter D at (cos(pi/2), 1) copies P's connections:
    #        S->D 0.5, D->M 1.5, and the self-loop becomes D's own D->D -1.0 (no P<->D).
    # step 5 both WAIT; step 6 nothing active: complete after 5 steps.
    s = single(sensors=[SensorCell("S", 0, (-2.0, 0.0))], motors=[Motoneuron("M", 0, (2.0, 0))])
    g = genome(f"DRAW(a={PI},r=2.0,w=0.5)[GROW(a=0.0,r=2.0,w=1.5)[GROW(a=0.0,r=0.0,w=-1.0)"
               f"[DIVIDE(a={HALF_PI},r=1.0)[WAIT WAIT]]]]")
    d = develop(g, s, NOPRUNE)
    assert d.outcome == "complete" and d.steps == 5
    # neurons: M=0, P=1, D=2; input S=3
    assert d.network.motor_names == ("M",) and d.network.input_names == ("S",)
    assert links(d) == {(3, 1, 0.5), (3, 2, 0.5), (1, 0, 1.5), (2, 0, 1.5), (1, 1, -1.0),
                        (2, 2, -1.0)}
    np.testing.assert_array_equal(d.positions, [[2, 0], [0, 0], [math.cos(math.pi / 2), 1],
                                                [-2, 0]])
    assert list(d.network.kind) == [1, 0, 0, 2]
    assert list(d.lineage) == [-1, 0, 0, -1]
    assert d.sizes.interneurons_before == 2 and d.sizes.connections_before == 6


def test_grow_outside_substrate_regresses_and_nearest_can_be_self():
    # P at (4,0), M at (4.5,0), bounds x <= 5.
    # step 1 GROW a=0 r=1.5: target (5.5, 0) lies outside -> regresses (although M is near)
    # step 2 GROW a=pi r=1.5: target (2.5, 0): P at distance 1.5, M at 2.0 -> P->P 3.0
    s = single([Precursor("P", 0, (4.0, 0.0), 0.0, 1, 0)], motors=[Motoneuron("M", 0, (4.5, 0))])
    d = develop(genome(f"GROW(a=0.0,r=1.5,w=2.0)[GROW(a={PI},r=1.5,w=3.0)]"), s, NOPRUNE)
    assert links(d) == {(1, 1, 3.0)}
    assert d.steps == 2


def test_grow_targets_no_sensor_draw_may_take_one():
    # S at (1,0) and M at (3,0). GROW aimed at (1,0): sensors are no GROW targets, nearest
    # allowed is P (distance 1; M at 2) -> P->P. DRAW aimed at (1,0): S -> S->P.
    s = single(sensors=[SensorCell("S", 0, (1.0, 0.0))], motors=[Motoneuron("M", 0, (3.0, 0))])
    d = develop(genome("SIMULT3[GROW(a=0.0,r=1.0,w=1.0) DRAW(a=0.0,r=1.0,w=2.0) NOLINK]"), s,
                NOPRUNE)
    assert links(d) == {(1, 1, 1.0), (2, 1, 2.0)}
    assert d.steps == 1


def test_die_removes_cell_and_its_connections():
    # step 1 DIVIDE a=0 r=1: D at (1,0). step 2: P GROWs to (1,0) = D (in the snapshot, so
    # the link is made) and D DIEs; deaths come last, so the link goes with D.
    d = develop(genome("DIVIDE(a=0.0,r=1.0)[GROW(a=0.0,r=1.0,w=2.0) DIE]"), single(), NOPRUNE)
    assert d.network.n_neurons == 1 and links(d) == set()
    assert d.sizes.interneurons_before == 1 and d.sizes.connections_before == 0
    assert d.steps == 2


def test_newborn_cells_are_not_targets_in_their_birth_step():
    # One step: SIMULT3 executes DIVIDE (D at (1,0)) and GROW aimed at (1,0) together; the
    # snapshot holds P (distance 1) and M at (3,0) only -> P->P. D copies the snapshot (no
    # self-loop yet) so it has no connection.
    s = single(motors=[Motoneuron("M", 0, (3.0, 0))])
    d = develop(genome("SIMULT3[DIVIDE(a=0.0,r=1.0)[WAIT WAIT] GROW(a=0.0,r=1.0,w=1.0) "
                       "NOLINK]"), s, NOPRUNE)
    assert links(d) == {(1, 1, 1.0)}
    np.testing.assert_array_equal(d.positions, [[3, 0], [0, 0], [1, 0]])
    assert d.steps == 2


def test_duplicate_connections_sum():
    # P->M twice in successive steps (1.5 + 0.25) and twice in one step (1 + 2) to P itself.
    s = single(motors=[Motoneuron("M", 0, (2.0, 0))])
    d = develop(genome("GROW(a=0.0,r=2.0,w=1.5)[GROW(a=0.0,r=2.0,w=0.25)"
                       "[SIMULT3[GROW(a=0.0,r=0.0,w=1.0) GROW(a=0.0,r=0.0,w=2.0) NOLINK]]]"),
                s, NOPRUNE)
    assert links(d) == {(1, 0, 1.75), (1, 1, 3.0)}
    assert d.sizes.connections_before == 2


def test_setbias_settau_inherited_by_daughter_defaults_elsewhere():
    # P: SETBIAS -1.5 and SETTAU 0.3 in step 1; step 2 DIVIDE: D inherits them.
    # Q (second precursor) only executes DEFBIAS/DEFTAU: keeps the config defaults.
    cfg = DevConfig(prune=False, bias=0.25, tau=0.2)
    s = single([Precursor("P", 0, (0.0, 0.0), 0.0, 1, 0),
                Precursor("Q", 0, (3.0, 0.0), 0.0, 1, 1, bias=-3.0)])
    g = genome("SIMULT3[SETBIAS(b=-1.5) SETTAU(tau=0.3) NOLINK[DIVIDE(a=0.0,r=1.0)[WAIT WAIT]]]",
               "SIMULT3[DEFBIAS DEFTAU NOLINK]")
    d = develop(g, s, cfg)
    # neurons: P=0, Q=1, D=2 (no motoneurons)
    np.testing.assert_array_equal(d.network.bias, [-1.5, -3.0, -1.5])
    np.testing.assert_array_equal(d.network.tau, [0.3, 0.2, 0.3])
    assert d.steps == 3


def test_simult_jp_are_structural_wait_takes_a_step():
    # Subprogram 0: JP 1 (no step); subprogram 1: WAIT[WAIT[GROW]]: GROW happens at step 3.
    s = single(motors=[Motoneuron("M", 0, (2.0, 0))])
    d = develop(genome("JP(k=1)", "WAIT[WAIT[GROW(a=0.0,r=2.0,w=1.0)]]"), s, NOPRUNE)
    assert d.steps == 3 and links(d) == {(1, 0, 1.0)}


def two_modules(prog_a: int = 0, prog_b: int = 1, inter=None) -> Setup:
    # module 0: [-5,5]x[-5,5]; module 1: [-5,5]x[15,25] (projection: translation by -20 in y)
    return Setup("two", (Module(0, "m0", (-5, -5, 5, 5)), Module(1, "m1", (-5, 15, 5, 25))),
                 precursors=(Precursor("A", 0, (0.0, 0.0), 0.0, 1, prog_a),
                             Precursor("B", 1, (0.0, 20.0), 0.0, 1, prog_b)), inter=inter)


def test_grow2_after_waits_sees_the_other_modules_daughter():
    # A divides at step 1 (daughter D at (1,0)). B WAITs one step, then GROW2 a=0 r=1:
    # target (1,20) in module 1 -> projected (1,0) in module 0 -> D (distance 0): B->D.
    # neurons: A=0, B=1, D=2
    d = develop(genome("DIVIDE(a=0.0,r=1.0)[WAIT WAIT]", "WAIT[GROW2(a=0.0,r=1.0,w=2.0)]"),
                two_modules(), NOPRUNE)
    assert links(d) == {(1, 2, 2.0)}
    # without the WAIT, GROW2 runs in step 1 and sees only A (distance 1): B->A
    d = develop(genome("DIVIDE(a=0.0,r=1.0)[WAIT WAIT]", "GROW2(a=0.0,r=1.0,w=2.0)"),
                two_modules(), NOPRUNE)
    assert links(d) == {(1, 0, 2.0)}


def test_grow_stays_in_module_draw2_reaches_into_the_other():
    # B's plain GROW aimed at (0,20) (r=0) finds B itself: module 0 is another layer.
    # B's DRAW2 aimed at (0,20) -> projected (0,0) -> A: A->B.
    d = develop(genome("WAIT", "SIMULT3[GROW(a=0.0,r=0.0,w=1.0) DRAW2(a=0.0,r=0.0,w=-2.0) "
                       "NOLINK]"), two_modules(), NOPRUNE)
    assert links(d) == {(1, 1, 1.0), (0, 1, -2.0)}


def test_forbidden_module_pairs():
    # default inter: 1 -> 0 only; so A's (module 0) GROW2 finds nothing
    d = develop(genome("GROW2(a=0.0,r=0.0,w=1.0)", "WAIT"), two_modules(), NOPRUNE)
    assert links(d) == set()
    # explicitly no pairs: B's GROW2 finds nothing either
    d = develop(genome("WAIT", "GROW2(a=0.0,r=0.0,w=1.0)"), two_modules(inter=()), NOPRUNE)
    assert links(d) == set()
    # three modules: C (module 2) GROW2s at its own origin, projected to (0,0) in module 0
    # (A at (3,0), distance 3) and in module 1 (B at its origin (0,20), distance 0).
    def three(inter):
        return Setup("three", tuple(Module(i, f"m{i}", (-5, 20 * i - 5, 5, 20 * i + 5))
                                    for i in range(3)),
                     precursors=(Precursor("A", 0, (3.0, 0.0), 0.0, 1, 0),
                                 Precursor("B", 1, (0.0, 20.0), 0.0, 1, 0),
                                 Precursor("C", 2, (0.0, 40.0), 0.0, 1, 1)), inter=inter)
    g = genome("WAIT", "GROW2(a=0.0,r=0.0,w=1.0)")
    # module 2 -> module 1 forbidden: only module 0's cells are candidates -> C->A
    assert links(develop(g, three(((1, 0), (2, 0))), NOPRUNE)) == {(2, 0, 1.0)}
    # allowed as well: the nearest over both target modules wins -> C->B
    assert links(develop(g, three(((1, 0), (2, 0), (2, 1))), NOPRUNE)) == {(2, 1, 1.0)}


def test_handedness_mirrors_frames():
    # Left precursor (-1,0) phi=pi/2 h=+1 and right (1,0) phi=pi/2 h=-1 share a program:
    # local angle a maps to pi/2 + a (left) and pi/2 - a (right): the daughters are at
    # (-1 - 0.8 sin 0.7, 0.8 cos 0.7) and (1 + 0.8 sin 0.7, 0.8 cos 0.7).
    s = single([Precursor("L", 0, (-1.0, 0.0), math.pi / 2, 1, 0),
                Precursor("R", 0, (1.0, 0.0), math.pi / 2, -1, 0)])
    d = develop(genome("DIVIDE(a=0.7,r=0.8)[WAIT WAIT]"), s, NOPRUNE)
    x, y = 0.8 * math.sin(0.7), 0.8 * math.cos(0.7)
    np.testing.assert_allclose(d.positions, [[-1, 0], [1, 0], [-1 - x, y], [1 + x, y]],
                               rtol=0, atol=1e-15)
    assert d.positions[2, 0] == -d.positions[3, 0] and d.positions[2, 1] == d.positions[3, 1]


def test_daughter_clamped_to_module_bounds():
    d = develop(genome("DIVIDE(a=0.0,r=1.0)[WAIT WAIT]"),
                single([Precursor("P", 0, (4.5, 4.5), math.pi / 4, 1, 0)]), NOPRUNE)
    np.testing.assert_array_equal(d.positions[1], [5.0, 5.0])


def test_pruning_keeps_cpgs_and_removes_dead_ends():
    # P: self-loop and P->M (a sensorless oscillator core: kept).
    # D (daughter, at (0,1)): S->D only, no path to M: pruned with its connection.
    s = single(sensors=[SensorCell("S", 0, (-2.0, 1.0))], motors=[Motoneuron("M", 0, (2.0, 0))])
    g = genome(f"DIVIDE(a={HALF_PI},r=1.0)[SIMULT3[GROW(a=0.0,r=0.0,w=1.0) "
               f"GROW(a=0.0,r=2.0,w=1.0) NOLINK] DRAW(a={PI},r=2.0,w=1.0)]")
    d = develop(g, s)
    assert d.sizes.interneurons_before == 2 and d.sizes.connections_before == 3
    assert d.sizes.interneurons_after == 1 and d.sizes.connections_after == 2
    assert d.network.n_neurons == 2 and links(d) == {(1, 1, 1.0), (1, 0, 1.0)}
    assert d.network.input_names == ("S",)
    du = develop(g, s, NOPRUNE)
    assert du.network.n_neurons == 3 and du.sizes == d.sizes


# -- guard rails and errors -----------------------------------------------------------------
def test_max_steps_guard():
    d = develop(genome("WAIT[JP(k=0)]"), single(), DevConfig(max_steps=7))
    assert d.outcome == "max_steps" and d.steps == 7 and d.note


def test_max_cells_guard():
    d = develop(genome("DIVIDE(a=0.3,r=0.5)[JP(k=0) JP(k=0)]"), single(),
                DevConfig(max_cells=20, prune=False))
    assert d.outcome == "max_cells" and d.network.n_neurons == 20


def test_jp_cycle_without_a_step():
    d = develop(genome("JP(k=1)", "JP(k=0)"), single(), NOPRUNE)
    assert d.outcome == "max_steps" and "JP" in d.note and d.network.n_neurons == 1


def test_malformed_genomes_raise():
    with pytest.raises(DevelopmentError, match="JP k=3"):
        develop(genome("JP(k=3)"), single())
    with pytest.raises(DevelopmentError, match="subprogram 2"):
        develop(genome("WAIT"), single([Precursor("P", 0, (0.0, 0.0), 0.0, 1, 2)]))


def test_setup_validation_errors():
    m = Module(0, "m0", (-1, -1, 1, 1))
    p = Precursor("P", 0, (0.0, 0.0), 0.0, 1, 0)
    with pytest.raises(SetupError, match="outside module"):
        Setup("s", (m,), motors=(Motoneuron("M", 0, (3.0, 0.0)),), precursors=(p,))
    with pytest.raises(SetupError, match="handedness"):
        Precursor("P", 0, (0.0, 0.0), 0.0, 0, 0)
    with pytest.raises(SetupError, match="duplicate cell name"):
        Setup("s", (m,), sensors=(SensorCell("X", 0, (0, 0)),),
              motors=(Motoneuron("X", 0, (0, 0)),), precursors=(p,))
    with pytest.raises(SetupError, match="unknown module"):
        Setup("s", (m,), precursors=(Precursor("P", 1, (0.0, 0.0), 0.0, 1, 0),))
    with pytest.raises(SetupError, match="different modules"):
        Setup("s", (m,), precursors=(p,), inter=((0, 0),))
    with pytest.raises(SetupError, match="bounds"):
        Module(0, "bad", (1, 0, 0, 1))
    with pytest.raises(SetupError, match="expected 0"):
        Setup("s", (Module(1, "m1", (-1, -1, 1, 1)),), precursors=(p,))


# -- mirror symmetry and properties -----------------------------------------------------------
MIRROR_LINEAGE = {0: 3, 1: 4, 2: 5, 3: 0, 4: 1, 5: 2}


def assert_mirror_symmetric(d, mirror_lineage=None) -> None:
    """Every cell has a mirror partner (x -> -x, left <-> right leg lineage, same kind, bias,
    tau) and the connections map onto themselves with identical weights."""
    mirror_lineage = mirror_lineage or MIRROR_LINEAGE
    net = d.network
    pos = d.positions
    key = {}
    for i, (x, y) in enumerate(pos):
        k = (float(x), float(y), int(net.kind[i]))
        assert k not in key, "co-located cells: mirror matching ambiguous"
        key[k] = i
    mirror = np.empty(len(pos), dtype=int)
    for i, (x, y) in enumerate(pos):
        j = key.get((-float(x), float(y), int(net.kind[i])))
        assert j is not None, f"cell {i} at {(x, y)} has no mirror image"
        lin = int(d.lineage[i])
        assert int(d.lineage[j]) == (mirror_lineage[lin] if lin >= 0 else -1)
        mirror[i] = j
    nn = net.n_neurons
    np.testing.assert_array_equal(net.bias, net.bias[mirror[:nn]])
    np.testing.assert_array_equal(net.tau, net.tau[mirror[:nn]])
    conns = sorted(zip(net.pre.tolist(), net.post.tolist(), net.weight.tolist(), strict=True))
    mapped = sorted((int(mirror[p]), int(mirror[q]), w) for p, q, w in conns)
    assert conns == mapped


def test_locomotion_setup_motor_sensor_mirror():
    setup, _ = locomotion_setup()
    for leg in LEGS:
        other = ("R" if leg[0] == "L" else "L") + leg[1]
        for c in (*setup.motors, *setup.sensors):
            if c.name.endswith(leg):
                twin = next(o for o in (*setup.motors, *setup.sensors)
                            if o.name == c.name[:-2] + other)
                assert twin.pos == (-c.pos[0], c.pos[1])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_gram1_locomotion_never_raises_and_is_mirror_symmetric(seed, prune):
    setup, template = locomotion_setup()
    g = template.random_genome(np.random.default_rng(seed))
    d = develop(g, setup, DevConfig(prune=prune))
    assert d.outcome == "complete" and d.steps == 4
    assert d.network.n_neurons == 18 + (d.sizes.interneurons_after if prune
                                        else d.sizes.interneurons_before)
    assert d.sizes.interneurons_before <= 48 and d.sizes.connections_before <= 48 * 4
    assert_mirror_symmetric(d)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_unconstrained_grammar_never_raises(seed):
    rng = np.random.default_rng(seed)
    g = Genome((unconstrained(96).generate(rng),))
    s = single([Precursor("P", 0, (0.0, 0.0), 0.3, 1, 0),
                Precursor("Q", 0, (1.0, 1.0), -2.0, -1, 0)],
               sensors=[SensorCell("S", 0, (-1.0, 2.0))], motors=[Motoneuron("M", 0, (2.0, -1))])
    d = develop(g, s, DevConfig(max_steps=24, max_cells=64))
    assert d.outcome in ("complete", "max_steps", "max_cells")
    assert d.steps <= 24 and d.sizes.interneurons_before <= 64
    assert np.all(np.isfinite(d.network.weight))


def test_development_is_deterministic():
    setup, template = locomotion_setup()
    g = template.random_genome(np.random.default_rng(5))
    a, b = develop(g, setup), develop(g, setup)
    assert a.network.content_hash() == b.network.content_hash()
    np.testing.assert_array_equal(a.positions, b.positions)


def test_gram1_single_precursor_sizes_bounded():
    # GRAM1 on one precursor: at most 8 interneurons and 32 link instructions.
    s = single(sensors=[SensorCell("S", 0, (-1.0, 0.0))], motors=[Motoneuron("M", 0, (1.0, 0))])
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = develop(Genome((GRAM1.generate(rng),)), s, NOPRUNE)
        assert d.steps == 4 and d.sizes.interneurons_before <= 8


def _geometric(d) -> list:
    """The network as a sorted list of (pre position, post position, weight) + neuron params."""
    pos = [tuple(p) for p in d.positions.tolist()]
    net = d.network
    conns = sorted((pos[p], pos[q], w) for p, q, w in zip(net.pre.tolist(), net.post.tolist(),
                                                         net.weight.tolist(), strict=True))
    cells = sorted((pos[i], float(net.bias[i]), float(net.tau[i]))
                   for i in range(net.n_neurons))
    return [conns, cells]


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_result_independent_of_cell_processing_order(seed):
    # Reversing the precursors (hence all cell ids and the processing order) gives the same
    # network up to relabelling.
    import dataclasses

    setup, template = locomotion_setup()
    g = template.random_genome(np.random.default_rng(seed))
    rev = dataclasses.replace(setup, precursors=setup.precursors[::-1])
    assert _geometric(develop(g, setup)) == _geometric(develop(g, rev))
