"""``experiments/turn_probe.py``: a hand-written module 3 grows the links it names."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.core.experiment import build_experiment
from sgoce_dist.core.grammar import GrammarError, parse_genome

from .scripts import experiment_script


@pytest.fixture(scope="module")
def tp():
    return experiment_script("turn_probe")


def module_links(spec, text: str) -> dict[str, list[tuple[tuple[float, float], float]]]:
    """Per module-3 neuron (by its precursor's side): (target position, weight) of its
    outgoing links."""
    dev = spec.develop(parse_genome(text))
    net, n = dev.network, len(dev.network.tau)
    out: dict[str, list] = {}
    for i in np.nonzero(net.module[:n] == 2)[0]:
        side = spec.setup.precursors[dev.lineage[i]].name.rsplit(".", 1)[1]
        out[side] = sorted((tuple(np.round(net.positions[int(net.post[c])], 2)),
                            float(net.weight[c])) for c in np.nonzero(net.pre == i)[0])
    return out


def test_the_left_half_links_where_it_aims_and_the_right_stays_off(tp):
    spec = build_experiment(tp.load(tp.SEPARATE))
    left = next(p for p in spec.setup.precursors if p.name == "precursor.antenna.left")
    links = [(tp.CELLS[c], w) for c, w in tp.NAMED["hold R1 R2, L2 inner -8"]]
    text = tp.with_module(tp.SEPARATE, {"12": tp.module_tree(left, 4.0, links),
                                        "13": tp.OFF})
    got = module_links(spec, text)
    # UP.R1 and UP.R2 are the right legs' UP motoneurons: (1 + 1.5, 1.5) and (2.5, 0)
    assert got["left"] == sorted([((2.5, 1.5), -8.0), ((2.5, 0.0), -8.0),
                                  ((-0.36, -0.08), -8.0)])
    assert got.get("right", []) == []
    dev = spec.develop(parse_genome(text))
    m3 = np.nonzero(dev.network.module[:len(dev.network.tau)] == 2)[0]
    bias = {spec.setup.precursors[dev.lineage[i]].name: float(dev.network.bias[i]) for i in m3}
    assert bias == {"precursor.antenna.left": 4.0}   # the right half, without links, is pruned


def test_a_mirrored_module_grows_the_mirror_image_on_the_right(tp):
    spec = build_experiment(tp.load(tp.CIRCLES))
    left = next(p for p in spec.setup.precursors if p.name == "precursor.antenna.left")
    links = [(tp.CELLS[c], w) for c, w in tp.NAMED["hold R1 R2"]]
    got = module_links(spec, tp.with_module(tp.CIRCLES, {"12": tp.module_tree(left, -4.0,
                                                                              links)}))
    assert got["left"] == sorted([((2.5, 1.5), -8.0), ((2.5, 0.0), -8.0)])
    assert got["right"] == sorted([((-2.5, 1.5), -8.0), ((-2.5, 0.0), -8.0)])


def test_a_reflex_into_grad2_lands_on_its_cells_only_where_the_setup_allows(tp):
    """"hold R1, GRAD2 left off, L2 cell -8" aims at UP.R1, two G.L cells of GRAD2 and a
    module-0 cell: on the into_goal experiment the left half links to exactly those, the
    right half to their mirror images (UP.L1, the G.R cells, the R2 cell); on the circles
    experiment, where module 3 may reach module 0 only, no link of module 3 ends in
    module 1."""
    links = tp.REFLEXES["hold R1, GRAD2 left off, L2 cell -8"]
    for exp, allowed in ((tp.INTO_GOAL, True), (tp.CIRCLES, False)):
        spec = build_experiment(tp.load(exp))
        left = next(p for p in spec.setup.precursors if p.name == "precursor.antenna.left")
        text = tp.with_module(exp, {"12": tp.module_tree(
            left, -4.0, [(tp.LAYER[c], w) for c, w in links], layer=True)})
        dev = spec.develop(parse_genome(text))
        net = dev.network
        m3 = [c for c in range(len(net.pre)) if net.pre[c] < len(net.tau)
              and net.module[net.pre[c]] == 2]
        if not allowed:
            assert all(net.module[net.post[c]] == 0 for c in m3)
            continue
        got = module_links(spec, text)
        goal = [(tp.GOAL_CELLS[c], -8.0) for c in ("G.L outer", "G.L inner")]
        # UP.R1 at (1 + 1.5, 1.5); the L2 cell is module 0's left middle precursor (-1, 0)
        assert got["left"] == sorted([((2.5, 1.5), -8.0), ((-1.0, 0.0), -8.0), *goal])
        assert got["right"] == sorted([((-2.5, 1.5), -8.0), ((1.0, 0.0), -8.0),
                                       *[((-x, y), w) for (x, y), w in goal]])


def test_the_committed_reflex_baseline_is_the_one_turn_probe_writes(tp):
    """experiments/baselines/obstacle_reflex_into_goal.genome (the seed of the seeded
    runs) is ``--reflexes``' "hold R1, GRAD2 left off, L2 cell -8", byte for byte."""
    spec = build_experiment(tp.load(tp.INTO_GOAL))
    left = next(p for p in spec.setup.precursors if p.name == "precursor.antenna.left")
    links = [(tp.LAYER[c], w) for c, w in tp.REFLEXES["hold R1, GRAD2 left off, L2 cell -8"]]
    text = tp.with_module(tp.INTO_GOAL, {"12": tp.module_tree(left, -4.0, links, layer=True)})
    assert (tp.ROOT / "baselines/obstacle_reflex_into_goal.genome").read_text() == text


def test_the_separate_halves_reflex_baseline_grows_the_mirrored_one(tp):
    """obstacle_reflex_into_goal_separate.genome carries the mirrored baseline's tree in
    both halves' subprograms (12, 13): with ``separate`` it grows exactly that network."""
    base = tp.ROOT / "baselines/obstacle_reflex_into_goal.genome"
    sep = tp.ROOT / "baselines/obstacle_reflex_into_goal_separate.genome"
    tree = dict(ln.split(": ", 1) for ln in base.read_text().splitlines())["12"]
    trees = dict(ln.split(": ", 1) for ln in sep.read_text().splitlines())
    assert trees["12"] == trees["13"] == tree
    one = build_experiment(tp.load(tp.ROOT / "obstacle_avoidance_circles_reach.toml"))
    two = build_experiment(tp.load(tp.ROOT / "obstacle_avoidance_circles_reach.toml",
                                   {"setup": {"separate": True}}))
    a = one.develop(parse_genome(base.read_text())).network
    b = two.develop(parse_genome(sep.read_text())).network
    for f in ("tau", "bias", "pre", "post", "weight", "positions", "module"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_the_memory_reflex_baseline_remembers_a_touch_through_a_self_connection(tp, tmp_path):
    """experiments/baselines/obstacle_memory_reflex_recurrent.genome is what
    ``--memory-reflex`` writes; on the recurrent experiment each side's neuron has the
    time constant and bias of ``MEMORY``, one self-connection of weight 5, its antenna's
    drive of 8, and GROW2 links to the other front leg's UP motoneuron and GRAD2's two
    inner cells; the right side mirrors the left. The plain obstacle experiment (GRAM3)
    refuses it."""
    out = tmp_path / "memory.genome"
    assert tp.main(["--memory-reflex", str(out)]) == 0
    committed = tp.ROOT / "baselines/obstacle_memory_reflex_recurrent.genome"
    assert out.read_text() == committed.read_text()
    spec = build_experiment(tp.load(tp.RECURRENT))
    genome = parse_genome(committed.read_text(), dict(spec.template.evolved))
    dev = spec.develop(genome)
    net = dev.network
    n = len(net.tau)
    side = [int(i) for i in np.nonzero(net.module[:n] == 2)[0]]
    assert len(side) == 2
    names = list(net.input_names)
    for i in side:
        own = spec.setup.precursors[dev.lineage[i]].name.rsplit(".", 1)[1]  # left / right
        assert net.tau[i] == 1.5 and net.bias[i] == -4.0
        into = sorted((int(net.pre[c]), float(net.weight[c]))
                      for c in np.nonzero(net.post == i)[0])
        assert into == sorted([(i, 5.0), (n + names.index(f"antenna.{own}"), 8.0)])
        out_w = sorted(float(net.weight[c]) for c in np.nonzero(net.pre == i)[0]
                       if int(net.post[c]) != i)
        assert out_w == [-8.0, -8.0, 8.0]
    got = module_links(spec, committed.read_text())
    assert got["right"] == sorted(((-x, y), w) for (x, y), w in got["left"])
    assert ((2.5, 1.5), -8.0) in got["left"]   # UP.R1
    plain = build_experiment(tp.load(tp.ROOT / "obstacle_avoidance_circles_robust_goal.toml"))
    with pytest.raises(GrammarError, match="DRAW"):
        parse_genome(committed.read_text(), dict(plain.template.evolved))
