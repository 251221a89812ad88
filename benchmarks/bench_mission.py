"""Whole-mission benchmarks (issue 7): the paper scenario end to end, and team-size scaling.

    python benchmarks/bench_mission.py                  # full paper scenario (6.5 h) + team sizes
    python benchmarks/bench_mission.py --hours 1 --team-minutes 10 --formulation fast

Prints, for the paper scenario: wall time, real-time factor, the MPC's share of the wall time,
MPC solve-time percentiles (incl. p99), fallbacks, peak resident memory; and for teams of 3, 6,
12 and 24 vehicles (several per level, started on a lattice in the default start area) the wall
time per vehicle-step and its ratio to the 3-vehicle team, all measured in this one process.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from nbtrack import scenario, sim
from nbtrack.plume import PAPER_LEVELS, default_plume, start_positions


def with_control(scn: scenario.Scenario, **control) -> scenario.Scenario:
    return scn.replace(control={**scn.control.model_dump(), **control})


def team(n: int, base: scenario.Scenario) -> scenario.Scenario:
    """``n`` vehicles, levels assigned round-robin, on the default start lattice (100 m apart)."""
    starts = start_positions(n)
    vehicles = [{"start": tuple(p), "level": PAPER_LEVELS[i % 3]} for i, p in enumerate(starts)]
    return base.replace(vehicles=vehicles)


def mission(scn: scenario.Scenario, field) -> dict:
    t0 = time.perf_counter()
    res = sim.run(scn, field, progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    mpc_s = float(np.sum(res.record.solve_seconds))
    return {"wall_s": wall, "loop_s": m["wall_s"], "rtf": m["sim_s"] / wall, "mpc_share": mpc_s / m["wall_s"],
            "mpc": m["mpc"], "steps": m["steps"], "n": len(scn.vehicles), "metrics": m}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=6.5, help="simulated hours of the paper scenario")
    ap.add_argument("--team-minutes", type=float, default=20.0, help="simulated minutes per team size")
    ap.add_argument("--teams", default="3,6,12,24", help="team sizes")
    ap.add_argument("--seeds", default="1", help="comma-separated seeds of the team runs (one table row per size and seed)")
    ap.add_argument("--formulation", default="fast", choices=("paper", "fast"))
    ap.add_argument("--strategy", help="sampling strategy (default: the scenario's)")
    ap.add_argument("--plans", default="auto", help="control.plans of the team runs, or several comma-separated "
                    "(e.g. auto,off: each team flown both ways in this process, ratios printed; issue 17)")
    args = ap.parse_args()

    field = default_plume()
    base = with_control(scenario.paper_scenario(), formulation=args.formulation)
    base = base.replace(output={"progress": False})
    if args.strategy:
        base = base.replace(sampling={**base.sampling.model_dump(), "strategy": args.strategy})
    if args.hours > 0:
        r = mission(base.replace(duration=args.hours * 3600), field)
        mpc = r["mpc"]
        print(f"paper scenario, {args.hours:g} h simulated, formulation {args.formulation}")
        print(f"  wall {r['wall_s']:.1f} s (loop {r['loop_s']:.1f} s, the rest is evaluation), "
              f"real-time factor {r['rtf']:.0f}, MPC share of loop {r['mpc_share']:.0%}")
        print(f"  MPC per solve: median {mpc['median_ms']:.2f} ms, p95 {mpc['p95_ms']:.2f} ms, "
              f"p99 {mpc['p99_ms']:.2f} ms, max {mpc['max_ms']:.1f} ms; fallbacks {mpc['fallbacks']}/{mpc['solves']}")
        print(f"  peak resident memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
        for lv in r["metrics"]["levels"]:
            print(f"  level {lv['level']:.0e}: F1 {lv['f1']:.3f}, contour mean {lv['contour_mean_m']:.1f} m, "
                  f"coverage {lv['coverage']:.3f}, on-level {lv['on_level_share']:.3f}")
        m = r["metrics"]
        print(f"  connectivity {m['connectivity_share']:.3f}, within d_com {m['within_dcom_share']:.3f}, "
              f"min pair {m['min_pair_distance_m']:.1f} m (between steps "
              f"{m['min_pair_distance_between_steps_m']:.1f} m)")
    if args.team_minutes > 0:
        seeds = [int(x) for x in args.seeds.split(",")]
        print(f"team sizes, {args.team_minutes:g} min simulated each, formulation {args.formulation}, "
              f"seeds {args.seeds}; ratio: to the first size with the same seed")
        print(f"  {'vehicles':>8} {'seed':>4} {'wall s':>8} {'ms/vehicle-step':>16} {'ratio':>6} {'MPC p99 ms':>10}"
              f" {'fallbacks':>9} {'min pair m':>10} {'between steps m':>15}")
        ratios: dict[int, list[float]] = {}
        modes = args.plans.split(",")
        per_mode: dict[tuple[int, int, str], float] = {}
        for seed in seeds:
            ref = None
            for n in (int(s) for s in args.teams.split(",")):
                for mode in modes:
                    scn = team(n, with_control(base, plans=mode)).replace(duration=args.team_minutes * 60, seed=seed)
                    r = mission(scn, field)
                    per = r["loop_s"] / (r["steps"] * n) * 1e3
                    per_mode[(n, seed, mode)] = per
                    ref = per if ref is None else ref
                    if mode == modes[0]:
                        ratios.setdefault(n, []).append(per / ref)
                    m = r["metrics"]
                    print(f"  {n:>8} {seed:>4} {r['loop_s']:>8.1f} {per:>16.3f} {per / ref:>6.2f} "
                          f"{r['mpc']['p99_ms']:>10.2f} {r['mpc']['fallbacks']:>9} "
                          f"{m['min_pair_distance_m']:>10.1f} {m['min_pair_distance_between_steps_m']:>15.1f}"
                          + (f"  plans={mode}" if len(modes) > 1 else ""), flush=True)
        for mode in modes[1:]:
            print(f"  ms per vehicle-step, plans={modes[0]} / plans={mode}: " + "; ".join(
                f"{n} vehicles seed {sd}: {per_mode[(n, sd, modes[0])] / per_mode[(n, sd, mode)]:.2f}"
                for (n, sd, md) in per_mode if md == mode))
        if len(seeds) > 1:
            print("  ratio to the first size, per seed: " + "; ".join(
                f"{n}: " + " / ".join(f"{x:.2f}" for x in v) + f" (median {np.median(v):.2f})"
                for n, v in ratios.items()))


if __name__ == "__main__":
    main()
