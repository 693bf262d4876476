"""The committed champions (experiments/champions/index.json) still do what it says."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sgoce_dist.config import load_experiment
from sgoce_dist.core.grammar import parse_genome
from sgoce_dist.sim import gait
from sgoce_dist.sim.resim import resimulate, trace_of

ROOT = Path(__file__).resolve().parents[2]
INDEX = json.loads((ROOT / "experiments" / "champions" / "index.json").read_text())
FIELDS = {"stage", "genome", "experiment", "seed", "noise_seeds", "distance",
          "stable_fraction", "falls", "gait", "stable_tripod"}


STAGE_FIELDS = {"speed": {"stage", "genome", "experiment", "seed", "noise_seeds", "frozen",
                          "base", "moves", "training_success", "clamped"},
                "goal": {"stage", "genome", "experiment", "seed", "noise_seeds", "frozen",
                         "base", "training_reached", "heldout", "heldout_reached"},
                "obstacle": {"stage", "genome", "experiment", "seed", "noise_seeds", "frozen",
                             "frozen_goal", "base", "training_reached", "heldout",
                             "heldout_reached"},
                "switch": {"stage", "genome", "experiment", "seed", "noise_seeds", "frozen",
                           "base", "stage_reached", "c2", "c3", "success"}}


def test_index_entries_are_complete_and_name_one_loco1():
    for e in INDEX:
        assert set(e) >= STAGE_FIELDS.get(e["stage"], FIELDS), e.get("genome")
        assert (ROOT / e["genome"]).is_file() and (ROOT / e["experiment"]).is_file()
        if e["stage"] == "locomotion":
            assert len(e["distance"]) == len(e["noise_seeds"]) == len(e["gait"])
        else:
            assert (ROOT / e["frozen"]).is_file()
    loco1 = [e for e in INDEX if e.get("name") == "LOCO1"]
    assert len(loco1) == 1 and loco1[0]["stable_tripod"]


@pytest.mark.parametrize("entry", [e for e in INDEX if e.get("stable_tripod")],
                         ids=lambda e: e["genome"])
def test_every_stable_tripod_walks_as_recorded_on_its_first_noise_seed(entry):
    d = load_experiment(ROOT / entry["experiment"])
    g = parse_genome((ROOT / entry["genome"]).read_text())
    tr = trace_of(resimulate(d, g, entry["noise_seeds"][0], poses=False)["envs"][0])
    assert tr.distance == pytest.approx(entry["distance"][0], abs=2e-3)
    assert tr.stable.mean() == pytest.approx(entry["stable_fraction"][0], abs=2e-3)
    assert gait.classify(tr).label == entry["gait"][0] == "tripod"


@pytest.mark.parametrize("entry", [e for e in INDEX if e["stage"] == "speed"],
                         ids=lambda e: e["genome"])
def test_every_speed_champion_moves_as_recorded_on_its_first_noise_seed(entry):
    d = load_experiment(ROOT / entry["experiment"])
    g = parse_genome((ROOT / entry["genome"]).read_text())
    tr = trace_of(resimulate(d, g, entry["noise_seeds"][0], poses=False)["envs"][0])
    import numpy as np

    cuts = [0, 200, 400, 600, 800, 1000]   # the experiment's schedule
    moved = [float(np.hypot(*(tr.com[b - 1, :2] - tr.com[a, :2])))
             for a, b in zip(cuts, cuts[1:], strict=False)]
    assert moved == pytest.approx([x for _on, x in entry["moves"][0]], abs=2e-3)


@pytest.mark.parametrize("entry", [e for e in INDEX if e["stage"] in ("goal", "obstacle")],
                         ids=lambda e: e["genome"])
def test_every_goal_champion_reaches_its_training_goals_as_recorded(entry):
    """Each training source or arena simulated alone on the first noise seed (``sgoce
    test --envs training``): as many reached without a collision as the index says."""
    d = load_experiment(ROOT / entry["experiment"])
    g = parse_genome((ROOT / entry["genome"]).read_text())
    ev = d["evaluator"]
    reached = 0
    for env in ev["environments"]:
        e = {**d, "evaluator": {**ev, "environments": [env]}}
        terms = resimulate(e, g, entry["noise_seeds"][0], poses=False)["terms"]
        reached += bool(terms["reached"]) and not terms.get("collided", 0.0)
    assert reached == entry["training_reached"][0]


@pytest.mark.parametrize("entry", [e for e in INDEX if e["stage"] == "switch"],
                         ids=lambda e: e["genome"])
def test_every_switch_champion_passes_its_phases_as_recorded(entry):
    """The three-phase evaluation on the first noise seed: the phase reached, c2, c3
    and success the index says."""
    d = load_experiment(ROOT / entry["experiment"])
    g = parse_genome((ROOT / entry["genome"]).read_text())
    terms = resimulate(d, g, entry["noise_seeds"][0], poses=False)["terms"]
    assert int(terms["stage"]) == entry["stage_reached"][0]
    assert terms.get("c2", 0.0) == pytest.approx(entry["c2"][0], abs=1e-3)
    assert terms.get("c3", 0.0) == pytest.approx(entry["c3"][0], abs=1e-3)
    assert bool(terms["success"]) == entry["success"][0]
