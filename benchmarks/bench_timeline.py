"""Cost of the metrics over time (issue 16): one evaluation of the map at t against the truth at t.

    python benchmarks/bench_timeline.py --hours 1

Flies the paper scenario for ``--hours`` (static field), then times in this one process, at the
end of it, (a) what the results folder computed before issue 16 per evaluation time (one
reconstruction, F1 per level: ``f1_over_time.csv``) and (b) one row set of
``metrics_over_time.csv`` (:meth:`nbtrack.sim.timeline.Timeline.rows`: the same reconstruction,
F1, IoU, contour distances, recent coverage, lag, areas, patches); prints the medians of
``--repeat`` repetitions, their ratio, the mission's wall time and the share of a 6.5 h mission's
wall time the 26 evaluations at the default 900 s interval cost beyond (a) (which the results
folder no longer computes separately: the rows give f1_over_time.csv).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from nbtrack import metrics, scenario, sim
from nbtrack.sim.timeline import Timeline


def f1_only(tl: Timeline, rec, t: float, truth: np.ndarray) -> None:
    """The pre-issue-16 evaluation: reconstruct, F1 per level (the truth computed once per run)."""
    scn, fld = tl.scenario, tl.field
    r = tl.reconstruction(tl.samples(rec), t, fld.grid)
    for lv in scn.levels:
        ll = np.log10(lv)
        metrics.set_scores(r >= ll, truth >= ll)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    scn = scenario.paper_scenario().replace(duration=args.hours * 3600, output={"progress": False})
    t0 = time.perf_counter()
    res = sim.run(scn)
    wall = time.perf_counter() - t0
    tl, t = Timeline(res.scenario, res.field), res.metrics["sim_s"]
    tl.rows(res.record, t)  # warm the true contours (computed once per static field)
    truth = res.field.log10(res.scenario.sampling.floor)
    old, new = [], []
    for _ in range(args.repeat):
        a = time.perf_counter()
        f1_only(tl, res.record, t, truth)
        b = time.perf_counter()
        tl.rows(res.record, t)
        old.append(b - a)
        new.append(time.perf_counter() - b)
    o, n = float(np.median(old)), float(np.median(new))
    print(f"load {os.getloadavg()[0]:.1f}; mission {args.hours:g} h: {wall:.1f} s wall, {len(res.record.samples)} samples")
    print(f"per evaluation: F1 only {o * 1e3:.0f} ms, metrics_over_time rows {n * 1e3:.0f} ms, ratio {n / o:.2f}")
    print(f"26 evaluations (6.5 h at 900 s) beyond F1 only: {26 * (n - o):.1f} s")


if __name__ == "__main__":
    main()
