"""How far the logged fitness of a run's best candidates flatters them: reads the
``robust.json`` that ``experiments/pick_robust.py RUN`` writes and prints, over its
candidates (the top by logged fitness and the champion), the mean logged fitness, the
mean validation score, their gap, their correlation, and the share of validation
evaluations that score like a pass (above ``--pass-score``: all five arenas reached
quickly on the obstacle stage), mean and best.

    .venv/bin/python experiments/pick_gap.py RUN [RUN ...] [--pass-score -2.2]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--pass-score", type=float, default=-2.2)
    args = ap.parse_args(argv)
    for run in args.runs:
        try:
            cands = json.loads((run / "robust.json").read_text())["candidates"]
            logged = np.array([float(c["logged"]) for c in cands])
            score = np.array([float(c["score"]) for c in cands])
            passed = np.array([np.mean(np.asarray(c["validation"], float) > args.pass_score)
                               for c in cands])
        except (OSError, ValueError, KeyError, TypeError) as e:
            print(f"{run}: cannot read robust.json ({e})", file=sys.stderr)
            return 1
        corr = float(np.corrcoef(logged, score)[0, 1]) if len(cands) > 1 else float("nan")
        print(f"{run}: {len(cands)} candidates, logged {logged.mean():.2f}, validation "
              f"{score.mean():.2f}, gap {logged.mean() - score.mean():.2f}, correlation "
              f"{corr:+.2f}, pass-like {passed.mean():.2f} (best {passed.max():.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
