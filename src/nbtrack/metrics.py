"""The figures every run reports (SPEC.md, "How we measure").

All functions are pure: arrays in, numbers out. Fields are log10 concentration on a
:class:`~nbtrack.grid.Grid` (SPEC decision 1); levels are given in kg/m^3.

- :func:`reconstruct` -- linear interpolation of the samples over their Delaunay
  triangulation, in log space, floor outside the hull (SPEC decision 11, the paper's Fig. 3d).
- :func:`level_scores` -- per level: F1 and IoU of the super-level sets, contour distances
  (mean, p95, Hausdorff, m) and coverage of the true contour by samples.
- :func:`on_level_share` -- share of samples within 10^0.25 of their level.
- :func:`team_geometry` -- connectivity and pair-distance figures of a trajectory.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import contourpy
import numpy as np
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import QhullError, cKDTree

from . import plant
from .grid import Grid
from .levels import ON_LEVEL_DECADES
from .mapping.sharing import comm_components

#: A contour point counts as covered when a sample lies within this distance, m.
COVERAGE_RADIUS_M = 50.0


# --- reconstruction (SPEC decision 11) ----------------------------------------------
def reconstruct(x, y, log10_value, grid: Grid, floor_log10: float) -> np.ndarray:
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
    mean_v = np.bincount(inverse.ravel(), weights=v) / np.bincount(inverse.ravel())
    try:
        interp = LinearNDInterpolator(pts, mean_v, fill_value=float(floor_log10))
    except QhullError:  # all samples on one line: no area to interpolate over
        return out
    xx, yy = np.meshgrid(grid.x, grid.y)
    return interp(xx, yy)


# --- contours -----------------------------------------------------------------------
def contour_points(field_log10: np.ndarray, grid: Grid, level_log10: float, spacing: float) -> np.ndarray:
    """Points every ``spacing`` m along the iso-line ``field == level`` (shape (k, 2), m).

    The field is padded with a value below the level, so a region that touches the border
    gets a closed contour along the border (the super-level set's boundary).
    """
    low = min(float(np.nanmin(field_log10)), level_log10) - 1.0
    padded = np.pad(field_log10, 1, constant_values=low)
    xs = np.concatenate([[grid.x[0] - grid.dx], grid.x, [grid.x[-1] + grid.dx]])
    ys = np.concatenate([[grid.y[0] - grid.dx], grid.y, [grid.y[-1] + grid.dx]])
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
    pos = plant.positions_during(p0, v0, a, np.linspace(0.0, dt, substeps + 1))
    d = pair_distances(pos)
    iu = np.triu_indices(p0.shape[0], k=1)
    return float(d[:, iu[0], iu[1]].min()) if iu[0].size else float("inf")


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
