"""The figures every run reports (SPEC.md, "How we measure").

All functions are pure: arrays in, numbers out. Fields are log10 concentration on a
:class:`~nbtrack.grid.Grid` (SPEC decision 1); levels are given in kg/m^3.

- :func:`reconstruct` -- linear interpolation of the samples over their Delaunay
  triangulation, in log space, floor outside the hull (SPEC decision 11, the paper's Fig. 3d).
- :func:`level_scores` -- per level: F1 and IoU of the super-level sets, contour distances
  (mean, p95, Hausdorff, m) and coverage of the true contour by samples.
- :func:`on_level_share` -- share of samples within 10^0.25 of their level.
- :func:`team_geometry` -- connectivity and pair-distance figures of a trajectory.
- :func:`reconstruct_at`, :func:`scores_at` -- the map as it stands at time t (samples forgotten
  under the process noise) and its scores against the truth at t (issue 16,
  ``metrics_over_time.csv``); a level with no true region at t is ``region = "absent"``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from functools import lru_cache

import contourpy
import numpy as np
from scipy import ndimage
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import QhullError, cKDTree

from . import plant
from .grid import Grid
from .levels import ON_LEVEL_DECADES
from .mapping.estimate import age_weight, memory_s
from .mapping.sharing import comm_components

#: A contour point counts as covered when a sample lies within this distance, m.
COVERAGE_RADIUS_M = 50.0


# --- reconstruction (SPEC decision 11) ----------------------------------------------
def reconstruct(x, y, log10_value, grid: Grid, floor_log10: float, weights=None) -> np.ndarray:
    """Interpolate samples linearly over their Delaunay triangulation on ``grid``.

    Parameters
    ----------
    x, y:
        Sample positions, m.
    log10_value:
        Sampled log10 concentration (log10 kg/m^3).
    grid:
        Target grid; the result has shape ``grid.shape``.
    floor_log10:
        Value outside the samples' convex hull (log10 of the concentration floor).

    weights:
        Optional weight per sample (:func:`~nbtrack.mapping.estimate.age_weight`): repeated
        samples of one position are averaged with them (``None``: equally).

    Fewer than three distinct, non-collinear samples give the floor everywhere (no hull).
    Repeated samples of one position are averaged first, so the triangulation is proper.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    v = np.asarray(log10_value, dtype=float)
    out = np.full(grid.shape, float(floor_log10))
    if x.size < 3:
        return out
    pts, inverse = np.unique(np.column_stack([x, y]), axis=0, return_inverse=True)
    if len(pts) < 3:
        return out
    if weights is None:
        mean_v = np.bincount(inverse.ravel(), weights=v) / np.bincount(inverse.ravel())
    else:
        w = np.asarray(weights, dtype=float)
        mean_v = np.bincount(inverse.ravel(), weights=w * v) / np.bincount(inverse.ravel(), weights=w)
    try:
        interp = LinearNDInterpolator(pts, mean_v, fill_value=float(floor_log10))
    except QhullError:  # all samples on one line: no area to interpolate over
        return out
    # only the cells in the samples' bounding box can lie inside their hull; the rest is the floor
    jx = slice(int(np.searchsorted(grid.x, pts[:, 0].min())), int(np.searchsorted(grid.x, pts[:, 0].max(), "right")))
    jy = slice(int(np.searchsorted(grid.y, pts[:, 1].min())), int(np.searchsorted(grid.y, pts[:, 1].max(), "right")))
    xx, yy = np.meshgrid(grid.x[jx], grid.y[jy])
    out[jy, jx] = interp(xx, yy)
    return out


# --- contours -----------------------------------------------------------------------
def contour_points(field_log10: np.ndarray, grid: Grid, level_log10: float, spacing: float) -> np.ndarray:
    """Points every ``spacing`` m along the iso-line ``field == level`` (shape (k, 2), m).

    The field is padded with a value below the level, so a region that touches the border
    gets a closed contour along the border (the super-level set's boundary).
    """
    above = np.asarray(field_log10) >= level_log10
    if not above.any():
        return np.empty((0, 2))
    low = min(float(np.nanmin(field_log10)), level_log10) - 1.0  # the pad below the level (whole field)
    # the lines run between cells above and below the level: a box around the cells above with a
    # margin of one cell holds them all (the same lines, at a fraction of the cost)
    rows, cols = np.flatnonzero(above.any(axis=1)), np.flatnonzero(above.any(axis=0))
    jy, jx = slice(max(rows[0] - 1, 0), rows[-1] + 2), slice(max(cols[0] - 1, 0), cols[-1] + 2)
    field_log10, gx, gy = np.asarray(field_log10)[jy, jx], grid.x[jx], grid.y[jy]
    padded = np.pad(field_log10, 1, constant_values=low)
    xs = np.concatenate([[gx[0] - grid.dx], gx, [gx[-1] + grid.dx]])
    ys = np.concatenate([[gy[0] - grid.dx], gy, [gy[-1] + grid.dx]])
    gen = contourpy.contour_generator(xs, ys, padded, line_type=contourpy.LineType.Separate)
    lines = gen.lines(level_log10)
    return np.concatenate([_resample(line, spacing) for line in lines]) if lines else np.empty((0, 2))


def _resample(line: np.ndarray, spacing: float) -> np.ndarray:
    """Points at equal arc length ``spacing`` along a polyline (k, 2)."""
    seg = np.hypot(*np.diff(line, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0:
        return line[:1]
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
    return np.column_stack([np.interp(t, s, line[:, 0]), np.interp(t, s, line[:, 1])])


def contour_length(points: np.ndarray, spacing: float) -> float:
    """Approximate length, m, of a contour resampled at ``spacing`` m."""
    return float(len(points) * spacing)


# --- per-level scores -----------------------------------------------------------------
@dataclass(frozen=True)
class LevelScores:
    """Scores of one level (SPEC "How we measure"). Distances in m; shares in [0, 1]."""

    level: float
    f1: float
    iou: float
    contour_mean_m: float
    contour_p95_m: float
    hausdorff_m: float
    coverage: float
    on_level_share: float

    def as_dict(self) -> dict:
        return asdict(self)


def set_scores(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """F1 and IoU of two boolean masks; both empty counts as perfect (1, 1)."""
    tp = float(np.count_nonzero(estimate & truth))
    fp = float(np.count_nonzero(estimate & ~truth))
    fn = float(np.count_nonzero(~estimate & truth))
    if tp + fp + fn == 0:
        return 1.0, 1.0
    return 2 * tp / (2 * tp + fp + fn), tp / (tp + fp + fn)


def contour_distances(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Symmetric distances between two point sets along contours: mean, p95, max (m).

    Distances from every point of ``a`` to ``b`` and of ``b`` to ``a`` are pooled; the
    maximum is the Hausdorff distance. A missing contour gives ``inf``.
    """
    if len(a) == 0 and len(b) == 0:
        return 0.0, 0.0, 0.0
    if len(a) == 0 or len(b) == 0:
        return float("inf"), float("inf"), float("inf")
    d = np.concatenate([cKDTree(b).query(a)[0], cKDTree(a).query(b)[0]])
    return float(d.mean()), float(np.percentile(d, 95)), float(d.max())


def coverage(contour: np.ndarray, sample_xy: np.ndarray, radius: float = COVERAGE_RADIUS_M) -> float:
    """Share of a contour's (equally spaced) points within ``radius`` m of a sample."""
    if len(contour) == 0:
        return 1.0
    if len(sample_xy) == 0:
        return 0.0
    d = cKDTree(sample_xy).query(contour, distance_upper_bound=radius)[0]
    return float(np.mean(d <= radius))


def on_level_share(true_log10_at_samples, level: float, tol: float = ON_LEVEL_DECADES) -> float:
    """Share of samples whose true log10 concentration is within ``tol`` decades of ``level``.

    ``nan`` when there are no samples.
    """
    c = np.asarray(true_log10_at_samples, dtype=float)
    if c.size == 0:
        return float("nan")
    return float(np.mean(np.abs(c - np.log10(level)) <= tol))


def level_scores(
    estimate_log10: np.ndarray,
    truth_log10: np.ndarray,
    grid: Grid,
    level: float,
    sample_xy: np.ndarray,
    assigned_true_log10: np.ndarray,
) -> LevelScores:
    """All scores of one level.

    Parameters
    ----------
    estimate_log10, truth_log10:
        Reconstructed and true log10 field on ``grid``.
    level:
        The level, kg/m^3.
    sample_xy:
        All samples of the team, (k, 2) m (for coverage).
    assigned_true_log10:
        True log10 concentration at the samples of the vehicles assigned to ``level``.
    """
    ll = float(np.log10(level))
    f1, iou = set_scores(estimate_log10 >= ll, truth_log10 >= ll)
    spacing = grid.dx / 2
    true_line = contour_points(truth_log10, grid, ll, spacing)
    est_line = contour_points(estimate_log10, grid, ll, spacing)
    mean, p95, hmax = contour_distances(true_line, est_line)
    return LevelScores(
        level=float(level),
        f1=f1,
        iou=iou,
        contour_mean_m=mean,
        contour_p95_m=p95,
        hausdorff_m=hmax,
        coverage=coverage(true_line, np.asarray(sample_xy, dtype=float).reshape(-1, 2)),
        on_level_share=on_level_share(assigned_true_log10, level),
    )


# --- the map and the truth at time t (issue 16) ---------------------------------------
#: Columns of ``metrics_over_time.csv``: the issue's eight, then ``region`` ("present" where the
#: true field reaches the level at t, "absent" where it does not: scores NaN, not F1 = 0),
#: ``true_patches`` (connected true regions: a split contour), ``true_area_m2`` and
#: ``est_area_m2`` (how the reconstructed area follows the truth, e.g. down after a release stops).
TIME_COLUMNS = ("time_s", "level_kg_m3", "f1", "iou", "contour_mean_m", "contour_p95_m", "coverage",
                "sample_age_median_s", "region", "true_patches", "true_area_m2", "est_area_m2")


def alive_samples(t_s: float, sample_t, sigma2: float, process_noise: float) -> np.ndarray:
    """Mask of the samples the map still counts at ``t_s``: taken at or before ``t_s`` and younger
    than :func:`~nbtrack.mapping.estimate.memory_s` (all of them with ``process_noise = 0``)."""
    st = np.asarray(sample_t, dtype=float)
    return (st <= t_s + 1e-9) & (t_s - st <= memory_s(sigma2, process_noise))


def reconstruct_at(t_s: float, sample_t, x, y, log10_value, grid: Grid, floor_log10: float, sigma2: float,
                   process_noise: float) -> np.ndarray:
    """:func:`reconstruct` of the map as it stands at ``t_s`` s: the samples :func:`alive_samples`
    keeps, repeated ones averaged with their age weights (``process_noise = 0``: every sample
    taken so far, equally weighted, exactly SPEC decision 11)."""
    keep = alive_samples(t_s, sample_t, sigma2, process_noise)
    w = None
    if process_noise > 0:
        w = age_weight(t_s - np.asarray(sample_t, dtype=float)[keep], sigma2, process_noise)
    return reconstruct(np.asarray(x)[keep], np.asarray(y)[keep], np.asarray(log10_value)[keep], grid,
                       floor_log10, w)


def scores_at(estimate_log10: np.ndarray, truth_log10: np.ndarray, grid: Grid, level: float, sample_xy,
              sample_age_s, coverage_window_s: float, truth_line: np.ndarray | None = None) -> dict:
    """One row of ``metrics_over_time.csv`` (:data:`TIME_COLUMNS` but ``time_s``) for one level.

    Parameters
    ----------
    estimate_log10, truth_log10:
        The reconstruction at t and the true field at t (log10 kg/m^3 on ``grid``).
    sample_xy, sample_age_s:
        The samples the reconstruction used, (k, 2) m, and their ages at t, s.
    coverage_window_s:
        ``coverage`` counts samples of age <= this only (recent coverage), s.
    truth_line:
        The true contour's points (:func:`contour_points` at ``dx / 2``), if already computed.

    Where the truth has no region at the level (``region = "absent"``) F1, IoU, the contour
    distances and the coverage are NaN; ``est_area_m2 > 0`` then says the map still shows one.
    ``sample_age_median_s`` is the median age of the samples within :data:`COVERAGE_RADIUS_M` of
    the reconstructed contour (those that place it; NaN when there is none).
    """
    ll = float(np.log10(level))
    est_in, true_in = estimate_log10 >= ll, truth_log10 >= ll
    cell = grid.dx**2
    xy = np.asarray(sample_xy, dtype=float).reshape(-1, 2)
    age = np.asarray(sample_age_s, dtype=float)
    spacing = grid.dx / 2
    est_line = contour_points(estimate_log10, grid, ll, spacing) if est_in.any() else np.empty((0, 2))
    row = {"level_kg_m3": float(level), "region": "present" if true_in.any() else "absent",
           "true_patches": int(ndimage.label(true_in)[1]) if true_in.any() else 0,
           "true_area_m2": float(np.count_nonzero(true_in) * cell), "est_area_m2": float(np.count_nonzero(est_in) * cell),
           "sample_age_median_s": _placing_age(est_line, xy, age)}
    if not true_in.any():
        return {**row, "f1": float("nan"), "iou": float("nan"), "contour_mean_m": float("nan"),
                "contour_p95_m": float("nan"), "coverage": float("nan")}
    f1, iou = set_scores(est_in, true_in)
    if truth_line is None:
        truth_line = contour_points(truth_log10, grid, ll, spacing)
    mean, p95, _ = contour_distances(truth_line, est_line)
    recent = xy[age <= coverage_window_s]
    return {**row, "f1": f1, "iou": iou, "contour_mean_m": mean, "contour_p95_m": p95,
            "coverage": coverage(truth_line, recent)}


def _placing_age(est_line: np.ndarray, xy: np.ndarray, age: np.ndarray) -> float:
    """Median age (s) of the samples within :data:`COVERAGE_RADIUS_M` of a contour (NaN if none)."""
    if len(est_line) == 0 or len(xy) == 0:
        return float("nan")
    d = cKDTree(est_line).query(xy, distance_upper_bound=COVERAGE_RADIUS_M)[0]
    near = d <= COVERAGE_RADIUS_M
    return float(np.median(age[near])) if near.any() else float("nan")


def settled_summary(rows: list[dict], settle_s: float) -> dict:
    """Per level: time-mean and worst of F1, IoU, contour mean/p95 distance and coverage over the
    rows with ``time_s >= settle_s`` where the level is present, the median lag, and the share
    of those times at which the level was absent (keys ``f1_time_mean``, ``f1_worst``, ...)."""
    out = {}
    late = [r for r in rows if r["time_s"] >= settle_s - 1e-9]
    for lv in sorted({r["level_kg_m3"] for r in rows}):
        mine = [r for r in late if r["level_kg_m3"] == lv]
        here = [r for r in mine if r["region"] == "present"]
        d = {"settled_times": len(mine),
             "absent_share": float(len(mine) - len(here)) / len(mine) if mine else float("nan")}
        for key, worst in (("f1", min), ("iou", min), ("contour_mean_m", max), ("contour_p95_m", max),
                           ("coverage", min)):
            vals = np.array([r[key] for r in here], dtype=float)
            d[f"{key}_time_mean"] = float(vals.mean()) if vals.size else float("nan")
            d[f"{key}_worst"] = float(worst(vals)) if vals.size else float("nan")
        ages = np.array([r["sample_age_median_s"] for r in mine], dtype=float)
        d["sample_age_median_s_time_median"] = float(np.nanmedian(ages)) if np.isfinite(ages).any() else float("nan")
        out[lv] = d
    return out


# --- team geometry --------------------------------------------------------------------
@dataclass(frozen=True)
class TeamGeometry:
    """Connectivity and distance figures of a team trajectory."""

    connectivity_share: float
    within_dcom_share: float
    min_pair_distance_m: float
    max_pair_distance_m: float


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """Pairwise distances (..., n, n) of positions (..., n, 2), m."""
    diff = positions[..., :, None, :] - positions[..., None, :, :]
    return np.hypot(diff[..., 0], diff[..., 1])


def is_connected(positions: np.ndarray, comm_range: float) -> bool:
    """True when the range graph (edges for distance <= ``comm_range`` m) is connected (the
    graph the maps are shared over, :func:`~nbtrack.mapping.sharing.comm_components`)."""
    return len(comm_components(positions, comm_range)) <= 1


def min_distance_between_steps(p0, v0, a, dt: float, substeps: int = 20) -> float:
    """Smallest pairwise distance, m, while every vehicle flies one step of the double integrator.

    ``p0``, ``v0``, ``a``: (n, 2) positions, velocities and constant accelerations over the step
    of ``dt`` s; the path ``p0 + t v0 + t^2/2 a`` is evaluated at ``substeps`` + 1 instants.
    """
    i, j = upper_pairs(p0.shape[0])
    if not i.size:
        return float("inf")
    pos = plant.positions_during(p0, v0, a, _instants(float(dt), int(substeps)))
    diff = pos[:, i] - pos[:, j]  # the pairs i < j only (every step of a mission: kept cheap)
    return float(np.hypot(diff[..., 0], diff[..., 1]).min())


@lru_cache(maxsize=16)
def _instants(dt: float, substeps: int) -> np.ndarray:
    """``substeps`` + 1 instants evenly over a step of ``dt`` s (read-only, shared)."""
    t = np.linspace(0.0, dt, substeps + 1)
    t.flags.writeable = False
    return t


@lru_cache(maxsize=64)
def upper_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the pairs i < j of ``n`` vehicles (built once per team size)."""
    return np.triu_indices(n, k=1)


def team_geometry(positions: np.ndarray, comm_range: float, d_com: float) -> TeamGeometry:
    """Figures over a trajectory ``positions`` of shape (steps, n, 2), m.

    The minimum pair distance here is taken at the steps; between steps see
    :func:`min_distance_between_steps` (the simulation records that running minimum).
    """
    n = positions.shape[1]
    if n < 2:
        return TeamGeometry(1.0, 1.0, float("inf"), 0.0)
    iu = np.triu_indices(n, k=1)
    d = pair_distances(positions)[:, iu[0], iu[1]]
    connected = np.array([is_connected(p, comm_range) for p in positions])
    return TeamGeometry(
        connectivity_share=float(connected.mean()),
        within_dcom_share=float(np.mean(np.all(d <= d_com, axis=1))),
        min_pair_distance_m=float(d.min()),
        max_pair_distance_m=float(d.max()),
    )


def timing_summary(seconds) -> dict:
    """Median, p95, p99 and max of solve times given in s, reported in ms."""
    s = np.asarray(seconds, dtype=float) * 1e3
    if s.size == 0:
        return {"median_ms": float("nan"), "p95_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
    return {
        "median_ms": float(np.median(s)),
        "p95_ms": float(np.percentile(s, 95)),
        "p99_ms": float(np.percentile(s, 99)),
        "max_ms": float(s.max()),
    }
