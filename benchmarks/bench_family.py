"""Issue 20: a level follower on the plume family -- one vehicle per level, from the faint tail.

    python benchmarks/bench_family.py --seeds 0-49                       # tuning seeds (the default)
    python benchmarks/bench_family.py --seeds 1500-1599 --final --coverage-hours 6.5 --out DIR

Each plume is ``nbtrack.plume.family(seed)``; each level is flown by one vehicle with the
``nbtrack ablate`` harness (:func:`nbtrack.sim.harness.fly`: the mission's vehicle step, a
straight-line pilot) from the family's start (in the plume's faint tail, 2-4 decades below
1e-7, 1-2.5 km from the 1e-5 region), with the harness's seeding (flight seed = plume seed). Per level it prints the share of
plumes meeting the goal (whole-flight on-level share >= 0.90 over ``--hours``), the median and
worst on-level share, the on-level share after the first reach, the first-reach time (and in
runs.csv the path flown to it, ``path_to_reach_m``, beside ``start_distance_m``), the share
of plumes where the level was reached, and the contour coverage (share of the true contour within
50 m of a sample) after ``--hours`` and, with ``--coverage-hours``, after that longer flight.
The 2 h figures of a longer flight are its first 2 h (the flight does not know its length),
so one flight per plume and level gives both. Per class of plume, the share meeting the goal.

Protocol: seeds 0-49 are for tuning; the held-out seeds 1500-1599 are refused unless
``--final`` (evaluated once per change of the default, never looked at while tuning). Spent
held-out seeds count as tuning cases now (allowed without ``--final``): 1000-1099, the first
family's (whose start was fixed at (500, 500) m), and 1100-1199, this family's first held-out
set (evaluated once, then looked at and used to design the area search; docs/tracking.md), and
1200-1299, 1300-1399 and 1400-1499, the second to fourth held-out sets (evaluated once each: with
the area search and the climb's plateau and revisit rules, with the climb's step limit, with that
limit on slopes of 0.008 decade/m and more only; looked at).
``--workers`` processes (default 2) fly the plumes; results are ordered by seed, so a run is a
function of its arguments. ``--out`` writes runs.csv, summary.json and the worst five plumes'
tracks as pictures (worst = lowest on-level share of any level).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from nbtrack import metrics
from nbtrack.errors import InputError
from nbtrack.levels import ON_LEVEL_DECADES
from nbtrack.plume import family
from nbtrack.plume.family import CLASSES, LEVELS
from nbtrack.sampling import make_sampler
from nbtrack.sampling.track import CLIMB_APPROACH_M, CLIMB_STEP_BANDS, CLIMB_STEP_MIN_SLOPE, Climb, make_track
from nbtrack.sim.harness import HarnessConfig, fly

TUNING = range(0, 50)
#: Spent held-out seeds (evaluated once, then looked at): tuning cases now. 1000-1099 the first
#: family's, 1100-1499 the current family's first four held-out sets.
SPENT = range(1000, 1500)
HELD_OUT = range(1500, 1600)
#: The goal per plume and level: whole-flight on-level share.
GOAL = 0.90


def seed_list(text: str) -> list[int]:
    """``"0-49"`` -> 0..49; ``"1,5"`` -> [1, 5]; ranges and lists combine: ``"0-3,7"``."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def check_protocol(seeds: list[int], final: bool) -> None:
    """Tuning seeds (0-49, or the spent 1000-1399), or held-out seeds with ``final`` (InputError otherwise)."""
    bad = [s for s in seeds if s not in TUNING and s not in SPENT and s not in HELD_OUT]
    if bad:
        raise InputError("--seeds", bad[:5], f"tuning seeds {TUNING.start}-{TUNING.stop - 1} (or "
                         f"{SPENT.start}-{SPENT.stop - 1}) or held-out {HELD_OUT.start}-{HELD_OUT.stop - 1}")
    held = [s for s in seeds if s in HELD_OUT]
    if held and not final:
        raise InputError("--seeds", held[:5], f"tuning seeds {TUNING.start}-{TUNING.stop - 1} (held-out seeds "
                         f"{HELD_OUT.start}-{HELD_OUT.stop - 1} need --final)")


def make(sampler: str, params, climb: dict | None):
    """The sampler ``sampler``, or with ``climb`` settings ``track-climb`` with that :class:`Climb`
    (an ablation; the keys ``approach_m``, ``step_bands`` and ``step_min_slope`` set make_track's
    instead; inf, inf, 0: off)."""
    if climb is None:
        return make_sampler(sampler, params)
    climb = dict(climb)
    approach_m = climb.pop("approach_m", CLIMB_APPROACH_M)
    step_bands = climb.pop("step_bands", CLIMB_STEP_BANDS)
    step_min_slope = climb.pop("step_min_slope", CLIMB_STEP_MIN_SLOPE)
    return make_track(params, name=sampler, climb=Climb(**climb), approach_m=approach_m, step_bands=step_bands,
                      step_min_slope=step_min_slope)


def fly_plume(seed: int, sampler: str, hours: float, long_hours: float, levels, climb=None) -> list[dict]:
    """Every level of family plume ``seed``, one flight each of ``long_hours``: its records."""
    member = family(seed)
    fld, start = member.field, tuple(member.record["start"])
    config = HarnessConfig(hours=long_hours, samplers=("track",), levels=tuple(levels))  # flown: make()
    lv = fld.log10()
    out = []
    distance = {d["level"]: d["start_distance_m"] for d in member.record["levels"]}
    for level in levels:
        t0 = time.perf_counter()
        f = fly(fld, make(sampler, config.sampling, climb), level, start, seed, config, "tail")
        wall = time.perf_counter() - t0
        contour = metrics.contour_points(lv, fld.grid, math.log10(level), 10.0)
        short = f.sample_t <= hours * 3600.0
        on = f.on_level
        hit = np.flatnonzero(on & short)
        after = on[hit[0]:][short[hit[0]:]] if hit.size else np.empty(0, bool)
        out.append({"seed": seed, "class": member.klass, "level": level, "sampler": sampler,
                    "on_level": float(on[short].mean()) if short.any() else 0.0,
                    "on_level_after_reach": float(after.mean()) if after.size else float("nan"),
                    "first_reach_s": float(f.sample_t[hit[0]]) if hit.size else float("nan"),
                    "coverage": metrics.coverage(contour, f.sample_xy[short]),
                    "coverage_long": metrics.coverage(contour, f.sample_xy) if long_hours > hours else float("nan"),
                    "samples": int(short.sum()), "start_distance_m": distance.get(level, float("nan")),
                    "path_to_reach_m": path_to(start, f.sample_xy, hit[0]) if hit.size else float("nan"),
                    "wall_s": wall,
                    "track": f.track[: int(round(hours * 3600.0 / config.control.sample_time)) + 1],
                    "sample_xy": f.sample_xy[short], "sample_true_log10": f.sample_true_log10[short]})
    return out


def path_to(start, sample_xy: np.ndarray, k: int) -> float:
    """Length of the sampled path from ``start`` to sample ``k`` (straight between samples), m."""
    pts = np.vstack((np.asarray(start, float)[None, :], sample_xy[: k + 1]))
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def summary(rows: list[dict], levels, long_hours: float) -> list[dict]:
    """One row per level (and one for "all levels"): the issue's figures."""
    out = []
    for level in levels:
        r = [x for x in rows if x["level"] == level]
        on = np.array([x["on_level"] for x in r])
        after = np.array([x["on_level_after_reach"] for x in r])
        reach = np.array([x["first_reach_s"] for x in r])
        cov = np.array([x["coverage"] for x in r])
        cov_long = np.array([x["coverage_long"] for x in r if math.isfinite(x["coverage_long"])])
        long_hours = long_hours if cov_long.size else 0.0
        ok = np.isfinite(reach)
        ratio = np.array([x["path_to_reach_m"] / x["start_distance_m"] for x in r
                          if math.isfinite(x["path_to_reach_m"]) and x["start_distance_m"] > 0])
        out.append({"path_ratio_median": float(np.median(ratio)) if ratio.size else float("nan"),"level": level, "plumes": len(r), "goal_share": float(np.mean(on >= GOAL)),
                    "on_level_median": float(np.median(on)), "on_level_worst": float(on.min()),
                    "after_reach_median": float(np.nanmedian(after)) if ok.any() else float("nan"),
                    "after_reach_worst": float(np.nanmin(after)) if ok.any() else float("nan"),
                    "first_reach_median_s": float(np.median(reach[ok])) if ok.any() else float("nan"),
                    "first_reach_worst_s": float(reach[ok].max()) if ok.any() else float("nan"),
                    "reached_share": float(ok.mean()),
                    "coverage_median": float(np.median(cov)), "coverage_min": float(cov.min()),
                    "coverage_long_median": float(np.median(cov_long)) if long_hours else float("nan"),
                    "coverage_long_share_95": float(np.mean(cov_long >= 0.95)) if long_hours else float("nan"),
                    "coverage_long_min": float(cov_long.min()) if long_hours else float("nan"),
                    "coverage_long_plumes": int(cov_long.size)})
    return out


def per_plume(rows: list[dict]) -> dict[int, dict]:
    """Per plume seed: its class and its worst on-level share over the levels."""
    out: dict[int, dict] = {}
    for x in rows:
        p = out.setdefault(x["seed"], {"class": x["class"], "worst": 1.0, "all_reached": True})
        p["worst"] = min(p["worst"], x["on_level"])
        p["all_reached"] &= bool(np.isfinite(x["first_reach_s"]))
    return out


def print_tables(rows: list[dict], table: list[dict], hours: float, long_hours: float) -> None:
    print(f"| level | plumes | on-level >= {GOAL:.2f} | on-level median (worst) | after first reach median (worst) "
          f"| first reach median (worst) s | path to it / start distance, median | reached | coverage {hours:g} h median (min) | coverage "
          f"{long_hours:g} h median (min), share >= 0.95 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for t in table:
        print(f"| {t['level']:g} | {t['plumes']} | {t['goal_share']:.2f} | {t['on_level_median']:.3f} "
              f"({t['on_level_worst']:.3f}) | {t['after_reach_median']:.3f} ({t['after_reach_worst']:.3f}) | "
              f"{t['first_reach_median_s']:.0f} ({t['first_reach_worst_s']:.0f}) | {t['path_ratio_median']:.1f} | "
              f"{t['reached_share']:.2f} | "
              f"{t['coverage_median']:.3f} ({t['coverage_min']:.3f}) | "
              + (f"{t['coverage_long_median']:.3f} ({t['coverage_long_min']:.3f}), {t['coverage_long_share_95']:.2f}"
                 f" of {t['coverage_long_plumes']} |"
                 if long_hours else "— |"))
    plumes = per_plume(rows)
    every = np.mean([p["worst"] >= GOAL for p in plumes.values()])
    reached = np.mean([p["all_reached"] for p in plumes.values()])
    print(f"\nplumes with every level on-level >= {GOAL:.2f}: {every:.2f}; every level reached: {reached:.2f}")
    print("\n| class | plumes | every level >= 0.90 | " + " | ".join(f"{lv:g} >= 0.90 (median)" for lv in LEVELS) + " |")
    print("|---|---|---|" + "---|" * len(LEVELS))
    for k in CLASSES:
        seeds = [s for s, p in plumes.items() if p["class"] == k]
        if not seeds:
            continue
        cells = []
        for lv in LEVELS:
            on = np.array([x["on_level"] for x in rows if x["class"] == k and x["level"] == lv])
            cells.append(f"{np.mean(on >= GOAL):.2f} ({np.median(on):.3f})" if on.size else "—")
        print(f"| {k} | {len(seeds)} | {np.mean([plumes[s]['worst'] >= GOAL for s in seeds]):.2f} | "
              + " | ".join(cells) + " |")
    worst = sorted(plumes, key=lambda s: (plumes[s]["worst"], s))[:5]
    print("\nworst five plumes (seed class worst-on-level): "
          + ", ".join(f"{s} {plumes[s]['class']} {plumes[s]['worst']:.3f}" for s in worst))


def write_out(out: Path, rows: list[dict], table: list[dict], levels) -> None:
    """runs.csv, summary.json and worst-<rank>-seed<S>.png (the worst five plumes' 2 h tracks)."""
    from types import SimpleNamespace

    from nbtrack.plots import tracks as plot_tracks

    out.mkdir(parents=True, exist_ok=True)
    keys = [k for k in rows[0] if k not in ("track", "sample_xy", "sample_true_log10")]
    with open(out / "runs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    (out / "summary.json").write_text(json.dumps(table, indent=1))
    plumes = per_plume(rows)
    for rank, s in enumerate(sorted(plumes, key=lambda s: (plumes[s]["worst"], s))[:5], 1):
        flights = [SimpleNamespace(sampler=f"{x['class']} seed {s}", level=x["level"], seed=s, start="tail", track=x["track"],
                                   sample_xy=x["sample_xy"], sample_true_log10=x["sample_true_log10"],
                                   on_level=np.abs(x["sample_true_log10"] - math.log10(x["level"])) <= ON_LEVEL_DECADES)
                   for x in rows if x["seed"] == s]
        plot_tracks(flights, family(s).field, out / f"worst-{rank}-seed{s}.png", levels)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-49")
    ap.add_argument("--final", action="store_true", help="allow the held-out seeds 1500-1599")
    ap.add_argument("--sampler", default="track")
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--coverage-hours", type=float, default=0.0, help="also the coverage after this long (6.5)")
    ap.add_argument("--coverage-seeds", help="fly --coverage-hours only on these seeds (default: all)")
    ap.add_argument("--climb", help="fly track-climb with Climb(KEY=VALUE,...) instead of --sampler (ablations; approach_m=inf: "
                    "without make_track's approach_m; step_bands=inf: without its step limit; step_min_slope=0: the limit "
                    "on moderate slopes too, as before issue 20's fourth round), "
                    "e.g. momentum=0, step_m=240, first_here=0 or revisit_m=0")
    ap.add_argument("--levels", default=",".join(f"{lv:g}" for lv in LEVELS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    seeds = seed_list(args.seeds)
    check_protocol(seeds, args.final)
    levels = tuple(float(v) for v in args.levels.split(","))
    long_hours = max(args.hours, args.coverage_hours)
    climb = None
    if args.climb is not None:
        kinds = {"memory": int, "first_here": lambda v: v.lower() in ("1", "true", "yes")}
        climb = {k: kinds.get(k, float)(v) for k, v in (kv.split("=") for kv in args.climb.split(",") if kv)}
        args.sampler = f"track+climb({args.climb})"
    t0 = time.perf_counter()
    longer = set(seed_list(args.coverage_seeds)) if args.coverage_seeds else set(seeds)
    flown = [long_hours if s in longer else args.hours for s in seeds]
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        parts = pool.map(fly_plume, seeds, [args.sampler] * len(seeds), [args.hours] * len(seeds),
                         flown, [levels] * len(seeds), [climb] * len(seeds))
        rows = [r for part in parts for r in part]
    wall = time.perf_counter() - t0
    table = summary(rows, levels, args.coverage_hours)
    print(f"# {args.sampler} on family seeds {args.seeds} ({len(seeds)} plumes), {args.hours:g} h"
          f"{f' (+ coverage at {long_hours:g} h on seeds {args.coverage_seeds or args.seeds})' if args.coverage_hours else ''}; "
          f"{args.workers} workers, "
          f"wall {wall:.0f} s, load {os.getloadavg()[0]:.1f}\n")
    print_tables(rows, table, args.hours, args.coverage_hours)
    if args.out:
        write_out(args.out, rows, table, levels)
        print(f"\nwrote {args.out}/runs.csv, summary.json, worst-*.png")


if __name__ == "__main__":
    main()
