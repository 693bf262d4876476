"""Move a genome's evolved subprograms onto another experiment's frozen modules.

A genome file holds every subprogram, the frozen modules of earlier stages included, and
``sgoce evolve --init`` refuses one whose frozen subprograms differ from the experiment's
(they would not be the modules the run is built on). When an earlier module is replaced,
e.g. the obstacle stage moved onto a newly evolved goal seeker, this writes the genome
whose evolved subprograms are ``GENOME``'s and whose every other subprogram is
``EXPERIMENT``'s (its fixed programs and the frozen modules it names), checked against
that experiment's grammars, so the module evolved before can seed the new runs:

    .venv/bin/python experiments/rebase.py GENOME --experiment NEW.toml --out OUT.genome
        [--set SECTION.KEY=VALUE]

The two experiments must share the setup's layout (the same builder and options); what
the moved module's links reach in the new frozen modules is for the developed network to
show (``sgoce inspect``, ``sgoce test``). A bad file, an unknown setup key, or a genome
with another number of subprograms is one line and exit 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sgoce_dist.config import load_experiment, parse_sets
from sgoce_dist.core.experiment import ExperimentError, build_experiment
from sgoce_dist.core.grammar import parse_genome
from sgoce_dist.core.tree import Genome, TreeError


def rebase(text: str, experiment: dict) -> Genome:
    """The evolved subprograms of the genome ``text`` in ``experiment``'s template (every
    other slot the experiment's), validated against its grammars.

    Raises:
        TreeError: another number of subprograms, or an evolved tree its grammar refuses.
    """
    template = build_experiment(experiment).template
    genome = parse_genome(text, dict(template.evolved))
    if len(genome.subprograms) != template.n_subprograms:
        raise TreeError(f"genome has {len(genome.subprograms)} subprograms, the experiment's "
                        f"setup {template.n_subprograms}")
    out = template.genome({i: genome.subprograms[i] for i in template.evolved_indices})
    template.validate(out)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("genome", type=Path)
    ap.add_argument("--experiment", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--set", dest="sets", action="append", default=[],
                    metavar="SECTION.KEY=VALUE")
    args = ap.parse_args(argv)
    exp = args.experiment
    try:
        d = load_experiment(exp, parse_sets(args.sets) if args.sets else None)
        out = rebase(args.genome.read_text(), d)
        args.out.write_text(out.to_text() + "\n")
    except (OSError, ExperimentError, TreeError, ValueError) as e:
        print(f"rebase.py: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: the evolved subprograms of {args.genome} on {exp}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
