"""Helpers for runtime tests with real processes and real Zenoh."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from sgoce_dist.coordinator.log import read_log

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_experiment(path: Path, *, kind: str = "null", pop: int = 8, seconds: float = 0.01,
                     name: str = "t", extra_eval: str = "", islands: int = 1) -> Path:
    path.write_text(f"""
[experiment]
name = "{name}"
[setup]
builder = "locomotion"
[evolution]
pop_size = {pop}
n_islands = {islands}
n_migrants = 2
migration_interval = 20
[evaluator]
kind = "{kind}"
seconds = {seconds}
{extra_eval}
""")
    return path


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + os.pathsep + e.get("PYTHONPATH", "")
    e["RERUN_ANALYTICS"] = "0"
    return e


class Procs:
    """Tracks the subprocesses a test starts; kills them all (by pid) at teardown."""

    def __init__(self):
        self.procs: list[subprocess.Popen] = []

    def start(self, args: list[str], log: Path | None = None, prefix: list[str] | None = None,
              **kw) -> subprocess.Popen:
        out = open(log, "wb") if log else subprocess.DEVNULL  # noqa: SIM115
        p = subprocess.Popen([*(prefix or []), PY, "-m", "sgoce_dist.cli", *args], env=env(),
                             stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             start_new_session=True, cwd=REPO, **kw)
        p.log_path = log  # type: ignore[attr-defined]
        self.procs.append(p)
        return p

    def worker(self, endpoint: str, run: str, wid: str, log: Path, *extra: str,
               prefix: list[str] | None = None) -> subprocess.Popen:
        return self.start(["worker", "--connect", endpoint, "--run", run, "--id", wid,
                           "--log-level", "INFO", *extra], log, prefix=prefix)

    def cleanup(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.kill(p.pid, signal.SIGCONT)
                    os.killpg(p.pid, signal.SIGKILL)  # its own session: only its group
                except (ProcessLookupError, PermissionError):
                    pass
        for p in self.procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=5)


def wait_for(pred, timeout: float, what: str = "condition", step: float = 0.05):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout}s waiting for {what}")


def label(wid: str) -> str:
    """A worker address's ``--id`` label (the address adds ``.`` + 8 hex digits)."""
    return wid.rsplit(".", 1)[0]


def records(path: Path) -> list[tuple[str, dict]]:
    return [(t, m) for t, m, _ in read_log(path)]


def count_results(path: Path) -> int:
    return sum(1 for t, _m in records(path) if t in ("/result", "/failure"))


def check_complete(path: Path, total: int | None = None) -> dict:
    """Every eval id integrated exactly once; returns facts from the log."""
    recs = records(path)
    header = next(m for t, m in recs if t == "/run")
    told = [m["eval_id"] for t, m in recs if t in ("/result", "/failure")]
    c = Counter(told)
    dup = [k for k, n in c.items() if n > 1]
    assert not dup, f"eval ids told twice: {dup[:10]}"
    summary = [m for t, m in recs if t == "/summary"]
    assert summary, "no /summary in the log"
    assert summary[-1]["done"], summary[-1]
    n = total if total is not None else summary[-1]["evaluations_planned"]
    assert sorted(told) == list(range(n)), f"told {len(told)} ids, expected 0..{n - 1}"
    topics = Counter(t for t, _ in recs)
    return {"header": header, "summary": summary[-1], "topics": topics, "records": recs}


def dispatched(recs: list[tuple[str, dict]]) -> list[tuple[str, int, int]]:
    """(worker label, eval id, attempt) of every evaluation sent (the /dispatch records)."""
    return [(label(m["worker"]), e, a) for t, m in recs if t == "/dispatch"
            for e, a in m["items"]]


def sh(*args: str) -> subprocess.CompletedProcess:
    """A short system command (ip netns ...), its output captured."""
    return subprocess.run(list(args), capture_output=True, text=True, timeout=10)


def deploy_config(tmp: Path, name: str, subst: dict[str, str]) -> str:
    """``deploy/zenoh/<name>`` with test values substituted, written into ``tmp``."""
    text = (REPO / "deploy" / "zenoh" / name).read_text()
    for a, b in subst.items():
        text = text.replace(a, b)
    out = tmp / name
    out.write_text(text)
    return str(out)


def router_acl_configs(tmp: Path, users: str = "", router_name: str = "router"
                       ) -> dict[str, str]:
    """The shipped router ACL and the coordinator's and worker's credentials, with a test
    dictionary (router, coordinator, worker, plus ``users`` lines ``name:password``) and
    TLS certificates from ``deploy/gen-certs.sh`` (the router's for ``router_name``)."""
    certs = tmp / "certs"
    subprocess.run(["sh", str(REPO / "deploy" / "gen-certs.sh"), str(certs), router_name],
                   check=True, capture_output=True)
    if router_name != "router":  # the config names the router's files router.pem/.key
        for ext in ("pem", "key"):
            (certs / f"{router_name}.{ext}").rename(certs / f"router.{ext}")
    cred = tmp / "credentials.txt"
    cred.write_text("router:rpw\ncoordinator:cpw\nworker:wpw\n" + users)
    cred.chmod(0o600)
    subst = {"/etc/sgoce/credentials.txt": str(cred), "/etc/sgoce/certs": str(certs),
             "CHANGE-ME-router-password": "rpw",
             "CHANGE-ME-coordinator-password": "cpw", "CHANGE-ME-worker-password": "wpw"}
    return {name: deploy_config(tmp, name, subst)
            for name in ("router-acl.json5", "coordinator-usrpwd.json5", "worker-usrpwd.json5")}
