"""What a run records while it flies, and the results folder it writes.

The recorder keeps per-step arrays that grow with the run (one row per step and vehicle for the
trajectories) and a growing list of samples; :mod:`nbtrack.sim.results` turns a finished record
into the results folder (SPEC "How we measure", issue 6):

``config.toml`` ``metrics.json`` ``samples.csv`` ``trajectories.csv`` ``reconstruction.nc``
``figures/``; the simulation loop adds ``faults.json`` (:func:`write_faults`) and, with
checkpoints on, ``checkpoint.npz`` (:mod:`nbtrack.sim.checkpoint`).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..grid import Grid
from ..metrics import TIME_COLUMNS
from ..plume.io import write_cf_netcdf

TRAJECTORY_COLUMNS = ("time_s", "vehicle", "x_m", "y_m", "vx_m_s", "vy_m_s", "ax_m_s2", "ay_m_s2",
                      "target_x_m", "target_y_m")
SAMPLE_COLUMNS = ("time_s", "vehicle", "x_m", "y_m", "measured_kg_m3", "true_kg_m3", "level_kg_m3")
#: Appended to both tables when the field is georeferenced (degrees, WGS84 via the field's CRS).
LONLAT_COLUMNS = ("lon", "lat")


#: Per-step arrays of a :class:`Recorder`: name -> (fill value, dtype); rows are steps.
STEP_ARRAYS = {
    "min_pair": (np.inf, float),  # m, at the step
    "min_pair_between_steps": (np.inf, float),  # m, over the step's flight
    "max_pair": (0.0, float),  # m
    "connected": (False, bool),
    "within_dcom": (False, bool),
}


@dataclass
class Recorder:
    """Per-step records of a run with ``n_vehicles`` over (at most) ``steps`` steps.

    The per-step arrays grow in chunks as the run advances (:meth:`reserve`), so a long
    duration costs memory only for the steps flown; rows ``[:done]`` are valid. A lost vehicle's
    trajectory rows are NaN from its loss on. ``events`` lists fault events (vehicle losses);
    ``comm`` counts link-steps whose sample exchange was dropped or fell in an outage.
    """

    n_vehicles: int
    steps: int
    trajectory: np.ndarray = field(init=False)  # (rows, n, 8): x y vx vy ax ay tx ty
    min_pair: np.ndarray = field(init=False)
    min_pair_between_steps: np.ndarray = field(init=False)
    max_pair: np.ndarray = field(init=False)
    connected: np.ndarray = field(init=False)
    within_dcom: np.ndarray = field(init=False)
    solve_seconds: list = field(default_factory=list)
    fallbacks: int = 0
    time_limit_hits: int = 0  #: solves that stopped at control.time_limit (an incumbent or a fallback)
    fallback_log: list = field(default_factory=list)
    samples: list = field(default_factory=list)  # rows of SAMPLE_COLUMNS
    events: list = field(default_factory=list)
    comm: dict = field(default_factory=lambda: {"links_dropped": 0, "links_in_outage": 0})
    over_time: list = field(default_factory=list)  # rows of metrics.TIME_COLUMNS (sim.timeline)
    done: int = 0

    def __post_init__(self) -> None:
        self.trajectory = np.full((0, self.n_vehicles, 8), np.nan)
        for name, (fill, dtype) in STEP_ARRAYS.items():
            setattr(self, name, np.full(0, fill, dtype=dtype))
        self.reserve(min(self.steps, 1024))

    @property
    def capacity(self) -> int:
        """Rows allocated in the per-step arrays."""
        return self.trajectory.shape[0]

    def reserve(self, rows: int) -> None:
        """Make room for at least ``rows`` steps (doubling, never beyond ``steps``)."""
        if rows <= self.capacity:
            return
        new = min(max(rows, 2 * self.capacity), max(self.steps, rows))
        grown = np.full((new, self.n_vehicles, 8), np.nan)
        grown[: self.capacity] = self.trajectory
        self.trajectory = grown
        for name, (fill, dtype) in STEP_ARRAYS.items():
            old = getattr(self, name)
            arr = np.full(new, fill, dtype=dtype)
            arr[: old.size] = old
            setattr(self, name, arr)

    def sample_array(self, column: str) -> np.ndarray:
        """One column of the samples as an array."""
        i = SAMPLE_COLUMNS.index(column)
        return np.array([row[i] for row in self.samples], dtype=float)

    def record_samples(self, rows) -> None:
        """Append sample rows ``(time_s, vehicle, x_m, y_m, measured, true, level)``."""
        self.samples.extend(rows)

    # --- checkpoints ---------------------------------------------------------------------
    def state_dict(self) -> dict:
        """The rows recorded so far (arrays) and the counts and logs (checkpoints)."""
        k = self.done
        out = {"done": int(k), "fallbacks": int(self.fallbacks), "time_limit_hits": int(self.time_limit_hits),
               "fallback_log": list(self.fallback_log),
               "events": list(self.events), "comm": dict(self.comm),
               "trajectory": self.trajectory[:k].copy(),
               "solve_seconds": np.asarray(self.solve_seconds, dtype=float),
               "samples": np.asarray(self.samples, dtype=float).reshape(-1, len(SAMPLE_COLUMNS)),
               "over_time": _rows_to_array(self.over_time)}
        out.update({name: getattr(self, name)[:k].copy() for name in STEP_ARRAYS})
        return out

    def load_state(self, d: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        k = int(d["done"])
        if not 0 <= k <= self.steps:
            raise ValueError(f"recorder: {k} steps done, expected 0..{self.steps}")
        self.reserve(k)
        self.trajectory[:k] = d["trajectory"]
        for name in STEP_ARRAYS:
            getattr(self, name)[:k] = d[name]
        self.solve_seconds = [float(x) for x in d["solve_seconds"]]
        self.samples = [(float(r[0]), int(r[1]), *map(float, r[2:])) for r in d["samples"]]
        self.done, self.fallbacks, self.time_limit_hits = k, int(d["fallbacks"]), int(d["time_limit_hits"])
        self.fallback_log, self.events = list(d["fallback_log"]), list(d["events"])
        self.comm = {key: int(v) for key, v in d["comm"].items()}
        self.over_time = _rows_from_array(d["over_time"]) if "over_time" in d else []


def _rows_to_array(rows: list[dict]) -> np.ndarray:
    """Rows of :data:`~nbtrack.metrics.TIME_COLUMNS` as a float array (``region``: 1 present, 0 absent)."""
    coded = [[(r[c] == "present") if c == "region" else r[c] for c in TIME_COLUMNS] for r in rows]
    return np.asarray(coded, dtype=float).reshape(-1, len(TIME_COLUMNS))


def _rows_from_array(a: np.ndarray) -> list[dict]:
    """Inverse of :func:`_rows_to_array`."""
    out = []
    for r in np.asarray(a, dtype=float).reshape(-1, len(TIME_COLUMNS)):
        d = dict(zip(TIME_COLUMNS, map(float, r)))
        d["region"] = "present" if d["region"] else "absent"
        d["true_patches"] = int(d["true_patches"])
        out.append(d)
    return out


def write_metrics_over_time(path: Path, rows: list[dict]) -> None:
    """``metrics_over_time.csv``: one row per evaluation time and level (:data:`~nbtrack.metrics.TIME_COLUMNS`)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TIME_COLUMNS)
        for r in rows:
            w.writerow([f"{r['time_s']:g}", f"{r['level_kg_m3']:g}"]
                       + [f"{r[c]:.6g}" for c in TIME_COLUMNS[2:8]]
                       + [r["region"], int(r["true_patches"]), f"{r['true_area_m2']:.6g}", f"{r['est_area_m2']:.6g}"])


def write_trajectories(path: Path, rec: Recorder, dt: float, georef=None) -> None:
    """``trajectories.csv``: one row per recorded step and vehicle; ``lon, lat`` (degrees) appended
    where the field is georeferenced."""
    steps = rec.done
    t = np.repeat(np.arange(steps) * dt, rec.n_vehicles)
    v = np.tile(np.arange(rec.n_vehicles), steps)
    body = rec.trajectory[:steps].reshape(-1, 8)
    columns, cols, fmt = TRAJECTORY_COLUMNS, [t, v, body], ["%.1f", "%d"] + ["%.10g"] * 8
    if georef is not None:
        lon, lat = georef.to_lonlat(body[:, 0], body[:, 1])
        columns, cols, fmt = columns + LONLAT_COLUMNS, cols + [lon, lat], fmt + ["%.8f", "%.8f"]
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(columns), comments="", fmt=fmt)


def write_samples(path: Path, rec: Recorder, georef=None) -> None:
    """``samples.csv``: one row per processed sample; ``lon, lat`` (degrees) appended where the
    field is georeferenced."""
    lonlat = None
    if georef is not None and rec.samples:
        lonlat = np.column_stack(georef.to_lonlat(rec.sample_array("x_m"), rec.sample_array("y_m")))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SAMPLE_COLUMNS + (LONLAT_COLUMNS if georef is not None else ()))
        for i, row in enumerate(rec.samples):
            extra = [f"{x:.8f}" for x in lonlat[i]] if lonlat is not None else []
            w.writerow([f"{row[0]:.1f}", int(row[1])] + [f"{x:.9g}" for x in row[2:]] + extra)


def write_reconstruction(path: Path, grid: Grid, rec_log10: np.ndarray, true_log10: np.ndarray, floor: float,
                         georef=None) -> None:
    """``reconstruction.nc``: the interpolated field beside the true one, CF-style, kg m-3 (with the
    field's grid mapping where it is georeferenced)."""
    attrs = {"units": "kg m-3"}
    write_cf_netcdf(path, grid, {
        "reconstruction": (10.0 ** rec_log10, {**attrs, "long_name": (
            "linear interpolation of the samples over their Delaunay triangulation in log10 space; "
            f"floor {floor:g} kg m-3 outside their hull")}),
        "concentration": (10.0 ** true_log10, {**attrs, "long_name": "true concentration"}),
    }, georef)


def write_faults(path: Path, rec: Recorder) -> None:
    """``faults.json``: every solver fallback (time, vehicle, reason, the team's state and targets),
    every fault event (vehicle losses, reassignments) and the communication-fault counts."""
    data = {"fallbacks": rec.fallbacks, "fallback_log": rec.fallback_log, "events": rec.events,
            "comm": rec.comm}
    path.write_text(json.dumps(_json_safe(data), indent=1) + "\n")


def write_metrics(path: Path, metrics: dict) -> None:
    """``metrics.json`` with infinities written as null (JSON has no inf)."""
    path.write_text(json.dumps(_json_safe(metrics), indent=2) + "\n")


def _json_safe(obj):
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
