"""Stress scenarios of issue 17 over seeds: is the team collision-free and connected by construction?

    python benchmarks/bench_stress.py --seeds 1-10 --minutes 30            # every examples/stress_*.toml
    python benchmarks/bench_stress.py --scenarios stress_lattice24 --seeds 1,2 --minutes 5 --json out.json
    python benchmarks/bench_stress.py --summarise out.json more.json        # the per-scenario table

Each run writes its results folder (a temporary one unless ``--keep DIR``) and reads
``trajectories.csv`` back: the closest pair **between steps** is recomputed from the recorded states
and inputs at 21 instants per step (the double integrator, :func:`nbtrack.plant.positions_during`),
over the vehicles alive at that step. Printed per run: that distance (and at the steps), the share of
steps whose communication graph is connected (``metrics.json``), time-limit hits, fallbacks (and their
share of the vehicle-steps), the share of vehicle-steps at rest (held by others), ms of wall time per vehicle-step, and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from nbtrack import scenario, sim
from nbtrack.plant import positions_during
from nbtrack.plume import default_plume

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
INSTANTS = 21  # per step, both ends included


def seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def at_rest_shares(path: Path, n: int, speed: float = 0.1) -> tuple[float, float]:
    """From trajectories.csv, over the live vehicle-steps: the share at which a vehicle stood (speed <
    ``speed`` m/s: the samplers always send a vehicle on, so one at rest is held by others), and the
    share at which it stood while another vehicle was closer to its sampling point than it (the point
    taken: without the same-level repulsion several vehicles of a level get the same point)."""
    data = np.genfromtxt(path, delimiter=",", skip_header=1, usecols=range(10))
    steps = len(data) // n
    r = data[: steps * n].reshape(steps, n, 10)
    live = np.isfinite(r[:, :, 4])
    rest = live & (np.hypot(r[:, :, 4], r[:, :, 5]) < speed)
    own = np.hypot(r[:, :, 2] - r[:, :, 8], r[:, :, 3] - r[:, :, 9])                       # (steps, n)
    other = np.hypot(r[:, None, :, 2] - r[:, :, None, 8], r[:, None, :, 3] - r[:, :, None, 9])   # [s, i, j]
    other = np.where(np.eye(n, dtype=bool)[None] | ~live[:, None, :], np.inf, other)
    taken = rest & (np.nanmin(other, axis=2) < own)
    total = max(int(live.sum()), 1)
    return float(rest.sum() / total), float(taken.sum() / total)


def between_steps_from_csv(path: Path, n: int) -> tuple[float, float]:
    """(closest pair between steps at INSTANTS per step, closest pair at the steps), m, from trajectories.csv."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(8))
    steps = len(data) // n
    rows = data[: steps * n].reshape(steps, n, 8)
    tau = np.linspace(0.0, 1.0, INSTANTS)
    low_between, low_steps = np.inf, np.inf
    for k in range(steps):
        live = np.isfinite(rows[k, :, 2])
        if live.sum() < 2:
            continue
        r = rows[k, live]
        dt = rows[1, 0, 0] - rows[0, 0, 0] if steps > 1 else 1.0
        pos = positions_during(r[:, 2:4], r[:, 4:6], r[:, 6:8], tau * dt)     # (INSTANTS, m, 2)
        d = np.hypot(*(pos[:, :, None, :] - pos[:, None, :, :]).transpose(3, 0, 1, 2))
        m = live.sum()
        ju = np.triu_indices(m, k=1)
        low_between = min(low_between, float(d[:, ju[0], ju[1]].min()))
        low_steps = min(low_steps, float(d[0, ju[0], ju[1]].min()))
    return low_between, low_steps


def run_one(name: str, seed: int, minutes: float, field, keep: Path | None) -> dict:
    scn = scenario.load(EXAMPLES / f"{name}.toml")
    scn = scn.replace(seed=seed, duration=minutes * 60.0, output={"progress": False})
    base = keep if keep is not None else Path(tempfile.mkdtemp(prefix="nbtrack-stress-"))
    out = base / f"{name}-seed{seed}"
    t0 = time.perf_counter()
    res = sim.run(scn, field, out=out, progress=False, force=True)
    wall = time.perf_counter() - t0
    m = res.metrics
    n = len(scn.vehicles)
    between, at_steps = between_steps_from_csv(out / "trajectories.csv", n)
    solves = m["mpc"]["solves"]
    row = {"scenario": name, "seed": seed, "minutes": minutes, "n": n,
           "min_between_m": between, "min_at_steps_m": at_steps, "d_col_m": scn.control.d_col,
           **dict(zip(("at_rest_share", "at_rest_taken_share"), at_rest_shares(out / "trajectories.csv", n))),
           "connected_share": m["connectivity_share"] if "connectivity_share" in m else None,
           "time_limit_hits": m["mpc"]["time_limit_hits"], "fallbacks": m["mpc"]["fallbacks"],
           "fallback_share": m["mpc"]["fallbacks"] / max(solves, 1),
           "ms_per_vehicle_step": 1000.0 * m["wall_s"] / max(m["steps"] * n, 1), "wall_s": wall,
           "load": os.getloadavg()[0], "samples": len(res.record.samples), "plans": m.get("plans")}
    if keep is None:
        shutil.rmtree(base, ignore_errors=True)
    return row


def summary(rows: list[dict]) -> str:
    """Per scenario over its seeds: the worst closest pair between steps, the least connected share, the
    time-limit hits and fallbacks in all, the median share at rest and samples, and ms per vehicle-step."""
    out = ["scenario | seeds | closest between steps (worst) m | connected (least) | time-limit hits | fallbacks "
           "(largest share) | at rest (median) | samples (median) | ms/vehicle-step (median)"]
    for name in sorted({r["scenario"] for r in rows}):
        rs = sorted((r for r in rows if r["scenario"] == name), key=lambda r: r["seed"])
        ss = [r["seed"] for r in rs]
        out.append(f"{name} | {len(ss)} ({min(ss)}-{max(ss)}) | {min(r['min_between_m'] for r in rs):.2f} | "
                   f"{min(r['connected_share'] for r in rs):.3f} | {sum(r['time_limit_hits'] for r in rs)} | "
                   f"{sum(r['fallbacks'] for r in rs)} ({max(r['fallback_share'] for r in rs):.3%}) | "
                   f"{np.median([r['at_rest_share'] for r in rs]):.0%} | {np.median([r['samples'] for r in rs]):.0f} | "
                   f"{np.median([r['ms_per_vehicle_step'] for r in rs]):.2f}")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default=",".join(sorted(p.stem for p in EXAMPLES.glob("stress_*.toml"))))
    ap.add_argument("--seeds", default="1", help="e.g. 1-10 or 1,3,5")
    ap.add_argument("--minutes", type=float, default=30.0, help="simulated minutes per run")
    ap.add_argument("--json", help="write the rows to this JSON file (appended as runs finish)")
    ap.add_argument("--keep", help="keep the results folders under this folder")
    ap.add_argument("--summarise", nargs="+", metavar="JSON", help="print the per-scenario table of earlier --json files "
                    "(no runs)")
    args = ap.parse_args()
    if args.summarise:
        print(summary([r for f in args.summarise for r in json.loads(Path(f).read_text())]))
        return
    field = default_plume()
    keep = Path(args.keep) if args.keep else None
    rows = []
    print("scenario seed n | min between / at steps (m) | connected | time-limit hits | fallbacks (share) | "
          "at rest (point taken) | ms/vehicle-step | samples | load")
    for name in args.scenarios.split(","):
        for seed in seeds(args.seeds):
            r = run_one(name, seed, args.minutes, field, keep)
            rows.append(r)
            print(f"{name} {seed} {r['n']} | {r['min_between_m']:.2f} / {r['min_at_steps_m']:.2f} | "
                  f"{r['connected_share']} | {r['time_limit_hits']} | {r['fallbacks']} ({r['fallback_share']:.2%}) | "
                  f"{r['at_rest_share']:.1%} ({r['at_rest_taken_share']:.1%}) | {r['ms_per_vehicle_step']:.2f} | {r['samples']} | {r['load']:.1f}", flush=True)
            if args.json:
                Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
