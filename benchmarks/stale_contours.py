"""After a release stops: how the map follows the truth down, and whether vehicles chase what is gone.

    python benchmarks/stale_contours.py RESULTS_DIR [RESULTS_DIR ...] [--near 100]

For each results folder of a run (e.g. of examples/release_stops.toml) and each level, from
``metrics_over_time.csv``: the first time the truth has no region at the level (``region =
absent``) and the first time after it that the map has none either (``est_area_m2 = 0``): their
difference is the lag. Then, for the vehicles assigned the level, from ``trajectories.csv``: the
share of each 30-min window after the level vanished that they flew within ``--near`` m of the
level's last true contour (the truth at the last time it was present, re-made from the run's
field). A vehicle that kept circling the vanished contour would stay near 1.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from nbtrack import metrics, scenario
from nbtrack.sim.loop import load_field
from nbtrack.sim.timeline import truth_at


def rows_of(folder: Path) -> list[dict]:
    with open(folder / "metrics_over_time.csv") as fh:
        return [{k: (v if k == "region" else float(v)) for k, v in r.items()} for r in csv.DictReader(fh)]


def report(folder: Path, near: float) -> None:
    scn = scenario.load(folder / "config.toml")
    fld = load_field(scn)
    rows = rows_of(folder)
    traj = np.loadtxt(folder / "trajectories.csv", delimiter=",", skiprows=1)
    n = len(scn.vehicles)
    t_step, xy = traj[::n, 0], traj[:, 2:4].reshape(-1, n, 2)
    print(f"{folder} (seed {scn.seed}, process_noise {scn.sampling.process_noise:g})")
    for lv in scn.levels:
        mine = [r for r in rows if r["level_kg_m3"] == lv]
        gone = [r["time_s"] for r in mine if r["region"] == "absent"]
        if not gone:
            print(f"  {lv:.0e}: present throughout")
            continue
        t_gone = gone[0]
        t_last = max(r["time_s"] for r in mine if r["time_s"] < t_gone)
        est_gone = [r["time_s"] for r in mine if r["time_s"] >= t_gone and r["est_area_m2"] == 0]
        lag = f"{(est_gone[0] - t_gone) / 60:.0f} min" if est_gone else "not within the run"
        line = metrics.contour_points(truth_at(scn, fld, t_last).log10(scn.sampling.floor), fld.grid,
                                      math.log10(lv), fld.grid.dx / 2)
        tree = cKDTree(line)
        shares = []
        for v in [i for i, veh in enumerate(scn.vehicles) if veh.level == lv]:
            for w0 in np.arange(t_gone, t_step[-1], 1800.0):
                k = (t_step >= w0) & (t_step < w0 + 1800.0)
                d = tree.query(xy[k, v])[0]
                shares.append(f"v{v} {w0 / 3600:.1f}h {np.mean(d <= near):.2f}")
        print(f"  {lv:.0e}: truth absent from {t_gone / 3600:.2f} h (last present {t_last / 3600:.2f} h), map "
              f"empty from {est_gone[0] / 3600:.2f} h" if est_gone else f"  {lv:.0e}: truth absent from "
              f"{t_gone / 3600:.2f} h, map never empty", f"-> lag {lag}")
        print(f"     share of time within {near:g} m of the last true contour: " + ", ".join(shares))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--near", type=float, default=100.0, help="distance to the vanished contour, m")
    args = ap.parse_args()
    for f in args.folders:
        report(f, args.near)


if __name__ == "__main__":
    main()
