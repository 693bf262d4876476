"""Development: a genome executed by the precursor cells of a setup grows a network.

``develop(genome, setup, config) -> Development``. The exact semantics are in
``docs/core.md`` ("Development"); in short:

* Synchronous steps. At the start of a step every *active* cell (one that still reads
  its program) expands its current node(s) through the structural instructions
  (``SIMULTn``: all children, this step; ``JP k``: subprogram ``k``'s root, this step)
  down to the *acting* instructions it executes in this step. All of them read the state
  at the start of the step (the snapshot); their effects are applied at the end of the
  step in this fixed order: (1) births (each daughter copies its mother's snapshot state),
  (2) SETBIAS / SETTAU (per cell, the last one in tree order wins), (3) new connections
  (weights summed into existing ones, in a canonical order), (4) deaths.
* An acting node with a continuation child continues with it at the next step;
  ``DIVIDE`` continues the mother with child 1 and the daughter with child 2; a leaf ends
  that thread. A cell whose threads have all ended is an interneuron.
* Link targets are the cells nearest the target point among the allowed candidates
  of the snapshot (one vectorised distance computation per step); ties go to the lowest
  cell id; a target point outside the (target) module's bounds regresses.

The parts: :mod:`.devcompile` (program states compiled into blocks), :mod:`.devstate`
(the cell arrays), :mod:`.devstep` (one step), :mod:`.pruning` (the network).

Performance: each distinct cell state (tuple of thread positions) is compiled once per
genome into a block (the actions of one step, link instructions as a numpy array, plus the
continuation state); blocks that read only their own tree are cached on the tree object
(fixed and frozen subprograms are compiled once); cells in the same state are processed
together. The benchmark is ``bench/bench_development.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .devcompile import Compiler, DevelopmentError, check_genome
from .devstate import INTERNEURON, MOTONEURON, SENSOR, CellState, setup_cache
from .devstep import Groups, step
from .network import NetworkSpec
from .pruning import Sizes, extract_network
from .substrate import DevConfig, Setup
from .tree import Genome

OUTCOMES = ("complete", "max_steps", "max_cells")

_DEFAULT = DevConfig()


@dataclass(frozen=True, eq=False)
class Development:
    """Result of :func:`develop`.

    Attributes:
        network: the frozen network (pruned if ``config.prune``). Neurons: the setup's
            motoneurons in setup order (``motor_index = 0..n_motors-1``), then the
            interneurons in cell-id (birth) order; inputs: the sensory cells in setup order.
        positions: ``network.positions`` (neurons then inputs), for drawings.
        lineage: per network cell (same order as ``positions``), the index of the
            precursor it descends from in ``setup.precursors``; -1 for fixed cells.
        sizes: interneurons and connections before and after pruning.
        steps: number of development steps executed.
        outcome: ``"complete"`` | ``"max_steps"`` | ``"max_cells"``.
        note: why development stopped early (empty when complete).
    """

    network: NetworkSpec
    positions: np.ndarray
    lineage: np.ndarray
    sizes: Sizes
    steps: int
    outcome: str
    note: str = ""


def develop(genome: Genome, setup: Setup, config: DevConfig | None = None) -> Development:
    """Execute ``genome`` on ``setup``; see the module docstring and docs/core.md.

    Raises:
        DevelopmentError: the genome is not well formed for the setup (a precursor's start
            subprogram or a JP target is missing). A well-formed genome never raises:
            guard rails end development with outcome ``"max_steps"`` / ``"max_cells"``.
    """
    config = config or _DEFAULT
    kids = check_genome(genome, setup)
    sc = setup_cache(setup)
    st = CellState(sc, config)
    comp = Compiler(genome, kids, config.max_actions_per_step)
    nf = sc.n_fixed
    groups: Groups = {}
    for j, s in enumerate(sc.starts):
        groups.setdefault((comp.canon(s),), []).append(nf + j)
    n_dev = len(sc.starts)
    steps = 0
    outcome = "complete"
    notes: list[str] = []
    overflowed = False
    get = comp.get

    while groups:
        if steps >= config.max_steps:
            outcome = "max_steps"
            notes.append(f"{sum(map(len, groups.values()))} cells still developing after "
                         f"{steps} steps")
            break
        steps += 1
        groups, delta, capped, over = step(st, sc, groups, get, config.max_cells - n_dev)
        n_dev += delta
        overflowed |= over
        if capped:
            outcome = "max_cells"
            notes.append(f"more than {config.max_cells} cells at step {steps}")
            break

    if overflowed:
        if outcome == "complete":
            outcome = "max_steps"
        notes.append(f"a cell's step exceeded {config.max_actions_per_step} instructions "
                     "(JP cycle?); that program thread was ended")
    spec, lineage, sizes = extract_network(st, sc, config.prune)
    return Development(network=spec, positions=spec.positions, lineage=lineage, sizes=sizes,
                       steps=steps, outcome=outcome, note="; ".join(notes))


__all__ = ["INTERNEURON", "MOTONEURON", "OUTCOMES", "SENSOR", "Development",
           "DevelopmentError", "Sizes", "develop"]
