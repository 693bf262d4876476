"""Every test of a finished transient-stimuli run, in the order the results use them.

1. the logged champion, all three phases on the test noise seeds 1001-1013
   (``switch_phases.py RUN``: ``RUN/switch/``);
2. the pick: the best mean on validation seeds 2001-2005 among the logged champion and
   the 40 best distinct genomes of the final population, a tie at the best (within 1 %)
   broken on up to three more blocks of five seeds, 2006-2020 (``pick_robust.py RUN --top
   40 --champion --tie-rounds 3 --tie-tol 0.01``: ``RUN/robust.*``);
3. the pick on the test seeds (``switch_phases.py RUN --genome RUN/robust.genome``:
   ``RUN/robust_phases/``);
4. with ``--commit NAME``, the pick committed as ``experiments/champions/NAME.genome``
   with its ``index.json`` entry (``switch_commit.py``).

    .venv/bin/python experiments/switch_tests.py runs/switchwalk/s0 [--commit NAME]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import pick_robust  # noqa: E402
import switch_commit  # noqa: E402
import switch_phases  # noqa: E402

TEST_SEEDS = [str(s) for s in pick_robust.TEST_SEEDS]   # the convention pick_robust guards
VALIDATION_SEEDS = [str(s) for s in range(2001, 2006)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--commit", metavar="NAME", default=None)
    a = p.parse_args(argv)
    if not (a.run / "summary.json").is_file():
        print(f"switch_tests: {a.run} has no summary.json: the run has not finished",
              file=sys.stderr)
        return 2
    run = str(a.run)
    rc = (switch_phases.main([run, "--seeds", *TEST_SEEDS])
          or pick_robust.main([run, "--top", "40", "--champion", "--tie-rounds", "3",
                                "--tie-tol", "0.01", "--seeds", *VALIDATION_SEEDS])
          or switch_phases.main([run, "--genome", f"{run}/robust.genome", "--out",
                                 f"{run}/robust_phases", "--seeds", *TEST_SEEDS]))
    if rc or a.commit is None:
        return rc
    return switch_commit.main([run, a.commit])


if __name__ == "__main__":
    raise SystemExit(main())
