"""How a run's champion changed: re-simulate the best genome after N results.

For each N given, the champion is the best non-failed result among the first N logged
results (earliest on ties), re-simulated with the run's logged experiment on fresh noise
seeds (default 1001-1003) and judged as `champion_report.py` does: distance, stable
fraction, falls, gait class. In ordered mode the first N results of a run do not depend
on its budget (checked bit for bit on a pipeline seed), so the champion after N results is
the champion a run with that many evaluations would have returned.

    .venv/bin/python experiments/walk_history.py runs/loop/s1/2-walk/run.mcap 200 1200 10200
"""

from __future__ import annotations

import argparse


def main() -> None:
    from sgoce_dist.coordinator.log import read_log
    from sgoce_dist.core.tree import Genome
    from sgoce_dist.sim import gait
    from sgoce_dist.sim.resim import resimulate, trace_of

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log")
    p.add_argument("results", type=int, nargs="+", help="numbers of results N")
    p.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002, 1003])
    a = p.parse_args()
    exp, genomes, best, at, n = None, {}, (float("-inf"), -1), {}, 0
    marks = set(a.results)
    for topic, m, _t in read_log(a.log):
        if topic == "/run" and exp is None:
            exp = m["experiment"]
        elif topic == "/request" and m.get("new"):
            genomes[m["eval_id"]] = m["genome"]
        elif topic in ("/result", "/failure"):
            n += 1
            if topic == "/result" and not m["failed"] and m["fitness"] > best[0]:
                best = (m["fitness"], m["eval_id"])
            if n in marks:
                at[n] = best
    for k in sorted(at):
        fitness, eid = at[k]
        genome = Genome.from_wire(genomes[eid])
        for s in a.seeds:
            tr = trace_of(resimulate(exp, genome, s, poses=False)["envs"][0])
            st, gc = gait.analyse(tr), gait.classify(tr)
            ph = " ".join(f"{leg} {'-' if v != v else f'{v:.2f}'}"
                          for leg, v in gc.phases.items())
            print(f"after {k:6d} results: eval {eid:6d} (fitness {fitness:.3f}) seed {s}: "
                  f"x {st.distance:.2f} m, stable {st.stable_fraction:.2f}, falls {st.falls}, "
                  f"{gc.label} ({ph})", flush=True)
    missing = sorted(marks - set(at))
    if missing:
        print(f"the log holds {n} results; not reached: {missing}")


if __name__ == "__main__":
    main()
