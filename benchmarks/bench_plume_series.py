"""Memory of a long NetCDF series (issue 16): 6.5 h of 1000 x 1000 float32 frames every 10 min, lazily.

    python benchmarks/bench_plume_series.py [--mission-minutes 10]

Writes the series (40 frames, 160 MB: the default steady plume with its wind veering 245 -> 305 deg
over 6.5 h) into a temporary folder, then, in a fresh Python process each (so the peak resident set
size is the reader's alone):

- ``queries``: what a 6.5 h mission asks of its truth: three point queries every second of field
  time (23,401 steps) and a whole frame every 15 min (the metrics); prints wall time, frames read
  and the peak RSS;
- ``mission``: a real ``nbtrack`` mission of ``--mission-minutes`` in the file (the paper's team,
  starting 1 h into the series so that it crosses frames); prints wall time and the peak RSS.

The peak RSS of a bare ``import nbtrack`` process is printed first as the baseline.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

HOURS, EVERY = 6.5, 600.0


def peak_mb() -> float:
    """Peak resident set size of this process, MB: ``VmHWM`` of /proc/self/status (Linux; unlike
    ru_maxrss it starts afresh at exec, so a child does not inherit its parent's peak)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def write(path: Path) -> float:
    from dataclasses import replace

    from nbtrack.plume import DEFAULT_GRID, DEFAULT_PLUME, FramedField
    from nbtrack.plume.dynamic import CallableFrames
    from nbtrack.plume import write_series

    times = np.arange(0.0, HOURS * 3600.0 + 1.0, EVERY)
    xx, yy = np.meshgrid(DEFAULT_GRID.x, DEFAULT_GRID.y)

    def frame(i: int) -> np.ndarray:
        veer = 245.0 + 60.0 * times[i] / times[-1]
        return replace(DEFAULT_PLUME, wind_direction=veer).concentration(xx, yy)

    t = time.perf_counter()
    write_series(FramedField(DEFAULT_GRID, times, CallableFrames(times.size, frame), "veering default plume"),
                 times, path, dtype="f4")
    return time.perf_counter() - t


def queries(path: str) -> None:
    from nbtrack.plume import read_field

    t0 = time.perf_counter()
    f = read_field(path)
    rng = np.random.default_rng(0)
    pts = rng.uniform(1000.0, 9000.0, (3, 2))
    total = 0.0
    for t in np.arange(0.0, HOURS * 3600.0 + 1.0, 1.0):
        total += float(np.sum(f.at(pts[:, 0], pts[:, 1], t)))
        if t % 900.0 == 0.0:
            total += f.frame(t).max
    print(f"queries: 6.5 h of 3 points/s + a frame every 15 min in {time.perf_counter() - t0:.1f} s; "
          f"{f.loads} frame reads of {len(f)}; peak RSS {peak_mb():.0f} MB (checksum {total:.6g})")


def mission(path: str, minutes: float) -> None:
    from nbtrack import scenario, sim

    scn = scenario.paper_scenario().replace(plume=path, duration=minutes * 60.0,
                                            plume_options={"start_time": 3600.0 - minutes * 30.0},
                                            output={"progress": False})
    t0 = time.perf_counter()
    res = sim.run(scn)
    print(f"mission: {minutes:g} min in the series across field time {scn.plume_options.start_time:g} s "
          f"in {time.perf_counter() - t0:.1f} s, {res.metrics['samples']} samples; peak RSS {peak_mb():.0f} MB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission-minutes", type=float, default=10.0)
    ap.add_argument("--part", choices=("queries", "mission", "baseline"), help=argparse.SUPPRESS)
    ap.add_argument("--path", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.part == "baseline":
        import nbtrack.sim  # noqa: F401

        print(f"baseline: import nbtrack.sim, peak RSS {peak_mb():.0f} MB")
        return
    if args.part == "queries":
        return queries(args.path)
    if args.part == "mission":
        return mission(args.path, args.mission_minutes)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "series.nc"
        wall = write(path)
        print(f"wrote {path.stat().st_size / 1e6:.0f} MB ({int(HOURS * 3600 / EVERY) + 1} frames of 1000 x 1000 "
              f"float32) in {wall:.1f} s")
        for part in ("baseline", "queries", "mission"):
            subprocess.run([sys.executable, __file__, "--part", part, "--path", str(path),
                            "--mission-minutes", str(args.mission_minutes)], check=True)


if __name__ == "__main__":
    main()
