"""The deployment recipes in ``deploy/`` call the commands with flags that exist.

Each ``sgoce`` command line in the systemd units and the Slurm script is parsed by that
subcommand's own argument parser, with example values substituted for the unit and shell
variables, and its endpoints are checked as the commands check them, so a renamed flag or
a mistyped endpoint breaks this test.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from sgoce_dist import protocol as P

DEPLOY = Path(__file__).resolve().parent.parent / "deploy"
VALUES = {"${SGOCE_LISTEN}": "tcp/10.0.0.1:7447", "${SGOCE_ROUTER}": "tcp/10.0.0.1:7447",
          "${SGOCE_ZENOH_CONFIG}": "/etc/sgoce/x.json5", "${SGOCE_SLOTS}": "16",
          "${SGOCE_EXPERIMENT}": "experiments/locomotion.toml", "${SGOCE_SEED}": "0",
          "%i": "myrun", "%H": "node01", '"$ROUTER"': "tcp/node01:7447",
          '"$RUN"': "myrun", '"${SLURM_CPUS_PER_TASK:-1}"': "32",
          '"tcp/0.0.0.0:${PORT}"': "tcp/0.0.0.0:7447", '"$SGOCE"': "sgoce"}


def parsers():
    from sgoce_dist import router
    from sgoce_dist.coordinator import cli_evolve
    from sgoce_dist.worker import cli as worker_cli

    return {"router": router.build_parser(), "worker": worker_cli.build_parser(),
            "evolve": cli_evolve.build_parser()}


def command_lines() -> list[tuple[str, str]]:
    out = []
    for unit in sorted((DEPLOY / "systemd").glob("*.service")):
        for line in unit.read_text().splitlines():
            if line.startswith("ExecStart="):
                out.append((unit.name, line.split("=", 1)[1]))
    text = (DEPLOY / "slurm" / "sgoce-workers.sbatch").read_text().replace("\\\n", " ")
    for line in text.splitlines():
        m = re.search(r'"\$SGOCE" (router|worker) .*?(?=&$|$)', line.strip())
        if m:
            out.append(("sgoce-workers.sbatch", m.group(0).rstrip(" &")))
    return out


@pytest.mark.parametrize(("where", "line"), command_lines(), ids=lambda v: str(v)[:40])
def test_every_recipe_command_parses(where, line):
    for k, v in VALUES.items():
        line = line.replace(k, v)
    argv = shlex.split(line)
    assert argv[0].endswith("sgoce"), (where, argv)
    args = parsers()[argv[1]].parse_args(argv[2:])
    P.check_endpoints(getattr(args, "connect", None), getattr(args, "listen", None))


def test_the_recipes_cover_router_coordinator_and_workers():
    names = {where for where, _ in command_lines()}
    assert {"sgoce-router.service", "sgoce-worker@.service", "sgoce-coordinator@.service",
            "sgoce-workers.sbatch"} <= names
    container = (DEPLOY / "container" / "Containerfile").read_text()
    assert 'ENTRYPOINT ["sgoce", "worker"]' in container and "pip install" in container


def test_the_units_pass_systemd_analyze(tmp_path):
    import shutil
    import subprocess
    import sys

    exe = shutil.which("systemd-analyze")
    if exe is None:
        pytest.skip("systemd-analyze is not installed")
    sgoce = str(Path(sys.executable).parent / "sgoce")
    paths = []
    for unit in sorted((DEPLOY / "systemd").glob("*.service")):
        name = unit.name.replace("@.", "@myrun.")   # a template is verified as an instance
        text = unit.read_text().replace("/opt/sgoce/.venv/bin/sgoce", sgoce)
        (tmp_path / name).write_text(text)
        paths.append(str(tmp_path / name))
    r = subprocess.run([exe, "verify", *paths], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr
