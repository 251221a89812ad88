"""The end of a run: writing the results folder (issue 19 item 3), in one process.

    python benchmarks/bench_results.py              # 1 h of the paper scenario, then write twice
    python benchmarks/bench_results.py --hours 0.25 --repeats 3
    python benchmarks/bench_results.py --baseline CHECKOUT --pairs 3   # fresh processes, alternating

Flies the default scenario for ``--hours`` with ``sim.run`` (nothing written), then times
:func:`nbtrack.sim.results.write_folder` ``--repeats`` times into fresh temporary folders in the
same process, under the run's BLAS thread limit (``sim.loop.blas_limited``). The first write pays the first imports (the NetCDF backend, matplotlib's
fonts); the later ones are warm. Each write is split into its parts by wrapping the functions
``write_folder`` calls (the CSV/JSON writers, the NetCDF, the contours, each figure, the
snapshots' reconstructions and truths); the rest is "other". Prints the load (``uptime``) before
and after, since the machine is shared.

With ``--baseline CHECKOUT`` it runs itself ``--pairs`` times in fresh processes on that checkout
(its ``src`` first on ``PYTHONPATH``) and on this one, alternating and swapping which goes first
in every other pair, so a drift in the machine's speed hits both alike. It prints each process's
writes and load, then per write (first, warm, ...) the medians and the ratio this / baseline of
the medians and the median of the per-pair ratios.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import sys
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


def _fresh(src: Path, hours: float, repeats: int) -> tuple[list[float], str, list[str]]:
    """The write times (s) of one fresh process running this benchmark on the package in ``src``,
    the load before it, and each write's three largest parts."""
    load = _load()
    cmd = [sys.executable, __file__, "--hours", f"{hours:g}", "--repeats", str(repeats)]
    out = subprocess.run(cmd, env={**os.environ, "PYTHONPATH": str(src)}, capture_output=True, text=True,
                         check=True).stdout
    lines = out.splitlines()
    line = next(ln for ln in lines if ln.startswith("write_folder s per write: "))
    starts = [i for i, ln in enumerate(lines) if ln.startswith("write_folder #")]
    parts = [", ".join(" ".join(ln.split()) for ln in lines[i + 1:i + 4]) for i in starts]
    return [float(v) for v in line.split(": ", 1)[1].split(", ")], load, parts


def paired(baseline: Path, hours: float, repeats: int, pairs: int) -> None:
    """Fresh processes on ``baseline`` and on this checkout, alternating (module docstring)."""
    here = Path(__file__).resolve().parents[1] / "src"
    versions = {"baseline": baseline / "src", "this": here}
    times: dict[str, list[list[float]]] = {"baseline": [], "this": []}
    for i in range(pairs):
        for name in ("baseline", "this") if i % 2 == 0 else ("this", "baseline"):
            writes, load, parts = _fresh(versions[name], hours, repeats)
            times[name].append(writes)
            print(f"pair {i + 1} {name:8s}: " + ", ".join(f"{t:.2f}" for t in writes) + f" s  [load {load}]",
                  flush=True)
            for w, largest in enumerate(parts):
                print(f"    write #{w + 1}, largest parts: {largest}")
    for w in range(repeats):
        base = [t[w] for t in times["baseline"]]
        this = [t[w] for t in times["this"]]
        label = "first write" if w == 0 else f"write #{w + 1} (warm)"
        print(f"{label}: median baseline {statistics.median(base):.2f} s, this {statistics.median(this):.2f} s; "
              f"this / baseline {statistics.median(this) / statistics.median(base):.3f} (medians), "
              f"{statistics.median(t / b for t, b in zip(this, base)):.3f} (median of pairs)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="mission length flown before writing (h)")
    ap.add_argument("--repeats", type=int, default=2, help="writes of the results folder in this process")
    ap.add_argument("--baseline", type=Path, help="another nbtrack checkout: fresh processes, alternating")
    ap.add_argument("--pairs", type=int, default=3, help="with --baseline: processes of each version")
    args = ap.parse_args(argv)
    if args.baseline is not None:
        paired(args.baseline, args.hours, args.repeats, args.pairs)
        return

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
        # as in a run (``sim.loop.blas_limited``; a checkout without it writes as it did)
        limited = getattr(sim.loop, "blas_limited", contextlib.nullcontext)
        with tempfile.TemporaryDirectory() as tmp, _timed(spent), limited():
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
