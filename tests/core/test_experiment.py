"""Experiment configs: parsing, validation errors, content hash, building, the evolver."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sgoce_dist.config import load_experiment
from sgoce_dist.core.experiment import (
    ExperimentError,
    build_experiment,
    evolver_from_experiment,
    experiment_hash,
    parse_experiment,
    with_overrides,
)
from sgoce_dist.core.grammar import GRAM1, GRAMT

ROOT = Path(__file__).resolve().parents[2]
MIN = """
[experiment]
name = "t"
[setup]
builder = "locomotion"
[evolution]
pop_size = 12
budget = 5
seed = 3
[evaluator]
kind = "null"
"""


def test_parse_build_and_hash_is_key_order_free() -> None:
    d = parse_experiment(MIN)
    spec = build_experiment(d)
    assert spec.name == "t" and spec.budget == 5 and spec.seed == 3
    assert spec.ea.pop_size == 12
    assert dict(spec.genome_spec.evolved) == {6: GRAM1}
    assert spec.hash == experiment_hash(d)
    reordered = {k: d[k] for k in reversed(list(d))}
    assert experiment_hash(reordered) == spec.hash
    assert experiment_hash(parse_experiment(MIN.replace("seed = 3", "seed = 4"))) != spec.hash


@pytest.mark.parametrize("text, needle", [
    ("[experiment]\nname='x'\n[setup]\nbuilder='locomotion'\n", "missing section [evaluator]"),
    (MIN + "\n[bogus]\n", "unknown section"),
    (MIN.replace('builder = "locomotion"', 'builder = "nope"'), "[setup].builder"),
    (MIN.replace("pop_size = 12", "pop_size = -1"), "pop_size"),
    (MIN.replace("pop_size = 12", "popsize = 12"), "popsize"),
    (MIN + "\n[development]\nmax_step = 3\n", "max_step"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nmirrored = "no"'),
     "[setup].mirrored must be true or false"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nmirrored = false'),
     "mirrored"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nseparate = true'),
     "separate"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nseparate = 1'),
     "[setup].separate must be true or false"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\ninto_goal = "yes"'),
     "[setup].into_goal must be true or false"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\ninto_goal = true'),
     "into_goal"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nreach = 0'),
     "[setup].reach must be a number in (0, 10]"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nreach = true'),
     "[setup].reach must be a number"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nreach = "far"'),
     "[setup].reach must be a number"),
    (MIN.replace('builder = "locomotion"', 'builder = "locomotion"\nreach = 4'),
     "reach"),
    ("not toml ][", "invalid TOML"),
])
def test_broken_configs_name_what_is_wrong(text: str, needle: str) -> None:
    with pytest.raises(ExperimentError, match=None) as info:
        build_experiment(parse_experiment(text))
    assert needle in str(info.value)


LOCO = ROOT / "docs" / "figures" / "locomotion_seed0_20k_champion.genome"  # a GRAM1 genome


def test_frozen_module_is_required_checked_and_taken_from_tree_text() -> None:
    text = MIN.replace('builder = "locomotion"', 'builder = "speed_control"')
    with pytest.raises(ExperimentError, match="frozen subprogram"):
        build_experiment(parse_experiment(text))
    loco = LOCO.read_text().splitlines()[6].partition(":")[2].strip()
    spec = build_experiment(parse_experiment(text.replace(
        'builder = "speed_control"', f'builder = "speed_control"\nlocomotion = "{loco}"')))
    assert dict(spec.genome_spec.evolved) == {13: GRAMT}
    assert spec.template.fixed[12].to_text() == loco
    bad = "DIVIDE(a=0.5,r=0.5)[DIE DIE]"  # a tree, but not one GRAM1 derives
    with pytest.raises(ExperimentError, match=r"\[setup\].locomotion: .*not a GRAM1 program"):
        build_experiment(parse_experiment(text.replace(
            'builder = "speed_control"', f'builder = "speed_control"\nlocomotion = "{bad}"')))


def test_frozen_hashes_name_each_frozen_module_by_content() -> None:
    import hashlib

    from sgoce_dist.core.experiment import frozen_hashes

    assert frozen_hashes(parse_experiment(MIN)) == {}
    loco = LOCO.read_text().splitlines()[6].partition(":")[2].strip()
    d = parse_experiment(MIN.replace('builder = "locomotion"',
                                     f'builder = "speed_control"\nlocomotion = "{loco}"'))
    want = hashlib.sha256(loco.encode()).hexdigest()
    assert frozen_hashes(d) == {"locomotion (frozen)": want}


def test_setup_files_are_inlined(tmp_path) -> None:
    (tmp_path / "loco.genome").write_text(LOCO.read_text())
    exp = tmp_path / "e.toml"
    exp.write_text(MIN.replace('builder = "locomotion"',
                               'builder = "speed_control"\nlocomotion_file = "loco.genome"\n'
                               'locomotion_index = 6'))
    d = load_experiment(exp)
    assert "DIVIDE" in d["setup"]["locomotion"] and "locomotion_file" not in d["setup"]
    build_experiment(d)
    exp.write_text(MIN.replace('builder = "locomotion"', 'locomotion_file = "missing.txt"'))
    with pytest.raises(ExperimentError, match="missing file"):
        load_experiment(exp)


def test_evolver_from_experiment_modes_and_window() -> None:
    d = parse_experiment(MIN)
    ev = evolver_from_experiment(d, seed=1, budget=4, window=3)
    assert ev.config.window == 3 and ev.config.ordered
    assert not evolver_from_experiment(d, seed=1, budget=4, mode="unordered").config.ordered
    with pytest.raises(ExperimentError, match="mode"):
        evolver_from_experiment(d, seed=1, budget=4, mode="sideways")


def test_shipped_experiments_build() -> None:
    for name in ("locomotion", "locomotion_stable", "demo_oscillation", "speed_boolean",
                 "goal_seeking", "locomotion_rough", "switch_stimuli"):
        build_experiment(load_experiment(ROOT / "experiments" / f"{name}.toml"))


def test_initial_genomes_take_the_first_slots(tmp_path) -> None:
    """Genome files named in [evolution] (or added with add_initial_genomes) are inlined and
    become initial individuals 0, 1, ...; the rest of the population is what an unseeded
    run draws."""
    from sgoce_dist.config import add_initial_genomes

    base = build_experiment(parse_experiment(MIN))
    rng = np.random.default_rng(99)
    a, b = (base.genome_spec.random_genome(rng) for _ in range(2))
    (tmp_path / "a.genome").write_text(a.to_text())
    (tmp_path / "b.genome").write_text(b.to_text())
    exp = tmp_path / "e.toml"
    exp.write_text(MIN.replace("seed = 3", 'seed = 3\ninitial_genomes_file = ["a.genome"]'))
    d = add_initial_genomes(load_experiment(exp), [tmp_path / "b.genome"])
    assert d["evolution"]["initial_genomes"] == [a.to_text(), b.to_text()]
    assert "initial_genomes_file" not in d["evolution"]
    seeded = evolver_from_experiment(d, seed=3, budget=5)
    plain = evolver_from_experiment(parse_experiment(MIN), seed=3, budget=5)
    ts, tp = [seeded.ask() for _ in range(3)], [plain.ask() for _ in range(3)]
    assert [t.genome for t in ts[:2]] == [a, b] and tp[0].genome != a
    assert ts[2].genome == tp[2].genome and ts[2].seed == tp[2].seed
    assert experiment_hash(d) != experiment_hash(parse_experiment(MIN))


@pytest.mark.parametrize("evolution, needle", [
    ('initial_genomes = ["0: DIE"]', "initial_genomes"),
    ('initial_genomes = "6: DIE"', "must be a list"),
    ('initial_genomes = ["not a genome"]', "expected 'k: TREE'"),
])
def test_bad_initial_genomes_are_named(evolution: str, needle: str) -> None:
    with pytest.raises(ExperimentError, match=needle):
        build_experiment(parse_experiment(MIN.replace("seed = 3", f"seed = 3\n{evolution}")))


def test_more_initial_genomes_than_slots_is_refused() -> None:
    spec = build_experiment(parse_experiment(MIN))
    g = spec.genome_spec.random_genome(np.random.default_rng(1))
    d = parse_experiment(MIN.replace("pop_size = 12", "pop_size = 2").replace(
        "seed = 3", "seed = 3\ninitial_genomes = " + repr([g.to_text()] * 3).replace("'", '"')))
    with pytest.raises(ValueError, match="3 initial genomes for an initial population of 2"):
        evolver_from_experiment(d, seed=0, budget=1)


def test_overrides_merge_tables_key_by_key() -> None:
    text = MIN.replace('kind = "null"', 'kind = "null"\n[evaluator.body]\nfoot_travel = 0.04\n'
                                        'hip_z = 0.0')
    d = parse_experiment(text, overrides={"evaluator": {"body": {"hip_z": 0.05}, "noise": 0.1},
                                          "evolution": {"seed": 9}})
    assert d["evaluator"]["body"] == {"foot_travel": 0.04, "hip_z": 0.05}
    assert d["evaluator"]["noise"] == 0.1 and d["evolution"]["seed"] == 9
    assert d["evolution"]["pop_size"] == 12


def test_overrides_on_a_parsed_experiment_leave_it_as_it_was() -> None:
    text = MIN.replace('kind = "null"', 'kind = "null"\n[evaluator.body]\nfoot_travel = 0.04')
    d = parse_experiment(text)
    e = with_overrides(d, {"evaluator": {"body": {"hip_z": 0.05}}, "evolution": {"seed": 9}})
    assert e["evaluator"]["body"] == {"foot_travel": 0.04, "hip_z": 0.05}
    assert e["evolution"]["seed"] == 9 and e["evolution"]["pop_size"] == 12
    assert d == parse_experiment(text)
    with pytest.raises(ExperimentError, match="unknown section"):
        with_overrides(d, {"evalutor": {"noise": 0.1}})


def test_set_items_parse_as_toml_values() -> None:
    from sgoce_dist.config import parse_sets

    got = parse_sets(["evaluator.body_model=slung", "evaluator.noise=0.2",
                      "evaluator.body.hip_z = 0.05", 'experiment.name="x y"',
                      "evaluator.schedule=[[0, 1.0, 0.0]]", "development.prune=false"])
    assert got == {"evaluator": {"body_model": "slung", "noise": 0.2, "body": {"hip_z": 0.05},
                                 "schedule": [[0, 1.0, 0.0]]},
                   "experiment": {"name": "x y"}, "development": {"prune": False}}
    for bad in ("evaluator", "noise=1", "evaluator.=1", ".x=1"):
        with pytest.raises(ExperimentError, match="expected SECTION.KEY=VALUE"):
            parse_sets([bad])
    with pytest.raises(ExperimentError, match="as a value and a table"):
        parse_sets(["evaluator.body=1", "evaluator.body.hip_z=2"])
