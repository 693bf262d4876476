"""The ``sgoce`` command: a thin dispatcher to the subcommands' own modules.

Each subcommand lives in the package that owns it and exposes ``main(argv) -> int``;
modules are imported lazily so that, e.g., the coordinator runs without MuJoCo.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("sgoce_dist.demo", "evolve tripod oscillations without physics (no simulator)"),
    "evolve": ("sgoce_dist.coordinator.cli_evolve", "run an experiment (coordinator + workers)"),
    "worker": ("sgoce_dist.worker.cli", "run a stateless evaluation worker"),
    "router": ("sgoce_dist.router", "a Zenoh router for runs across machines"),
    "robot": ("sgoce_dist.robot.cli", "a SECT robot endpoint (sim-sect or a serial servo "
              "controller), and its operator commands"),
    "resume": ("sgoce_dist.coordinator.cli_resume", "continue a run from its MCAP log"),
    "inspect": ("sgoce_dist.coordinator.cli_inspect", "summarise an MCAP run log"),
    "validate": ("sgoce_dist.coordinator.cli_validate",
                 "check an experiment or pipeline file without running it"),
    "replay": ("sgoce_dist.tools.cli_replay", "re-simulate a logged evaluation"),
    "export": ("sgoce_dist.tools.cli_export", "export a logged genome, network and figures"),
    "test": ("sgoce_dist.tools.cli_test", "run a logged controller in held-out arenas"),
}


def _usage() -> str:
    lines = ["usage: sgoce COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<9} {help_}" for name, (_, help_) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sgoce`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(_usage())
        return 0
    if argv and argv[0] == "--version":
        from importlib.metadata import PackageNotFoundError, version

        try:
            print(f"sgoce {version('sgoce-dist')}")
        except PackageNotFoundError:
            print("sgoce (not installed as a package)")
        return 0
    if not argv:
        print(_usage(), file=sys.stderr)
        return 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"sgoce: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    if name in ("evolve", "resume"):
        # A run started in the background by a non-interactive shell inherits SIGINT
        # ignored; a run always stops on Ctrl-C / kill -INT with a resumable log, so the
        # default handler comes back here, before the imports and checks of a start.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    module = importlib.import_module(COMMANDS[name][0])
    try:
        return int(module.main(rest) or 0)
    except KeyboardInterrupt:  # Ctrl-C or SIGINT outside a run's own handling (e.g. while a
        # finished stage writes its report): one line, the shell's 130, no traceback
        print(f"sgoce {name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `sgoce inspect RUN | head`: the reader left, stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes at exit
        return 1


if __name__ == "__main__":
    sys.exit(main())
