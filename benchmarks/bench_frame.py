"""Cost of the map in the plume's frame (issue 16, ``sampling.map_frame``), one process.

    python benchmarks/bench_frame.py [--hours 6.5] [--repeats 1] [--queries 2000]

1. Missions, alternating (``--repeats`` times each), ``--hours`` simulated hours: the paper's
   static mission (``nbtrack run``), then ``examples/veering_wind.toml`` (its q per level) in the
   ground frame, in the plume frame without and with the stability class (``frame_stability``). Prints each median of the run's own wall time (stepping, the in-run
   metrics and the results: ``metrics.json`` ``wall_s``) and its ratio to the static one (the
   issue's goal: a dynamic mission <= 2x the static one), and the peak RSS of the process.
2. The map alone: a map holding the samples of a 6.5 h veering mission (6000 samples on a ring
   about the source, the wind turning 60 deg over them), ``--queries`` cell-statistics queries of
   a 19 x 19 action area with the trackers' local-linear estimate, new samples arriving between
   queries as in a mission (one per query, the wind turning by 60 deg / 6000 per sample; with the
   stability, the class stepping from B to C at the 4000th sample): median time per query in each
   frame and the ratio.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
from nbtrack import scenario, sim  # noqa: E402
from nbtrack.config import Sampling  # noqa: E402
from nbtrack.grid import Grid  # noqa: E402
from nbtrack.mapping import Window  # noqa: E402
from nbtrack.mapping.frame import PlumeFrame  # noqa: E402
from nbtrack.sim.frame import briggs_spread  # noqa: E402
from nbtrack.mapping.gradient import LocalLinearEstimator  # noqa: E402
from nbtrack.sampling import new_map  # noqa: E402

from bench_plume_series import peak_mb  # noqa: E402  (this folder: the script's own)


def mission_wall(scn, out: Path) -> float:
    """The run's own wall time, s (``metrics.json`` ``wall_s``)."""
    sim.run(scn, out=out)
    return float(json.loads((out / "metrics.json").read_text())["wall_s"])


def missions(hours: float, repeats: int, tmp: Path) -> None:
    veer = scenario.load(ROOT / "examples" / "veering_wind.toml")
    sp = veer.sampling.model_dump()
    scns = {"static (paper)": scenario.paper_scenario(),
            "veering, ground frame": veer.replace(sampling={**sp, "map_frame": "ground", "frame_stability": False}),
            "veering, plume frame": veer.replace(sampling={**sp, "map_frame": "plume", "frame_stability": False}),
            "veering, plume+stab.": veer.replace(sampling={**sp, "map_frame": "plume", "frame_stability": True})}
    walls = {name: [] for name in scns}
    for r in range(repeats):
        for k, (name, scn) in enumerate(scns.items()):
            scn = scn.replace(duration=hours * 3600.0, output={**scn.output.model_dump(), "progress": False})
            walls[name].append(mission_wall(scn, tmp / f"run{r}_{k}"))
    ref = statistics.median(walls["static (paper)"])
    print(f"missions: {hours:g} h, median of {repeats} (run's own wall s); load {os.getloadavg()[0]:.1f}")
    for name, w in walls.items():
        med = statistics.median(w)
        print(f"  {name:22s} {med:7.1f} s ({min(w):.1f}..{max(w):.1f})  x{med / ref:.2f} of static")
    print(f"  peak RSS {peak_mb():.0f} MB")


def map_queries(queries: int) -> None:
    grid = Grid(0.0, 0.0, 10.0, 1000, 1000)
    source = (5000.0, 5000.0)
    est = LocalLinearEstimator(10.0, length_m=35.0)
    rng = np.random.default_rng(0)
    n0 = 6000
    ang = rng.uniform(0.0, 2 * math.pi, n0 + queries)
    r = rng.uniform(1500.0, 3000.0, n0 + queries)
    xs, ys = source[0] + r * np.cos(ang), source[1] + r * np.sin(ang)
    zs = rng.uniform(-8.0, -5.0, n0 + queries)
    winds = 215.0 + 60.0 * np.arange(n0 + queries) / (n0 + queries)
    out = {}
    classes = np.where(np.arange(n0 + queries) < 4000, 1.0, 2.0)  # B, then C
    for name, frame in (("ground", None), ("plume", PlumeFrame(source)),
                        ("plume+stability", PlumeFrame(source, True, briggs_spread, 10.0, 0.0, 7100.0))):
        m = new_map(Sampling(process_noise=1e-5), grid, 0, frame)
        for k in range(n0):
            m.record(float(k), float(xs[k]), float(ys[k]), float(zs[k]), (float(winds[k]), 4.0, classes[k]))
        times = []
        for q in range(queries):
            k = n0 + q
            m.record(float(k), float(xs[k]), float(ys[k]), float(zs[k]), (float(winds[k]), 4.0, classes[k]))
            win = Window.around(grid, float(xs[k]), float(ys[k]), 90.0)
            t = time.perf_counter()
            m.stats(win, est)
            times.append(time.perf_counter() - t)
        out[name] = statistics.median(times)
    print(f"map queries: {n0}-{n0 + queries} samples, 19 x 19 cells, local-linear; load {os.getloadavg()[0]:.1f}")
    for name, t in out.items():
        print(f"  {name:15s} frame: median {t * 1e3:.3f} ms per query  x{t / out['ground']:.2f} of ground")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=6.5)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--queries", type=int, default=2000)
    ap.add_argument("--skip-missions", action="store_true", help="only the map queries")
    args = ap.parse_args()
    map_queries(args.queries)
    if not args.skip_missions:
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            missions(args.hours, args.repeats, Path(tmp))


if __name__ == "__main__":
    main()
