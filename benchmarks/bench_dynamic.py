"""Cost of a plume that changes in time (issue 16): a dynamic mission against the static one, one process.

    python benchmarks/bench_dynamic.py [--minutes 10] [--repeats 3]

Flies the paper's team for ``--minutes`` simulated minutes, alternating (``--repeats`` times each):

- ``static``: the paper scenario on the embedded steady plume;
- ``puff``: the same team in the embedded puff model (``plume = "puff"``) with the wind veering
  245 -> 305 deg and strengthening 3 -> 5 m/s over 6.5 h (class B -> C at 3 h);
- ``series``: the same puff model written as a NetCDF series (a frame every 10 min over the
  mission, float32) and flown from the file.

Prints each median wall time (min..max), the ratio to the static median (goal: <= 2), and the
seconds each spent asking its truth (``at``/``frame``, timed through a proxy). The three missions fly
different paths (the team follows a different plume), and their wall time is mostly the MILP's, so
the field's own cost is also shown on one path: the static run's sample points and times replayed
against each field in time (one point query per sample, as the sim asks, plus the frames at the
start and the end), as ``static wall - static truth + replayed truth``. Then the time of one whole
puff frame ``frame(t)`` on the default 1000 x 1000 grid (median of 5), the peak RSS of the process,
and the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from nbtrack import scenario, sim  # noqa: E402
from nbtrack.plume import PuffField  # noqa: E402
from nbtrack.plume import write_series  # noqa: E402

from bench_plume_series import peak_mb  # noqa: E402  (this folder: the script's own)

VEER = {"wind": [{"t": 0.0, "direction": 245.0, "speed": 3.0, "stability": "B"},
                 {"t": 10800.0, "direction": 275.0, "speed": 4.0, "stability": "C"},
                 {"t": 23400.0, "direction": 305.0, "speed": 5.0, "stability": "C"}]}


class Timed:
    """A field whose ``at`` and ``frame`` calls are timed (everything else is the field's)."""

    def __init__(self, field):
        self._field, self.seconds = field, 0.0

    def __getattr__(self, name):
        return getattr(self._field, name)

    def _timed(self, fn, *args):
        t = time.perf_counter()
        try:
            return fn(*args)
        finally:
            self.seconds += time.perf_counter() - t

    def at(self, *args):
        return self._timed(self._field.at, *args)

    def frame(self, *args):
        return self._timed(self._field.frame, *args)


def wall(scn):
    field = Timed(sim.load_field(scn))
    t = time.perf_counter()
    res = sim.run(scn, field)
    return time.perf_counter() - t, field.seconds, res


def replay(samples, scn) -> float:
    """Seconds a fresh field of ``scn`` takes for the queries of a mission with these samples."""
    field = Timed(sim.load_field(scn))
    field.frame(0.0)
    for t, _, x, y, *_ in samples:
        field.at(x, y, t)
    field.frame(samples[-1][0] if samples else 0.0)
    return field.seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="simulated minutes per mission")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    base = scenario.paper_scenario().replace(duration=args.minutes * 60.0, output={"progress": False})
    puff = base.replace(plume="puff", puff=VEER)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "puff.nc"
        model = PuffField(puff.puff)
        write_series(model, np.arange(0.0, args.minutes * 60.0 + 600.0, 600.0), path, dtype="f4")
        scns = {"static": base, "puff": puff, "series": base.replace(plume=str(path))}
        runs = {name: [] for name in scns}
        asked = {name: [] for name in scns}
        for _ in range(args.repeats):
            for name, scn in scns.items():
                w, q, res = wall(scn)
                runs[name].append(w)
                asked[name].append(q)
                if name == "static":
                    samples = res.record.samples
        replayed = {name: replay(samples, scn) for name, scn in scns.items()}
    ref = statistics.median(runs["static"])
    print(f"{args.minutes:g} simulated minutes, paper team, median of {args.repeats} (min..max); "
          f"load {os.getloadavg()[0]:.1f}")
    for name, times in runs.items():
        med = statistics.median(times)
        print(f"  {name:7s} {med:6.1f} s ({min(times):.1f}..{max(times):.1f})  x{med / ref:.2f} of static; "
              f"truth queries {statistics.median(asked[name]):.2f} s")
    base_truth = statistics.median(asked["static"])
    print(f"  on the static run's path ({len(samples)} samples): truth replayed "
          + ", ".join(f"{n} {q:.2f} s" for n, q in replayed.items()))
    for name in ("puff", "series"):
        print(f"    {name}: {ref:.1f} - {base_truth:.2f} + {replayed[name]:.2f} s = "
              f"x{(ref - base_truth + replayed[name]) / ref:.2f} of static")
    frames = []
    for k in range(5):
        model = PuffField(puff.puff)  # a fresh model: no cached frame
        t = time.perf_counter()
        model.frame(1800.0 * (k + 1))
        frames.append(time.perf_counter() - t)
    print(f"  puff frame(t), 1000 x 1000: median {statistics.median(frames):.2f} s ({min(frames):.2f}..{max(frames):.2f}), "
          f"{len(model.puffs(9000.0))} puffs at t = 2.5 h")
    print(f"  peak RSS {peak_mb():.0f} MB")


if __name__ == "__main__":
    main()
