"""Issue 4 harness: tracking samplers from outside the plume, on chosen seeds, with contour coverage.

    python benchmarks/bench_tracking.py --samplers track --seeds 0-4 --hours 2 [--field F.nc] [--out DIR]

Per (level, sampler): seeds that reached the level, median first reach (s), whole-flight on-level
share (mean, sd, min), samples, contour coverage (share of the true contour within 50 m of a
sample) and ms per proposal. Flies the same single-vehicle harness as ``nbtrack ablate``
(:func:`nbtrack.sampling.harness.fly`) but takes arbitrary seeds (tuning 0-4, report 100-109).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from nbtrack import metrics
from nbtrack.plume import default_plume, read_field
from nbtrack.sampling import make_sampler
from nbtrack.sampling.harness import HarnessConfig, default_starts, fly, plot_tracks


def seed_range(text: str) -> list[int]:
    """``"0-4"`` -> [0..4]; ``"1,5"`` -> [1, 5]."""
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samplers", default="track")
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--levels", default="1e-7,1e-6,1e-5")
    ap.add_argument("--field", type=Path)
    ap.add_argument("--outside", type=float, nargs=2)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    field = read_field(args.field) if args.field else default_plume()
    levels = tuple(float(v) for v in args.levels.split(","))
    names = tuple(args.samplers.split(","))
    config = HarnessConfig(hours=args.hours, samplers=names, levels=levels)
    start = default_starts(field, args.outside, level=min(levels))["outside"]
    lv = field.log10()
    rows, flights = [], []
    print("| level | sampler | reached | first reach, median (s) | on-level mean ± sd (min) | samples | coverage mean (min) | ms/proposal |")
    print("|---|---|---|---|---|---|---|---|")
    for level in levels:
        contour = metrics.contour_points(lv, field.grid, math.log10(level), 10.0)
        for name in names:
            share, reach, cov, n, ms = [], [], [], [], []
            for seed in seed_range(args.seeds):
                t0 = time.perf_counter()
                f = fly(field, make_sampler(name, config.params), level, start, seed, config, "outside")
                ms.append(1e3 * (time.perf_counter() - t0) / max(f.proposals, 1))
                share.append(float(np.mean(f.on_level)) if f.on_level.size else float("nan"))
                reach.append(f.first_reach_s)
                cov.append(metrics.coverage(contour, f.sample_xy))
                n.append(f.sample_t.size)
                if seed == seed_range(args.seeds)[0]:
                    flights.append(f)
            r = np.array(reach)
            ok = np.isfinite(r)
            row = {"level": level, "sampler": name, "seeds": len(share), "reached": int(ok.sum()),
                   "first_reach_median_s": float(np.median(r[ok])) if ok.any() else float("nan"),
                   "on_level_mean": float(np.mean(share)), "on_level_sd": float(np.std(share)),
                   "on_level_min": float(np.min(share)), "samples": float(np.mean(n)),
                   "coverage_mean": float(np.mean(cov)), "coverage_min": float(np.min(cov)),
                   "ms_per_proposal": float(np.median(ms))}
            rows.append(row)
            print(f"| {level:g} | {name} | {row['reached']}/{row['seeds']} | {row['first_reach_median_s']:.0f} | "
                  f"{row['on_level_mean']:.3f} ± {row['on_level_sd']:.3f} ({row['on_level_min']:.3f}) | "
                  f"{row['samples']:.0f} | {row['coverage_mean']:.3f} ({row['coverage_min']:.3f}) | "
                  f"{row['ms_per_proposal']:.2f} |", flush=True)
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "summary.json").write_text(json.dumps(rows, indent=1))
        plot_tracks(flights, field, args.out / "tracks.png", levels)


if __name__ == "__main__":
    main()
