"""What a run records while it flies, and the results folder it writes.

The recorder keeps preallocated arrays for the trajectories (one row per step and vehicle)
and a growing list of samples; :func:`write_results` turns a finished record into the
results folder (SPEC "How we measure", issue 6):

``config.toml`` ``metrics.json`` ``samples.csv`` ``trajectories.csv`` ``reconstruction.nc``
``figures/``.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ..grid import Grid

TRAJECTORY_COLUMNS = ("time_s", "vehicle", "x_m", "y_m", "vx_m_s", "vy_m_s", "ax_m_s2", "ay_m_s2",
                      "target_x_m", "target_y_m")
SAMPLE_COLUMNS = ("time_s", "vehicle", "x_m", "y_m", "measured_kg_m3", "true_kg_m3", "level_kg_m3")


@dataclass
class Recorder:
    """Per-step records of a run with ``n_vehicles`` over ``steps`` steps."""

    n_vehicles: int
    steps: int
    trajectory: np.ndarray = field(init=False)  # (steps, n, 8): x y vx vy ax ay tx ty
    min_pair: np.ndarray = field(init=False)  # (steps,), m, at the step
    min_pair_between_steps: np.ndarray = field(init=False)  # (steps,), m, over the step's flight
    max_pair: np.ndarray = field(init=False)  # (steps,), m
    connected: np.ndarray = field(init=False)  # (steps,), bool
    within_dcom: np.ndarray = field(init=False)  # (steps,), bool
    solve_seconds: list = field(default_factory=list)
    fallbacks: int = 0
    fallback_log: list = field(default_factory=list)
    samples: list = field(default_factory=list)  # rows of SAMPLE_COLUMNS
    done: int = 0

    def __post_init__(self) -> None:
        self.trajectory = np.full((self.steps, self.n_vehicles, 8), np.nan)
        self.min_pair = np.full(self.steps, np.inf)
        self.min_pair_between_steps = np.full(self.steps, np.inf)
        self.max_pair = np.zeros(self.steps)
        self.connected = np.zeros(self.steps, dtype=bool)
        self.within_dcom = np.zeros(self.steps, dtype=bool)

    def sample_array(self, column: str) -> np.ndarray:
        """One column of the samples as an array."""
        i = SAMPLE_COLUMNS.index(column)
        return np.array([row[i] for row in self.samples], dtype=float)


def write_trajectories(path: Path, rec: Recorder, dt: float) -> None:
    """``trajectories.csv``: one row per recorded step and vehicle."""
    steps = rec.done
    t = np.repeat(np.arange(steps) * dt, rec.n_vehicles)
    v = np.tile(np.arange(rec.n_vehicles), steps)
    body = rec.trajectory[:steps].reshape(-1, 8)
    table = np.column_stack([t, v, body])
    fmt = ["%.1f", "%d"] + ["%.6g"] * 8
    np.savetxt(path, table, delimiter=",", header=",".join(TRAJECTORY_COLUMNS), comments="", fmt=fmt)


def write_samples(path: Path, rec: Recorder) -> None:
    """``samples.csv``: one row per processed sample."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SAMPLE_COLUMNS)
        for row in rec.samples:
            w.writerow([f"{row[0]:.1f}", int(row[1])] + [f"{x:.9g}" for x in row[2:]])


def write_reconstruction(path: Path, grid: Grid, rec_log10: np.ndarray, true_log10: np.ndarray, floor: float) -> None:
    """``reconstruction.nc``: the interpolated field beside the true one, CF-style, kg m-3."""
    coords = {
        "x": ("x", grid.x, {"units": "m", "standard_name": "projection_x_coordinate", "axis": "X"}),
        "y": ("y", grid.y, {"units": "m", "standard_name": "projection_y_coordinate", "axis": "Y"}),
    }
    attrs = {"units": "kg m-3"}
    ds = xr.Dataset(
        {
            "reconstruction": (("y", "x"), 10.0 ** rec_log10, {**attrs, "long_name": (
                "linear interpolation of the samples over their Delaunay triangulation in log10 space; "
                f"floor {floor:g} kg m-3 outside their hull")}),
            "concentration": (("y", "x"), 10.0 ** true_log10, {**attrs, "long_name": "true concentration"}),
        },
        coords=coords,
        attrs={"Conventions": "CF-1.8", "source": "nbtrack"},
    )
    packed = {"dtype": "float32", "zlib": True, "complevel": 4}
    ds.to_netcdf(path, encoding={"reconstruction": packed, "concentration": packed})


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
