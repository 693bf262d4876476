"""The paper's setups (Figures 1, 12, 16, 19, 22): layout, templates, development timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgoce_dist.core.development import develop
from sgoce_dist.core.grammar import GRAM1, GRAM2, GRAM3, GRAM3_DRAW, GRAMP, GRAMT, GrammarError
from sgoce_dist.core.setups import (
    LEGS,
    MUSCLES,
    SETUPS,
    goal_seeking_setup,
    locomotion_setup,
    make_genome,
    obstacle_avoidance_setup,
    speed_control_setup,
    switch_setup,
)
from sgoce_dist.core.substrate import DevConfig
from sgoce_dist.core.tree import TreeError, parse_tree

from .test_development import assert_mirror_symmetric

NOPRUNE = DevConfig(prune=False)
RNG = np.random.default_rng(1234)
LOCO = GRAM1.generate(RNG)
GOAL = GRAM2.generate(RNG)


def build(name):
    if name in ("locomotion", "sect"):
        return SETUPS[name]()
    if name == "obstacle_avoidance":
        return obstacle_avoidance_setup(LOCO, GOAL)
    return SETUPS[name](LOCO)


def test_locomotion_layout():
    setup, tpl = locomotion_setup()
    assert [p.name for p in setup.precursors] == [f"precursor.{leg}" for leg in LEGS]
    assert [m.name for m in setup.motors] == [f"{m}.{leg}" for leg in LEGS for m in MUSCLES]
    assert [s.name for s in setup.sensors] == [f"angle.{leg}" for leg in LEGS]
    assert tpl.n_subprograms == 7 and tpl.evolved == ((6, GRAM1),)
    assert all(tpl.fixed[k].to_text() == "JP(k=6)" for k in range(6))
    for j, p in enumerate(setup.precursors):
        assert p.program == j and p.h == (1 if p.name.endswith(("L1", "L2", "L3")) else -1)
        # motoneurons and sensor of the leg within a link's reach (r <= 2)
        leg = LEGS[j]
        for c in (*setup.motors, *setup.sensors):
            if c.name.endswith(leg):
                assert math.dist(c.pos, p.pos) <= 2.0
    # left and right precursors are mirror images (x -> -x), with opposite handedness
    for a, b in zip(setup.precursors[:3], setup.precursors[3:], strict=True):
        assert a.pos == (-b.pos[0], b.pos[1]) and a.h == -b.h
        assert a.basis()[0] == b.basis()[0]
        assert a.basis()[1] == (-b.basis()[1][0], b.basis()[1][1])


def test_sect_layout():
    setup, tpl = SETUPS["sect"]()
    assert [m.name for m in setup.motors] == [f"{m}.{leg}" for leg in LEGS
                                              for m in ("HP", "VP", "HS", "VS")]
    assert [s.name for s in setup.sensors] == [f"angle.{leg}" for leg in LEGS] + [
        "ir.left", "ir.right", "touch.left", "touch.right"]
    assert tpl.evolved == ((6, GRAM1),)
    for j, p in enumerate(setup.precursors):  # each leg's cells within a link's reach
        for c in (*setup.motors, *setup.sensors):
            if c.name.endswith(LEGS[j]):
                assert math.dist(c.pos, p.pos) <= 2.0


@pytest.mark.parametrize("name", sorted(SETUPS))
def test_every_setup_develops_random_genomes(name):
    setup, tpl = build(name)
    rng = np.random.default_rng(7)
    for _ in range(10):
        g = tpl.random_genome(rng)
        tpl.validate(g)
        d = develop(g, setup)
        assert d.outcome == "complete"
        assert d.network.motor_names == tuple(m.name for m in setup.motors)
        assert d.network.input_names == tuple(s.name for s in setup.sensors)


@pytest.mark.parametrize("name,n_subs,evolved,grammar,steps", [
    ("locomotion", 7, 6, GRAM1, 4), ("speed_control", 14, 13, GRAMT, 4),
    ("switch", 10, 9, GRAMP, 5), ("goal_seeking", 10, 9, GRAM2, 5),
    ("obstacle_avoidance", 13, 12, GRAM3, 5)])
def test_templates_and_timing(name, n_subs, evolved, grammar, steps):
    setup, tpl = build(name)
    assert tpl.n_subprograms == n_subs and tpl.evolved == ((evolved, grammar),)
    d = develop(tpl.random_genome(np.random.default_rng(3)), setup)
    assert d.steps == steps


def test_template_errors():
    _, tpl = speed_control_setup()  # frozen locomotion slot left empty
    t = GRAMT.generate(np.random.default_rng(0))
    with pytest.raises(TreeError, match="frozen subprogram 12"):
        tpl.genome(t)
    g = tpl.genome(t, frozen={12: LOCO})
    assert g == tpl.with_frozen(12, LOCO).genome(t) == make_genome(tpl, t, {12: LOCO})
    with pytest.raises(TreeError, match="evolves 1"):
        tpl.genome([t, t], frozen={12: LOCO})
    with pytest.raises(TreeError, match="differs"):
        tpl.with_frozen(12, LOCO).validate(g.replace(6, parse_tree("WAIT")))
    assert tpl.evolved_trees(g) == (t,)


def _net_links(d):
    n = d.network
    return list(zip(n.pre.tolist(), n.post.tolist(), n.weight.tolist(), strict=True))


def test_speed_control_draws_the_command_and_grows_into_divided_cells():
    # Locomotion tree: DIVIDE a=0 (forward) with r = 0.5, 0.25, 0.125 at the three levels,
    # neurons without links: each leg's 8 cells sit at offsets 0, 0.125, ..., 0.875 ahead of
    # its precursor. GRAMT tree: one GROW2 a=0 r=0.875 (the rest NOLINK): projected into
    # module 0 it aims at the youngest third-generation cell (born at step 3), which the
    # GROW2 sees at step 4 thanks to DRAW, WAIT, WAIT.
    neuron = "SIMULT3[DEFBIAS DEFTAU SIMULT4[NOLINK NOLINK NOLINK NOLINK]]"
    l2 = f"DIVIDE(a=0.0,r=0.125)[{neuron} {neuron}]"
    l1 = f"DIVIDE(a=0.0,r=0.25)[{l2} {l2}]"
    loco = GRAM1.parse(f"DIVIDE(a=0.0,r=0.5)[{l1} {l1}]")
    gramt = GRAMT.parse("SIMULT8[GROW2(a=0.0,r=0.875,w=1.0) " + "NOLINK " * 7 + "]")
    for waits, offset in ((2, 0.875), (1, 0.75)):
        setup, tpl = speed_control_setup(loco, waits=waits)
        d = develop(tpl.genome(gramt), setup, NOPRUNE)
        assert d.outcome == "complete"
        net, pos = d.network, d.positions
        nn = net.n_neurons
        cmd = nn + [s.name for s in setup.sensors].index("command.0")
        speed = [i for i in range(nn) if net.module[i] == 1]
        assert len(speed) == 6
        conns = _net_links(d)
        for i in speed:
            leg = int(d.lineage[i]) - 6
            # DRAW from the control unit, weight 8
            assert (cmd, i, 8.0) in conns
            grown = [q for p, q, w in conns if p == i]
            assert len(grown) == 1
            q = grown[0]
            assert net.module[q] == 0 and int(d.lineage[q]) == leg
            ppos = setup.precursors[leg].pos
            np.testing.assert_allclose(pos[q], (ppos[0], ppos[1] + offset), atol=1e-12)


def test_goal_seeking_default_draw_copied_to_daughters():
    setup, tpl = goal_seeking_setup(LOCO)
    rng = np.random.default_rng(11)
    for _ in range(5):
        d = develop(tpl.random_genome(rng), setup, NOPRUNE)
        net = d.network
        names = list(net.input_names)
        conns = _net_links(d)
        for i in range(net.n_neurons):
            if net.module[i] == 1:
                side = "left" if d.lineage[i] == 6 else "right"
                src = net.n_neurons + names.index(f"odour.{side}")
                assert any(p == src and q == i for p, q, _ in conns)


def test_obstacle_avoidance_never_connects_module_2_into_module_1():
    setup, tpl = obstacle_avoidance_setup(LOCO, GOAL)
    assert setup.inter == ((1, 0), (2, 0))
    assert not setup.allows(2, 1)
    rng = np.random.default_rng(5)
    for _ in range(10):
        d = develop(tpl.random_genome(rng), setup, NOPRUNE)
        net = d.network
        mod = net.module
        for p, q, _ in _net_links(d):
            if mod[p] == 2:
                assert mod[q] in (0, 2)
            if mod[q] == 2 and p < net.n_neurons:
                assert mod[p] == 2  # nothing grows into module 2 from other modules


def test_into_goal_lets_module_2_grow_into_module_1_and_nothing_into_module_2():
    """into_goal = true adds the pair (2, 1): module 3's GROW2/DRAW2 may end in GRAD2's
    cells as well as in module 0's; still nothing of another module links into it."""
    setup, tpl = obstacle_avoidance_setup(LOCO, GOAL, into_goal=True)
    assert setup.inter == ((1, 0), (2, 0), (2, 1)) and setup.allows(2, 1)
    assert setup.precursors == obstacle_avoidance_setup(LOCO, GOAL)[0].precursors
    rng = np.random.default_rng(5)
    into = set()
    for _ in range(10):
        d = develop(tpl.random_genome(rng), setup, NOPRUNE)
        mod = d.network.module
        for p, q, _ in _net_links(d):
            if p < d.network.n_neurons and mod[p] == 2:
                into.add(int(mod[q]))
            if mod[q] == 2 and p < d.network.n_neurons:
                assert mod[p] == 2
    assert into == {0, 1}   # GRAM3 grows no links inside its own module


def test_recurrent_avoidance_module_may_draw_from_its_own_module_only():
    """recurrent = true: module 3 evolves under GRAM3+DRAW; its DRAWs bring connections
    into its neurons from cells of its own module (the neurons, the antenna sensors),
    which random genomes do grow; nothing of another module links into it. GRAM3
    itself refuses a DRAW."""
    setup, tpl = obstacle_avoidance_setup(LOCO, GOAL, recurrent=True)
    assert tpl.evolved == ((12, GRAM3_DRAW),)
    assert setup == obstacle_avoidance_setup(LOCO, GOAL)[0]
    _, reach = obstacle_avoidance_setup(LOCO, GOAL, recurrent=True, reach=4.0)
    assert reach.evolved[0][1].name == "GRAM3(r<=4)+DRAW"
    assert reach.evolved[0][1].params["GROW2"][1].hi == 4.0
    rng = np.random.default_rng(12)
    inner = 0
    for _ in range(20):
        d = develop(tpl.random_genome(rng), setup, NOPRUNE)
        net = d.network
        mod, n = net.module, net.n_neurons
        names = list(net.input_names)
        own = {n + names.index("antenna.left"), n + names.index("antenna.right")}
        for p, q, w in _net_links(d):
            if q < n and mod[q] == 2:
                assert p in own or (p < n and mod[p] == 2)
                # beyond the setup's DRAW of each precursor's own antenna (weight 8)
                inner += not (p in own and w == 8.0)
    assert inner > 0
    with pytest.raises(GrammarError):
        GRAM3.annotate(parse_tree("SIMULT3[DEFBIAS DEFTAU SIMULT4[DRAW(a=0.0,r=0.0,w=6.0) "
                                  "NOLINK NOLINK NOLINK]]"))


def test_a_draw_at_distance_zero_is_a_self_connection():
    """DRAW(r = 0) aims at the drawing cell's own position: the nearest cell is itself,
    so each side's neuron gets one connection from itself, of the DRAW's weight."""
    setup, tpl = obstacle_avoidance_setup(LOCO, GOAL, recurrent=True)
    t = parse_tree("SIMULT3[SETBIAS(b=-4.0) SETTAU(tau=0.3) SIMULT4[DRAW(a=0.0,r=0.0,w=6.0) "
                   "NOLINK NOLINK NOLINK]]")
    d = develop(tpl.genome(t), setup, NOPRUNE)
    net = d.network
    side = [i for i in range(net.n_neurons) if net.module[i] == 2]
    assert len(side) == 2
    selfs = [(p, w) for p, q, w in _net_links(d) if p == q and p in side]
    assert sorted(selfs) == [(i, 6.0) for i in side]
    assert not [q for p, q, _ in _net_links(d) if q in side and p < net.n_neurons and p != q]


def test_an_unmirrored_avoidance_module_grows_translated_copies():
    """mirrored = false: precursor 9 takes precursor 8's handedness; the antennae stay
    where they are and are still drawn into their own precursor's cells; the module is
    no longer mirror symmetric (the rest of the network is)."""
    mirrored, _ = obstacle_avoidance_setup(LOCO, GOAL)
    setup, tpl = obstacle_avoidance_setup(LOCO, GOAL, mirrored=False)
    assert [p.h for p in mirrored.precursors[8:]] == [1, -1]
    assert [p.h for p in setup.precursors[8:]] == [1, 1]
    assert setup.precursors[:8] == mirrored.precursors[:8]
    assert setup.sensors == mirrored.sensors
    rng = np.random.default_rng(8)
    asymmetric = 0
    for _ in range(5):
        d = develop(tpl.random_genome(rng), setup, NOPRUNE)
        names, conns = list(d.network.input_names), _net_links(d)
        for i in range(d.network.n_neurons):
            if d.network.module[i] == 2:
                side = "left" if d.lineage[i] == 8 else "right"
                src = d.network.n_neurons + names.index(f"antenna.{side}")
                assert any(p == src and q == i for p, q, _ in conns)
        try:
            assert_mirror_symmetric(d, {0: 3, 1: 4, 2: 5, 3: 0, 4: 1, 5: 2,
                                        **MIRRORS["obstacle_avoidance"]})
        except AssertionError:
            asymmetric += 1
    assert asymmetric == 5


def test_separate_avoidance_halves_grow_the_mirrored_module_from_one_tree_twice():
    """separate = true: precursor 9 jumps to subprogram 13, evolved under GRAM3 beside 12.
    Given the same tree in both, it grows exactly the mirrored module's network; given
    two different trees, the module is no longer mirror symmetric."""
    one, tpl1 = obstacle_avoidance_setup(LOCO, GOAL)
    two, tpl2 = obstacle_avoidance_setup(LOCO, GOAL, separate=True)
    assert tpl2.evolved == ((12, GRAM3), (13, GRAM3)) and tpl1.evolved == ((12, GRAM3),)
    assert [t.to_text().split("JP")[-1] for t in tpl2.fixed[8:10]] == ["(k=12)]]]]",
                                                                       "(k=13)]]]]"]
    assert two.precursors == one.precursors and two.sensors == one.sensors
    rng = np.random.default_rng(9)
    asymmetric = 0
    for _ in range(4):
        t, u = GRAM3.generate(rng), GRAM3.generate(rng)
        a = develop(tpl1.genome(t), one, NOPRUNE).network
        b = develop(tpl2.genome([t, t]), two, NOPRUNE).network
        for f in ("tau", "bias", "pre", "post", "weight", "positions", "module"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
        d = develop(tpl2.genome([t, u]), two, NOPRUNE)
        try:
            assert_mirror_symmetric(d, {0: 3, 1: 4, 2: 5, 3: 0, 4: 1, 5: 2,
                                        **MIRRORS["obstacle_avoidance"]})
        except AssertionError:
            asymmetric += 1
    assert asymmetric == 4


def test_switch_setup_layout():
    setup, tpl = switch_setup(LOCO)
    assert [s.name for s in setup.sensors][-2:] == ["command.0", "command.1"]
    assert [p.program for p in setup.precursors[6:]] == [6, 7]
    assert tpl.fixed[6].to_text() == "WAIT[WAIT[JP(k=9)]]"
    assert tpl.fixed[8] == LOCO


MIRRORS = {
    "locomotion": {},
    "speed_control": {6: 9, 7: 10, 8: 11, 9: 6, 10: 7, 11: 8},
    "switch": {6: 7, 7: 6},
    "goal_seeking": {6: 7, 7: 6},
    "obstacle_avoidance": {6: 7, 7: 6, 8: 9, 9: 8},
    "sect": {},
}


@pytest.mark.parametrize("name", sorted(SETUPS))
def test_every_setup_is_mirror_symmetric(name):
    setup, tpl = build(name)
    rng = np.random.default_rng(21)
    lineage = {0: 3, 1: 4, 2: 5, 3: 0, 4: 1, 5: 2, **MIRRORS[name]}
    for _ in range(5):
        assert_mirror_symmetric(develop(tpl.random_genome(rng), setup, NOPRUNE), lineage)


def test_reach_widens_only_the_avoidance_modules_grow2_range():
    """reach = 4: GRAM3's GROW2 may draw r in [0, 4] (random trees use the whole range);
    a link of r = 3.8 (the other side's front-leg motoneuron) is a GRAM3(r<=4) program and
    not a GRAM3 one; the rest of the setup is unchanged."""
    setup, tpl = obstacle_avoidance_setup(LOCO, GOAL, reach=4.0)
    base, tpl0 = obstacle_avoidance_setup(LOCO, GOAL)
    assert setup == base and tpl0.evolved[0][1] is GRAM3
    gram = tpl.evolved[0][1]
    assert gram.name == "GRAM3(r<=4)" and gram.rules == GRAM3.rules
    rng = np.random.default_rng(3)
    trees = [gram.generate(rng) for _ in range(40)]
    rs = [p[1] for t in trees for op, p in zip(t.ops, t.params, strict=True) if op == "GROW2"]
    assert rs and min(rs) >= 0.0 and max(rs) <= 4.0 and max(rs) > 2.0
    far = parse_tree("SIMULT3[DEFBIAS DEFTAU SIMULT4[GROW2(a=0.5,r=3.8,w=-8) NOLINK NOLINK "
                     "NOLINK]]")
    gram.annotate(far)
    with pytest.raises(GrammarError):
        GRAM3.annotate(far)
