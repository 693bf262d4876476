"""Incremental pipelines: experiments run one after another, each stage seeded with the
champion of the stage before (``sgoce evolve PIPELINE.toml --seed S``).

A pipeline file has an ``[experiment]`` table (``name``, ``description``) and
``[[stage]]`` tables: ``name``, ``experiment`` (a TOML path relative to the pipeline
file), optional ``budget`` and ``window`` (defaults: the stage experiment's; window 64
when it has none), ``set`` (a table of experiment overrides, ``{section: {key: value}}``,
e.g. ``[stage.set.evaluator] body_model = "upright"``), ``init = "previous"`` (the
previous stage's best genomes take the first slots of the initial population) and
``init_count`` (how many: the champion and the next best distinct genomes of the previous
stage's final population, default 1). The seed applies to every stage. Output, in
``--out DIR``:

* ``pipeline.json``: the stages with their experiments inlined (the folder is
  self-contained: continuing never rereads the TOML files);
* ``<k>-<name>/``: one folder per stage with its log, champion and summary, exactly as
  ``sgoce evolve`` writes them; the stage's run name is ``<--run or pipeline
  name>-<stage>-s<seed>``.

Continuing: ``sgoce resume DIR`` (or the same ``sgoce evolve`` command with the same
``--out``) skips the finished stages (``summary.json`` with ``done``), resumes an
interrupted one from its latest log (``sgoce resume``'s replay: ordered mode ends in the
state of an uninterrupted run), then runs the rest.
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path
from typing import Any

from ..core.experiment import ExperimentError

FORMAT = "sgoce-pipeline/1"


def is_pipeline(path: str | Path) -> bool:
    """Whether ``path`` is a pipeline file (it has ``[[stage]]`` tables)."""
    try:
        with open(path, "rb") as f:
            return "stage" in tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return False  # the experiment loader reports these with its own clear line


def load_pipeline(path: str | Path, seed: int) -> dict:
    """The pipeline plan: ``{format, name, seed, stages: [{name, experiment, budget,
    window, init}]}`` with every stage experiment loaded and validated."""
    from ..config import load_experiment

    path = Path(path)
    with open(path, "rb") as f:
        d = tomllib.load(f)
    unknown = sorted(set(d) - {"experiment", "stage"})
    if unknown:
        raise ExperimentError(f"{path}: unknown table(s) {unknown} in a pipeline file")
    stages, names = [], set()
    for k, st in enumerate(d["stage"]):
        where = f"{path}: stage {k + 1}"
        bad = sorted(set(st) - {"name", "experiment", "budget", "window", "init",
                                "init_count", "set"})
        if bad or "name" not in st or "experiment" not in st:
            raise ExperimentError(f"{where}: needs name and experiment (optional budget, "
                                  f"window, set, init, init_count); unknown keys {bad}")
        name = str(st["name"])
        if name in names or not name.replace("-", "").replace("_", "").isalnum():
            raise ExperimentError(f"{where}: stage name {name!r} must be unique and "
                                  "alphanumeric (- and _ allowed)")
        names.add(name)
        init = st.get("init")
        if init not in (None, "previous") or (init and k == 0):
            raise ExperimentError(f"{where}: init must be \"previous\" (not on stage 1)")
        sets = st.get("set", {})
        if not isinstance(sets, dict) or not all(isinstance(v, dict) for v in sets.values()):
            raise ExperimentError(f"{where}: set must be a table of tables "
                                  "({section: {key: value}})")
        exp = load_experiment(path.parent / str(st["experiment"]), sets)
        evo = exp.get("evolution", {})
        budget = st.get("budget", evo.get("budget", 1000))
        window = st.get("window", evo.get("window", 64))
        count = st.get("init_count", 1)
        if "init_count" in st and not init:
            raise ExperimentError(f"{where}: init_count needs init = \"previous\"")
        # budget 0: the stage only evaluates its initial population (a selection stage)
        for key, v, lo in (("budget", budget, 0), ("window", window, 1),
                           ("init_count", count, 1)):
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ExperimentError(f"{where}: {key} must be an integer >= {lo}, got {v!r}")
        stages.append({"name": name, "experiment": exp, "budget": budget, "window": window,
                       "init": init, "init_count": count})
    if not stages:
        raise ExperimentError(f"{path}: a pipeline needs at least one [[stage]]")
    name = str(d.get("experiment", {}).get("name", path.stem))
    return {"format": FORMAT, "name": name, "seed": int(seed), "stages": stages}


def stage_dir(out: Path, k: int, stage: dict) -> Path:
    return out / f"{k + 1}-{stage['name']}"


def _done(d: Path) -> bool:
    try:
        return bool(json.loads((d / "summary.json").read_text()).get("done"))
    except (OSError, ValueError):
        return False


def _latest_log(d: Path) -> Path | None:
    logs = sorted(d.glob("run*.mcap"), key=lambda p: (len(p.name), p.name))
    return logs[-1] if logs else None


def best_genomes(stage_out: Path, count: int) -> list[str]:
    """The champion of a finished stage and, for ``count`` > 1, the next best distinct
    genomes of its final population (``population.json``), as genome texts."""
    try:
        texts = [(stage_out / "champion.genome").read_text()]
    except FileNotFoundError:
        raise ExperimentError(f"no champion in {stage_out}") from None
    if count > 1:
        try:
            rows = json.loads((stage_out / "population.json").read_text())["individuals"]
        except (OSError, ValueError, KeyError, TypeError):
            raise ExperimentError(f"{stage_out}/population.json is missing or unreadable "
                                  f"(needed for init_count = {count})") from None
        seen = {texts[0].strip()}
        for row in rows:
            t = str(row.get("genome", "")).strip()
            if len(texts) >= count:
                break
            if t and t not in seen and row.get("fitness") is not None:
                seen.add(t)
                texts.append(t + "\n")
    return texts


def run_pipeline(args: argparse.Namespace, plan: dict, out: Path) -> int:
    """Run (or continue) every stage of ``plan`` into ``out``; the first non-zero exit
    status of a stage stops the pipeline and is returned."""
    from ..config import add_initial_genomes
    from .cli_evolve import sanitize
    from .cli_resume import resume_log
    from .launch import launch

    out.mkdir(parents=True, exist_ok=True)
    saved = out / "pipeline.json"
    if saved.exists():
        if json.loads(saved.read_text()) != json.loads(json.dumps(plan)):
            print(f"sgoce: {out} holds another pipeline (stages or seed differ); "
                  "choose another --out", file=sys.stderr)
            return 2
    else:
        saved.write_text(json.dumps(plan, indent=1))
    seed = plan["seed"]
    for k, st in enumerate(plan["stages"]):
        d = stage_dir(out, k, st)
        label = f"stage {k + 1}/{len(plan['stages'])} ({st['name']})"
        if _done(d):
            print(f"{label}: done, skipped", file=sys.stderr)
            continue
        log = _latest_log(d)
        if log is not None:
            print(f"{label}: resuming {log}", file=sys.stderr)
            rc = resume_log(args, log, d, None)
        else:
            exp = st["experiment"]
            if st["init"] == "previous":
                prev = stage_dir(out, k - 1, plan["stages"][k - 1])
                try:
                    texts = best_genomes(prev, st.get("init_count", 1))
                    exp = add_initial_genomes(exp, texts=texts)
                except ExperimentError as exc:
                    print(f"sgoce: {label}: {exc}", file=sys.stderr)
                    return 2
            print(f"{label}: {st['budget']} events, seed {seed}, W = {st['window']}, into {d}",
                  file=sys.stderr)
            rc = launch(args, exp, seed=seed, budget=st["budget"], mode="ordered",
                        window=st["window"], out=d,
                        run=sanitize(f"{getattr(args, 'run', None) or plan['name']}-"
                                     f"{st['name']}-s{seed}"))
        if rc != 0:
            return rc
    print(f"pipeline {plan['name']} done: stages in {out}/", file=sys.stderr)
    return 0


def checked_pipeline(path: str | Path, seed: int) -> dict:
    """:func:`load_pipeline`, and every stage's evaluator checked as ``evolve`` checks a
    single experiment's; ExperimentError names the stage that is wrong."""
    from .checks import check_experiment

    plan = load_pipeline(path, seed)
    for k, st in enumerate(plan["stages"]):
        problem = check_experiment(st["experiment"])
        if problem:
            raise ExperimentError(f"{path}: stage {k + 1} ({st['name']}): {problem}")
    return plan


def pipeline_main(args: argparse.Namespace, out: Path | None) -> int:
    """``sgoce evolve PIPELINE.toml``: refuse per-run options, then run the pipeline."""
    import time

    bad = [opt for opt, v in (("--budget", args.budget), ("--init", args.init),
                              ("--set", getattr(args, "sets", None)),
                              ("--unordered", args.unordered), ("--window", args.window))
           if v not in (None, False)]
    if bad:
        print(f"sgoce evolve: {', '.join(bad)} cannot be used with a pipeline "
              "(set budgets and overrides per stage in the pipeline file)", file=sys.stderr)
        return 2
    seed = 0 if args.seed is None else int(args.seed)
    try:
        plan = checked_pipeline(args.experiment, seed)
    except ExperimentError as exc:
        print(f"sgoce evolve: {exc}", file=sys.stderr)
        return 2
    out = out or Path(f"runs/{plan['name']}-s{seed}-{time.strftime('%Y%m%d-%H%M%S')}")
    return run_pipeline(args, plan, out)


def resume_pipeline(args: argparse.Namespace, folder: Path) -> int:
    """``sgoce resume DIR`` on a pipeline folder."""
    plan: Any = json.loads((folder / "pipeline.json").read_text())
    if plan.get("format") != FORMAT:
        print(f"sgoce resume: {folder}/pipeline.json is not an sgoce pipeline", file=sys.stderr)
        return 2
    return run_pipeline(args, plan, folder)
