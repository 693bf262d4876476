"""Commands and processes that re-simulate logged evaluations: ``replay``, ``export``,
``test`` and the live view's re-simulation child.

The one package allowed to import both the coordinator's log readers and the simulator;
the coordinator itself never imports ``sgoce_dist.sim`` or MuJoCo (import contracts in
``pyproject.toml``, checked by ``lint-imports``).
"""
