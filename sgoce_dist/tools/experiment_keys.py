"""Generate ``docs/experiments.md``: every experiment key, its default and its meaning.

Read from the code itself (the dataclasses' fields and ``Attributes:`` docstrings, the
setup builders' signatures, the evaluators' key lists), so the reference cannot drift:
``tests/tools/test_experiment_keys.py`` fails when the committed file differs from what
this prints. Regenerate with::

    .venv/bin/python -m sgoce_dist.tools.experiment_keys > docs/experiments.md
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from collections.abc import Callable, Iterable

HEADER = """# Experiment files: every key

Generated from the code by `python -m sgoce_dist.tools.experiment_keys` (a test checks
that this file is up to date). An experiment is a TOML file with the tables below; any key
can be overridden from the command line with `--set SECTION.KEY=VALUE` (nested tables with
more dots, e.g. `--set evaluator.body.foot_travel=0.05`); `sgoce validate FILE` checks a
file without running it. Unknown keys are refused with the list of known ones. A pipeline
file (`[[stage]]` tables) is described in `docs/runtime.md`.

Counts: `budget` is the number of **offspring events**; a run makes `budget` +
`pop_size × n_islands` **evaluations** (the initial population first).
"""


def _attr_docs(cls: type) -> dict[str, str]:
    """``name: text`` entries of a class docstring's ``Attributes:`` section."""
    doc = inspect.getdoc(cls) or ""
    if "Attributes:" not in doc:
        return {}
    out: dict[str, str] = {}
    names: list[str] = []
    for line in doc.split("Attributes:", 1)[1].splitlines():
        m = re.match(r"^    ([a-z_][a-z0-9_, ]*):\s*(.*)$", line)
        if m:
            names = [n.strip() for n in m.group(1).split(",")]
            out[names[0]] = m.group(2).strip()
            for n in names[1:]:
                out[n] = f"see `{names[0]}`"
        elif line.startswith("        ") and names:
            out[names[0]] += " " + line.strip()
        elif line.strip() and not line.startswith(" "):
            break
    return out


def _fmt(v: object) -> str:
    if v is inspect.Parameter.empty or v is dataclasses.MISSING:
        return "required"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, tuple):
        v = list(v)
    return f"`{v!r}`".replace("True", "true").replace("False", "false")


def _one_line(text: str) -> str:
    return " ".join(text.replace("|", "\\|").split())


def _table(rows: Iterable[tuple[str, str, str]]) -> list[str]:
    lines = ["| key | default | meaning |", "|---|---|---|"]
    lines += [f"| `{k}` | {d} | {_one_line(m)} |" for k, d, m in rows]
    return lines + [""]


def _dataclass_rows(cls: type, skip: Iterable[str] = ()) -> list[tuple[str, str, str]]:
    docs = _attr_docs(cls)
    rows = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING
            else dataclasses.MISSING)
        rows.append((f.name, _fmt(default), docs.get(f.name, "")))
    return rows


def _signature_rows(fn: Callable, skip: Iterable[str] = ()) -> list[tuple[str, str, str]]:
    doc = inspect.getdoc(fn) or ""
    rows = []
    for name, p in inspect.signature(fn).parameters.items():
        if name in skip or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        m = re.search(rf"^\s*{name}(?:, [a-z_]+)*:\s*(.*)$", doc, re.M)
        rows.append((name, _fmt(p.default), m.group(1) if m else ""))
    return rows


def generate() -> str:
    from sgoce_dist.core.eatypes import EAConfig
    from sgoce_dist.core.oscillation import DEFAULT_CONFIG, tripod_oscillation_fitness
    from sgoce_dist.core.runner import _OSC_KEYS
    from sgoce_dist.core.setups import SETUPS
    from sgoce_dist.core.substrate import DevConfig
    from sgoce_dist.sim.evaluate import SimConfig
    from sgoce_dist.sim.fitness import FitnessSpec
    from sgoce_dist.sim.model import BodyConfig
    from sgoce_dist.sim.profiles import BODY_MODELS, DEFAULT_BODY_MODEL, DEFAULT_PROFILE
    from sgoce_dist.sim.runner import ENV_KEYS

    out = [HEADER, "## `[experiment]`", ""]
    out += _table([("name", "required", "the experiment's name (run names derive from it)"),
                   ("description", '`""`', "free text")])
    out += ["## `[setup]`", "",
            "`builder` (required) names the developmental setup. The later stages' builders "
            "take frozen modules: `<module>_file` names a genome file (relative to the "
            "experiment file; its text is inlined as `<module>`, so a run's log is "
            "self-contained), `<module>_index` the subprogram of that genome to take "
            "(default 6: the evolved subprogram of a locomotion genome). Frozen modules are "
            "checked against their grammar and never mutated.", ""]
    rows = []
    for name, fn in SETUPS.items():
        frozen = [k for k, p in inspect.signature(fn).parameters.items()
                  if p.default is None and k != "grammar"]
        what = (inspect.getdoc(fn) or "").split(";")[0].split(": ", 1)[0]
        keys = ", ".join(f"`{k}_file`" for k in frozen) or "none"
        rows.append((f"builder = \"{name}\"", keys, what))
    out += ["| builder | frozen modules | setup |", "|---|---|---|"]
    out += [f"| `{b}` | {k} | {_one_line(w)} |" for b, k, w in rows] + [""]
    out += _table([("grammar", "the setup's", "locomotion only: another grammar for the "
                    "evolved subprogram, by name (e.g. `\"FREE256\"`)"),
                   ("mirrored", "`true`", "obstacle avoidance only: `false` gives the "
                    "avoidance module's right precursor the left one's handedness, so its "
                    "one subprogram grows a translated copy, not a mirror image (an "
                    "asymmetric answer to both antennae touching)"),
                   ("separate", "`false`", "obstacle avoidance only: `true` gives the "
                    "avoidance module's right precursor a subprogram of its own (13), evolved "
                    "beside the left one's (12), so each side grows its own network"),
                   ("into_goal", "`false`", "obstacle avoidance only: `true` lets the "
                    "avoidance module's GROW2 links end in the goal-seeking module as well "
                    "as in the locomotion module (the nearest cell wins), which the paper "
                    "forbids"),
                   ("reach", "`2`", "obstacle avoidance only: the longest GROW2 of the "
                    "avoidance module (its grammar's `r` range, in substrate units; at 2 "
                    "its precursors reach no leg motoneuron of the other side)"),
                   ("recurrent", "`false`", "obstacle avoidance only: `true` evolves the "
                    "avoidance module under GRAM3+DRAW, whose links may also be DRAWs from "
                    "cells of its own module (a self-connection: a memory of a touch; the "
                    "other side's neuron; an antenna's sensory cell)")])
    run_rows = [("budget", "`1000`", "offspring events of a run (`--budget`)"),
                ("seed", "`0`", "the run's seed (`--seed`): every random draw derives from it"),
                ("initial_genomes_file", "`[]`", "genome files that take the first slots of "
                 "the initial population (`--init`)")]
    out += ["## `[evolution]`", ""] + _table(run_rows + _dataclass_rows(EAConfig))
    out += ["## `[development]`", ""] + _table(_dataclass_rows(DevConfig))
    out += ["## `[evaluator]`", "",
            "`kind` (required): `sim` (MuJoCo), `oscillation` (no physics), `sect` (the "
            "SECT robot's training model), `robot` (a robot endpoint), or the test "
            "kinds `null`, `sleep` (`seconds`), `cpu` (`iterations`).", "",
            "### kind `oscillation`", ""]
    sig = inspect.signature(tripod_oscillation_fitness).parameters
    doc = inspect.getdoc(tripod_oscillation_fitness) or ""
    rows = []
    for k in _OSC_KEYS:
        m = re.search(rf"^    {k}:\s*(.*(?:\n {{8,}}\S.*)*)", doc, re.M)
        default = sig[k].default
        if default is None:  # the score's constant
            default = getattr(DEFAULT_CONFIG, k)
        rows.append((k, _fmt(default), m.group(1) if m else ""))
    out += _table(rows)
    own = [("fitness", '`"locomotion"`', "`locomotion`, `speed`, `goal`, `obstacle` or "
            "`switch`"),
           ("duration_cycles", "`1000`", "control cycles of an evaluation"),
           ("schedule", "`[]`", "command inputs: `[[cycle, c0, c1], ...]`"),
           ("environment", '`"flat"`', "`flat` or `rough` (then `terrain_seed`, "
            "`terrain_amplitude`)"),
           ("terrain_seed", "`0`", "seed of the rough terrain"),
           ("terrain_amplitude", "`0.03`", "height amplitude of the rough terrain, m"),
           ("environments", "(none)", "a list of arena tables with keys "
            f"{', '.join(f'`{k}`' for k in sorted(ENV_KEYS))}; the score is their mean"),
           ("profile", f'`"{DEFAULT_PROFILE}"`', "physics settings: `fast`, `fine`, "
            "`reference` (docs/sim.md)"),
           ("body_model", f'`"{DEFAULT_BODY_MODEL}"`',
            f"the animat: {', '.join(f'`{k}`' for k in BODY_MODELS)} (docs/sim.md)"),
           ("body", "`{}`", "a table of body overrides (below)"),
           ("repeats", "`1`", "simulations per environment, each with its own bias-noise "
            "seed (the first is the evaluation's)"),
           ("repeat_score", '`"mean"`', "how the repeats' totals combine: `mean` or `min`"),
           ("arena_mirror", "`false`", "each of the `environments` mirrored (y -> -y) with "
            "probability 1/2, drawn per evaluation from its seed"),
           ("arena_jitter", "`0.0`", "each obstacle moved by up to this many m in x and y, "
            "drawn per evaluation from its seed")]
    out += ["### kind `sim`", "", "The evaluation:", ""] + _table(own)
    out += ["Fitness constants:", ""] + _table(_dataclass_rows(FitnessSpec, skip={"name"}))
    out += ["Simulation settings (a `profile` sets several of them; explicit keys win):",
            ""] + _table(_dataclass_rows(SimConfig, skip={"body"}))
    out += ["`[evaluator.body]` (a `body_model` sets several of them; explicit keys win):",
            ""] + _table(_dataclass_rows(BodyConfig))
    from sgoce_dist.robot.trial import TrialConfig

    out += ["### kinds `sect` and `robot`", "",
            "A trial of the SECT robot (docs/robot.md): `sect` in sim-sect's training model "
            "in lockstep, `robot` on a robot endpoint.", ""]
    out += _table(_dataclass_rows(TrialConfig))
    out += ["## `[robot]` (optional)", "",
            "Evaluations the coordinator also sends to robot endpoints; their results are "
            "logged beside the simulated ones (`/robot_result`), never told to the "
            "population.", ""]
    out += _table([("send", '`"champions"`', "`champions` (each new best), `every` "
                    "(each `every`-th evaluation id) or `none`"),
                   ("every", "`0`", "with `send = \"every\"`: the period, >= 1"),
                   ("deadline_s", "`600`", "a robot trial (with its operator gate) at most, s"),
                   ("evaluator", "`{}`", "`[robot.evaluator]`: the robot's trial, keys as "
                    "for kind `robot`")])
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    print(generate(), end="")
