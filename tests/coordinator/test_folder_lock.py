"""One coordinator per run folder: the lock, its release on a kill, and the CLI's refusal."""

from __future__ import annotations

import os
import signal
import subprocess

import pytest

from sgoce_dist.coordinator.folder_lock import LOCK_NAME, FolderBusy, FolderLock

from .helpers import PY, env, write_experiment

pytestmark = pytest.mark.timeout(60)


def test_a_second_holder_is_refused_and_told_the_first_ones_pid(tmp_path):
    busy = rf"in use by another coordinator \(pid {os.getpid()}\)"
    # flock conflicts between open file descriptions, even within one process
    with FolderLock(tmp_path), pytest.raises(FolderBusy, match=busy), FolderLock(tmp_path):
        pass
    with FolderLock(tmp_path) as lock:  # released on leaving the block
        assert lock.path.read_text() == f"{os.getpid()}\n"
    lock.release()  # again: nothing to do
    assert (tmp_path / LOCK_NAME).exists()  # the file stays; only the lock is dropped


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    code = ("import sys, time; from pathlib import Path; "
            "from sgoce_dist.coordinator.folder_lock import FolderLock\n"
            f"with FolderLock(Path({str(tmp_path)!r})):\n"
            "    print('held', flush=True); time.sleep(60)\n")
    p = subprocess.Popen([PY, "-c", code], stdout=subprocess.PIPE, text=True, env=env())
    try:
        assert p.stdout.readline().strip() == "held"
        with pytest.raises(FolderBusy, match=rf"pid {p.pid}\)"), FolderLock(tmp_path):
            pass
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
        p.stdout.close()
    with FolderLock(tmp_path):  # the kernel dropped the dead holder's lock
        pass


def test_evolve_and_resume_refuse_a_folder_another_coordinator_holds(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    out = tmp_path / "out"
    base = [PY, "-m", "sgoce_dist.cli"]
    flags = ["--budget", "5", "--workers", "1", "--quiet", "--no-figures"]
    done = subprocess.run([*base, "evolve", str(exp), "--out", str(out), *flags], env=env(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    before = sorted(p.name for p in out.iterdir())
    with FolderLock(out):
        r = subprocess.run([*base, "resume", str(out / "run.mcap"), *flags], env=env(),
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2
        assert f"{out} is in use by another coordinator (pid {os.getpid()})" in r.stderr
        assert sorted(p.name for p in out.iterdir()) == before  # no run.r1.mcap started
        fresh = tmp_path / "fresh"
        fresh.mkdir()
        with FolderLock(fresh):
            r = subprocess.run([*base, "evolve", str(exp), "--out", str(fresh), *flags],
                               env=env(), capture_output=True, text=True, timeout=60)
            assert r.returncode == 2 and "in use by another coordinator" in r.stderr
            assert not (fresh / "run.mcap").exists()
    r = subprocess.run([*base, "resume", str(out / "run.mcap"), *flags], env=env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr  # free again: the same resume goes ahead
