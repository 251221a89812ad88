"""A mission with BLAS limited to one thread (the default, ``nbtrack.sim.loop.BLAS_THREADS``)
against BLAS's own thread count, in one process (issue 19: the step outside the controller, the
end of a run, campaigns).

    python benchmarks/bench_blas_threads.py                       # 1 h of the paper scenario, 2 pairs
    python benchmarks/bench_blas_threads.py --hours 6.5 --pairs 1
    python benchmarks/bench_blas_threads.py --busy 1              # one other process keeps a core busy

Each pair flies the default scenario into a temporary results folder twice, once per setting,
alternating which goes first, and times the whole run (loop, in-run metrics, results folder),
the mission loop (``wall_s``), the in-run metrics (:meth:`nbtrack.sim.timeline.Timeline.rows`)
and the results folder (:func:`nbtrack.sim.results.write_folder`). ``--busy N`` starts N
processes that spin on a core each for the whole benchmark, as a sweep's other worker or another
user's job does on a shared machine. Checks that both settings write the same ``samples.csv``,
``trajectories.csv``, ``metrics_over_time.csv`` and ``metrics.json`` (but its wall times).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import threadpoolctl

from nbtrack import scenario, sim
from nbtrack.sim import loop, results, timeline

SETTINGS = {"BLAS threads = 1": 1, "BLAS default": None}
SAME_FILES = ("samples.csv", "trajectories.csv", "metrics_over_time.csv")


def _spin() -> None:
    while True:
        pass


class Clock:
    """Sums the wall time of calls to named functions (patched on their module or class)."""

    def __init__(self):
        self.spent: dict[str, float] = {}

    def wrap(self, owner, name: str, key: str) -> None:
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.spent[key] = self.spent.get(key, 0.0) + time.perf_counter() - t0

        setattr(owner, name, timed)


def fly(hours: float, threads: int | None, out: Path, clock: Clock) -> dict:
    """One run of the paper scenario into ``out`` with ``BLAS_THREADS = threads``; its times (s)."""
    loop.BLAS_THREADS = threads
    clock.spent.clear()
    scn = scenario.paper_scenario().replace(duration=hours * 3600, output={"progress": False})
    t0 = time.perf_counter()
    res = sim.run(scn, out=out, progress=False)
    total = time.perf_counter() - t0
    return {"run": total, "loop": float(res.metrics["wall_s"]), "in-run metrics": clock.spent.get("timeline", 0.0),
            "results folder": clock.spent.get("write", 0.0)}


def outputs(folder: Path) -> dict:
    """The files both settings must write alike (metrics.json without its wall-time fields)."""
    got = {name: (folder / name).read_bytes() for name in SAME_FILES}
    m = json.loads((folder / "metrics.json").read_text())
    got["metrics.json"] = json.dumps({k: v for k, v in m.items() if k not in ("wall_s", "realtime_factor", "mpc")},
                                     sort_keys=True)
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours of the paper scenario")
    ap.add_argument("--pairs", type=int, default=2, help="runs per setting (alternating which goes first)")
    ap.add_argument("--busy", type=int, default=0, help="processes spinning on a core meanwhile")
    args = ap.parse_args()
    clock = Clock()
    clock.wrap(timeline.Timeline, "rows", "timeline")
    clock.wrap(loop, "write_folder", "write")
    spinners = [mp.Process(target=_spin, daemon=True) for _ in range(args.busy)]
    for p in spinners:
        p.start()
    blas = [(i["internal_api"], i["num_threads"]) for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]
    print(f"paper scenario {args.hours:g} h, {args.pairs} pairs, {args.busy} busy processes, "
          f"{os.cpu_count()} cores, BLAS libraries (threads by default): {blas}; load before {os.getloadavg()[0]:.2f}")
    times = {name: [] for name in SETTINGS}
    files = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(args.pairs):
                order = list(SETTINGS) if i % 2 == 0 else list(SETTINGS)[::-1]
                for name in order:
                    out = Path(tmp) / f"{i}-{SETTINGS[name]}"
                    times[name].append(fly(args.hours, SETTINGS[name], out, clock))
                    files.setdefault(name, outputs(out))
                    print(f"  pair {i + 1} {name:16}: " + ", ".join(f"{k} {v:.2f} s" for k, v in times[name][-1].items())
                          + f" (load {os.getloadavg()[0]:.2f})", flush=True)
    finally:
        for p in spinners:
            p.terminate()
        loop.BLAS_THREADS = 1
    one, default = (times[n] for n in SETTINGS)
    print("medians (threads = 1 / default, ratio):")
    for key in one[0]:
        a, b = np.median([t[key] for t in one]), np.median([t[key] for t in default])
        print(f"  {key:15}: {a:7.2f} / {b:7.2f} s  ({a / b:.2f}x)")
    a, b = (files[n] for n in SETTINGS)
    differ = [k for k in a if a[k] != b[k]]
    print("outputs: " + ("identical (" + ", ".join(a) + ")" if not differ else "DIFFER: " + ", ".join(differ)))


if __name__ == "__main__":
    main()
