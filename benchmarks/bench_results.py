"""The end of a run: writing the results folder (issue 19 item 3), in one process.

    python benchmarks/bench_results.py              # 1 h of the paper scenario, then write twice
    python benchmarks/bench_results.py --hours 0.25 --repeats 3

Flies the default scenario for ``--hours`` with ``sim.run`` (nothing written), then times
:func:`nbtrack.sim.results.write_folder` ``--repeats`` times into fresh temporary folders in the
same process. The first write pays the first imports (xarray, the NetCDF backend, matplotlib's
fonts); the later ones are warm. Each write is split into its parts by wrapping the functions
``write_folder`` calls (the CSV/JSON writers, the NetCDF, the contours, each figure, the
snapshots' reconstructions and truths); the rest is "other". Prints the load (``uptime``) before
and after, since the machine is shared.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from nbtrack import scenario, sim
from nbtrack.sim import recorder as rec_io
from nbtrack.sim import results


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


@contextlib.contextmanager
def _timed(spent: dict):
    """Wrap the parts ``write_folder`` calls so each adds its time to ``spent[name]``."""
    targets = [(rec_io, n) for n in ("write_metrics", "write_samples", "write_trajectories",
                                     "write_reconstruction", "write_metrics_over_time")]
    targets += [(results, n) for n in ("write_contours", "write_f1_over_time", "reconstruction_at", "truth_at")]
    targets += [(results.plots, n) for n in ("snapshot", "comparison", "f1_over_time", "timeseries")]
    saved = [(mod, name, getattr(mod, name)) for mod, name in targets]

    def wrap(name, fn):
        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter() - t0
        return timed

    for mod, name, fn in saved:
        label = f"plot.{name}" if mod is results.plots else name
        setattr(mod, name, wrap(label, fn))
    try:
        yield
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="mission length flown before writing (h)")
    ap.add_argument("--repeats", type=int, default=2, help="writes of the results folder in this process")
    args = ap.parse_args(argv)

    paper = scenario.paper_scenario()
    scn = paper.replace(duration=args.hours * 3600.0)  # as ``nbtrack run --hours``
    print(f"load before: {_load()}")
    t0 = time.perf_counter()
    result = sim.run(scn, progress=False)
    print(f"flown {args.hours:g} h ({result.metrics['steps']} steps, {result.metrics['samples']} samples) in "
          f"{time.perf_counter() - t0:.1f} s")
    totals = []
    for i in range(args.repeats):
        spent = defaultdict(float)
        with tempfile.TemporaryDirectory() as tmp, _timed(spent):
            t0 = time.perf_counter()
            results.write_folder(Path(tmp) / "run", result)
            total = time.perf_counter() - t0
        totals.append(total)
        parts = sorted(spent.items(), key=lambda kv: -kv[1])
        other = total - sum(spent.values())
        print(f"write_folder #{i + 1}: {total:.2f} s  (load {_load()})")
        for name, s in parts + [("other", other)]:
            print(f"    {name:28s} {s:6.2f} s")
    print(f"load after: {_load()}")
    print("write_folder s per write: " + ", ".join(f"{t:.2f}" for t in totals))


if __name__ == "__main__":
    main()
