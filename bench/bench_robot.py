"""Robot endpoint figures: control-loop timing, watchdog latency, the reality gap.

    python bench/bench_robot.py [--genome FILE --experiment TOML] [--seeds 1001 1002 1003]

1. Control-loop timing (10 ms period, 1000 ticks, the network in its own process):
   sim-sect's robot world in real time, and the serial driver against the SSC-32
   emulator on a pseudo-terminal. Jitter = tick start against its schedule.
2. Watchdog latency: a driver that blocks mid-trial (20 times): how long after the
   missed tick the safe pose was sent; and a network process stopped with SIGSTOP.
3. The reality gap of a champion: forward distance and gait class in the training model
   (lockstep) against the robot world (real time), on each noise seed.
Defaults: the SWAN walker experiments/champions/locomotion_select_seed1.genome on the
SWAN substrate (mapped onto the SECT servos); pass a SECT champion with
``--experiment experiments/sect_locomotion.toml``.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sgoce_dist.config import load_experiment  # noqa: E402
from sgoce_dist.core.grammar import parse_genome  # noqa: E402
from sgoce_dist.robot.brain import Brain  # noqa: E402
from sgoce_dist.robot.calibration import Calibration  # noqa: E402
from sgoce_dist.robot.driver import SerialDriver  # noqa: E402
from sgoce_dist.robot.emulator import Emulator  # noqa: E402
from sgoce_dist.robot.position import (  # noqa: E402
    GroundTruth,
    OperatorEntry,
    PositionSource,
)
from sgoce_dist.robot.safety import EStop, Limiter, Watchdog  # noqa: E402
from sgoce_dist.robot.simsect import ROBOT, TRAINING, SimSectDriver  # noqa: E402
from sgoce_dist.robot.trial import Guard, InlineNet, TrialConfig, run_trial  # noqa: E402
from tests.robot.helpers import RecordingDriver  # noqa: E402


def robot_exp(path: str, cycles: int) -> dict:
    exp = load_experiment(ROOT / path, {"evaluator": {}})
    noise = float(exp["evaluator"].get("noise", 0.1))
    exp.pop("robot", None)
    exp["evaluator"] = {"kind": "robot", "noise": noise, "duration_cycles": cycles}
    return exp


def guard(drv, watchdog: bool = True) -> Guard:
    g = Guard(Limiter(drv.calibration, 0.01), EStop(), None, threading.Event())
    if watchdog:
        def fire(why):
            drv.safe_pose()
            g.abort_reason, _ = f"watchdog: {why}", g.abort.set()
        g.watchdog = Watchdog(0.01, fire)
    return g


def robot_world_trial(exp: dict, wire, seed: int, cfg: TrialConfig, brain: Brain) -> dict:
    """One real-time trial in sim-sect's robot world, watchdog armed."""
    d = SimSectDriver(world=ROBOT, realtime=True, seed=seed)
    d.open()
    g = guard(d)
    try:
        return run_trial(d, brain, exp, wire, seed, cfg, GroundTruth(d), g)
    finally:
        g.watchdog.close()
        d.close()


def timing(exp: dict, wire, seeds: list[int]) -> None:
    cfg = TrialConfig.from_evaluator(exp["evaluator"])
    print("1. control loop, 10 ms period, network in its own process")
    print(f"   {'driver':<22} {'seed':>5} {'jitter rms':>11} {'jitter max':>11} "
          f"{'loop max':>9} {'missed':>7}")
    brain = Brain()
    try:
        for seed in seeds:
            _row("sim-sect (robot world)", seed, robot_world_trial(exp, wire, seed, cfg, brain))
        for seed in seeds:
            with Emulator(inputs=lambda: {"VA": 0, "VB": 0, "A": 1, "B": 1}) as emu:
                # the emulator shares this process (and its GIL) with the control loop,
                # so it may answer later than a controller would: 8 ms, not 5
                d = SerialDriver(emu.port, Calibration(), baud=230400, reply_timeout_s=0.008,
                                 write_timeout_s=0.008)
                d.open()
                g = guard(d)
                r = run_trial(d, brain, exp, wire, seed, cfg, OperatorEntry(lambda p: "0"), g)
                g.watchdog.close()
                d.close()
            _row("serial + emulator (pty)", seed, r)
    finally:
        brain.close()


def _row(name: str, seed: int, r: dict) -> None:
    t = r["terms"]
    print(f"   {name:<22} {seed:>5} {t['jitter_rms_ms']:>8.3f} ms {t['jitter_max_ms']:>8.2f} ms "
          f"{t['loop_ms_max']:>6.2f} ms {int(t['missed_deadlines']):>7}"
          + (f"   FAILED: {r['reason']}" if r["failed"] else ""))


def watchdog_latency(exp: dict, wire, n: int = 20) -> None:
    cfg = TrialConfig(duration_cycles=10_000, noise=0.1)
    lat = []
    for k in range(n):
        drv = RecordingDriver()
        g = guard(drv)
        threading.Timer(0.1 + 0.013 * k, drv.block.set).start()
        run_trial(drv, InlineNet(), exp, wire, 1, cfg, _NoPos(), g)
        drv.release.set()
        last = max(t for t, _, _ in drv.commands)
        lat.append(min(t for t in drv.safe_times if t > last) - (last + 0.01))
        g.watchdog.close()
    lat_ms = np.array(lat) * 1000
    print(f"2. watchdog, blocked driver ({n} stalls): safe pose {lat_ms.mean():.2f} ms mean, "
          f"{lat_ms.max():.2f} ms max after the missed tick (bar: 10 ms)")
    stop = []
    for k in range(5):
        drv, brain = RecordingDriver(), Brain()
        g = guard(drv, watchdog=False)
        def stop_it(b=brain, d=drv, k=k):  # once the trial ticks, at a varying phase
            while len(d.commands) < 20 + k:
                time.sleep(0.001)
            time.sleep(0.0023 * k)
            os.kill(b.pid, signal.SIGSTOP)
        threading.Thread(target=stop_it, daemon=True).start()
        r = run_trial(drv, brain, exp, wire, 1, cfg, _NoPos(), g)
        brain.kill()
        assert r["failed"] and "stalled" in r["reason"], r["reason"]
        last = max(t for t, _, _ in drv.commands)
        stop.append((min(t for t in drv.safe_times if t > last) - last) * 1000)
    print(f"   network process SIGSTOPped (5 times): safe pose {np.mean(stop):.2f} ms mean, "
          f"{np.max(stop):.2f} ms max after the last command (its first late answer holds "
          f"the targets one tick, the second is the stall: 25 ms by design)")


class _NoPos(PositionSource):
    def distance(self) -> float:
        return 0.0


def supervisor_latency(n: int = 5) -> None:
    """The whole endpoint process SIGSTOPped mid-trial (serial driver, emulator here):
    when the supervisor process's safe pose reached the controller."""
    import subprocess

    safe = list(Calibration().safe_pulses())
    lat = []
    for _ in range(n):
        with Emulator(inputs=lambda: {"VA": 0, "VB": 0, "A": 1, "B": 1}) as emu:
            p = subprocess.Popen([sys.executable, "-m", "tests.robot.trial_proc", emu.port],
                                 cwd=ROOT, stdout=subprocess.PIPE, text=True)
            p.stdout.readline()
            while len(emu.received) < 12 * 100:
                time.sleep(0.01)
            time.sleep(0.0037 * len(lat))
            os.kill(p.pid, signal.SIGSTOP)
            nrec = len(emu.received)
            t_end = time.monotonic() + 5
            while not emu.cancels and time.monotonic() < t_end:
                time.sleep(0.002)
            time.sleep(0.05)
            last = max(emu.received_at[:nrec])
            got = [emu.received_at[i] for i in range(nrec, len(emu.received) - 11, 12)
                   if [m.pulse for m in emu.received[i:i + 12]] == safe]
            lat.append((got[0] - (last + 0.01)) * 1000 if got else float("nan"))
            os.kill(p.pid, signal.SIGKILL)
            p.wait(5)
    print(f"   the whole endpoint SIGSTOPped ({n} times, serial + emulator): the supervisor "
          f"process's safe pose {np.nanmean(lat):.2f} ms mean, {np.nanmax(lat):.2f} ms max "
          f"after the missed tick")


def reality_gap(exp: dict, wire, seeds: list[int]) -> None:
    cfg = TrialConfig.from_evaluator(exp["evaluator"])
    print("3. reality gap: training model (lockstep) vs robot world (real time)")
    print(f"   {'seed':>5} {'train m':>8} {'gait':>9} {'robot m':>8} {'gait':>9} {'gap m':>7}")
    brain = Brain()
    try:
        for seed in seeds:
            d = SimSectDriver(world=TRAINING, realtime=False, seed=seed)
            a = run_trial(d, InlineNet(), exp, wire, seed, cfg, GroundTruth(d), guard(d, False),
                          realtime=False)
            b = robot_world_trial(exp, wire, seed, cfg, brain)
            print(f"   {seed:>5} {a['fitness']:>8.3f} {a.get('gait', '-'):>9} "
                  f"{b['fitness']:>8.3f} {b.get('gait', '-'):>9} "
                  f"{b['fitness'] - a['fitness']:>+7.3f}  {a['reason']}{b['reason']}")
    finally:
        brain.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--genome", default="experiments/champions/locomotion_select_seed1.genome")
    p.add_argument("--experiment", default="experiments/locomotion_stable.toml")
    p.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002, 1003])
    p.add_argument("--skip", nargs="*", default=[], choices=["timing", "watchdog", "gap"])
    p.add_argument("--realtime-priority", type=int, default=0,
                   help="run under SCHED_FIFO at this priority (as sgoce robot can)")
    a = p.parse_args()
    from sgoce_dist.robot.endpoint import SWITCH_INTERVAL_S

    sys.setswitchinterval(SWITCH_INTERVAL_S)  # as the endpoint does
    if a.realtime_priority:
        from sgoce_dist.robot.endpoint import realtime_priority

        print(realtime_priority(a.realtime_priority))
    wire = parse_genome((ROOT / a.genome).read_text()).to_wire()
    exp = robot_exp(a.experiment, 1000)
    print(f"genome {a.genome}, experiment {a.experiment}")
    if "timing" not in a.skip:
        timing(exp, wire, a.seeds)
    if "watchdog" not in a.skip:
        watchdog_latency(exp, wire)
        supervisor_latency()
    if "gap" not in a.skip:
        reality_gap(exp, wire, a.seeds)


if __name__ == "__main__":
    main()
