"""Issue 4 harness: tracking samplers from outside the plume, on chosen seeds, with contour coverage.

    python benchmarks/bench_tracking.py --samplers track --seeds 0-4 --hours 2 [--field F.nc] [--out DIR]

Per (level, sampler): seeds that reached the level, median first reach (s), whole-flight on-level
share (mean, sd, min), samples, contour coverage (share of the true contour within 50 m of a
sample) and ms per proposal. Flies the same single-vehicle harness as ``nbtrack ablate``
(:func:`nbtrack.sim.harness.fly`) but takes arbitrary seeds (tuning 0-4, report 100-109).
``--second-plume`` flies in :data:`SECOND_PLUME`; ``python benchmarks/bench_tracking.py --write-second F.nc``
writes it as NetCDF for ``nbtrack ablate --field F.nc``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from nbtrack import metrics
from nbtrack.plume import GaussianPlume, default_plume, read_field
from nbtrack.sampling import make_sampler
from nbtrack.plots import tracks as plot_tracks
from nbtrack.sim.harness import HarnessConfig, default_starts, fly, fly_team


#: The second plume shape (not tuned on): class C instead of B, another source, wind and turn.
SECOND_PLUME = GaussianPlume(source_x=2500.0, source_y=1500.0, strength=0.25, wind_speed=4.0,
                             wind_direction=200.0, turn_rate=-4.0, stability="C")


#: A third shape, looked at once, after all tuning (class A, source and wind elsewhere; the start
#: (500, 500) m sees its faint tail, 1.2e-10 kg m-3, 4 km from the 1e-7 contour).
THIRD_PLUME = GaussianPlume(source_x=7500.0, source_y=1500.0, strength=1.0, wind_speed=3.0,
                            wind_direction=135.0, turn_rate=5.0, stability="A")


def seed_range(text: str) -> list[int]:
    """``"0-4"`` -> [0..4]; ``"1,5"`` -> [1, 5]."""
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def team_table(field, names, level: float, start, n: int, seeds, config: HarnessConfig) -> None:
    """Coverage of ``level``'s contour by a team of ``n`` sharing vs not sharing (one vehicle's figure too)."""
    contour = metrics.contour_points(field.log10(), field.grid, math.log10(level), 10.0)
    print(f"| sampler | team | shared | coverage of {level:g} mean (min) | on-level mean "
          "| nearest teammate, median m | time with a teammate < 100 m |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        for share in (True, False):
            cov, onl, near = [], [], []
            for seed in seeds:
                starts = [(start[0] + 100.0 * v, start[1]) for v in range(n)]  # 100 m apart along x
                flight = fly_team(field, name, level, starts, seed, config, share)
                xy = flight.sample_xy
                near.append(flight.nearest_m)
                allxy = np.concatenate(xy)
                cov.append(metrics.coverage(contour, allxy))
                true = np.log10(np.maximum(field.at(allxy[:, 0], allxy[:, 1]), 1e-12))
                onl.append(metrics.on_level_share(true, level))
            near = np.concatenate(near)
            print(f"| {name} | {n} | {share} | {np.mean(cov):.3f} ({np.min(cov):.3f}) | {np.mean(onl):.3f} "
                  f"| {np.median(near):.0f} | {np.mean(near < 100.0):.3f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samplers", default="track")
    ap.add_argument("--seeds", default="0-4")
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--levels", default="1e-7,1e-6,1e-5")
    ap.add_argument("--field", type=Path)
    ap.add_argument("--second-plume", action="store_true", help="fly in SECOND_PLUME instead of the default")
    ap.add_argument("--third-plume", action="store_true", help="fly in THIRD_PLUME instead of the default")
    ap.add_argument("--outside", type=float, nargs=2)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--write-second", type=Path, help="write SECOND_PLUME to this NetCDF file and exit")
    ap.add_argument("--team", type=int, default=0, help="fly teams of this size on the first level instead")
    args = ap.parse_args()
    if args.write_second:
        from nbtrack.plume import write_field

        write_field(SECOND_PLUME.field(), args.write_second)
        return
    if args.field:
        field = read_field(args.field)
    elif args.second_plume or args.third_plume:
        field = (SECOND_PLUME if args.second_plume else THIRD_PLUME).field()
    else:
        field = default_plume()
    levels = tuple(float(v) for v in args.levels.split(","))
    names = tuple(args.samplers.split(","))
    config = HarnessConfig(hours=args.hours, samplers=names, levels=levels)
    start = default_starts(field, args.outside, level=min(levels))["outside"]
    if args.team:
        team_table(field, names, levels[0], start, args.team, seed_range(args.seeds), config)
        return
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
                f = fly(field, make_sampler(name, config.sampling), level, start, seed, config, "outside")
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
