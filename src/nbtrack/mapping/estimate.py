"""Cell estimates from samples: windows, impact-area weightings and estimators.

A vehicle's map (:class:`nbtrack.mapping.ProbabilisticMap`) stores samples, not cells. The
statistics of a cell -- a Gaussian of log10 concentration (SPEC decision 1) in information form
(SPEC decision 2) -- are computed by an :class:`Estimator` for the :class:`Window` of cells a
query needs, from the samples that can reach that window.

The paper's reading (III-B, eq. 14) is :class:`ImpactAreaEstimator`: a sample contributes to every
cell of the square ``[x_s - d_imp, x_s + d_imp] x [y_s - d_imp, y_s + d_imp]`` with a weight
``w`` (the sampled cell 1, the others ``r_I`` in the literal reading); a weighted measurement
adds ``w / sigma^2`` to the cell's precision and ``w z / sigma^2`` to its information::

    P = sum_k w_k / sigma^2,   I = sum_k w_k z_k / sigma^2,   mean = I / P,   var = 1 / P

which is the static Kalman filter started from variance infinity (cells no sample reaches keep
the prior: mean log10(floor), variance infinity).

Maps that forget (issue 16): with process noise ``q`` ((log10 units)^2 per s; a random walk of
each cell's log10 concentration) a sample of age ``a`` s counts with variance ``sigma^2 + q a``,
i.e. with the extra factor :func:`age_weight` ``= sigma^2 / (sigma^2 + q a)`` on its weight. The
map hands the factors to the estimators in :attr:`SampleView.weight`; ``q = 0`` leaves it ``None``
and every estimator computes exactly what it did before (the paper's static map). The weighting is a :class:`Kernel` over cell
offsets, evaluated through its separable factors so a query is a couple of small matrix products.
Other estimators (e.g. ones that extrapolate with a gradient) implement :class:`Estimator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Protocol

import numpy as np

from ..errors import InputError
from ..grid import Grid


#: The paper's impact range d_imp, m, and correlation r_I (IV-D).
PAPER_D_IMP_M = 90.0
PAPER_R_I = 0.1


# --- windows of cells ----------------------------------------------------------------
@dataclass(frozen=True)
class Window:
    """A rectangle of cells ``[iy0, iy1) x [ix0, ix1)`` of a grid (end-exclusive indices)."""

    iy0: int
    iy1: int
    ix0: int
    ix1: int

    @classmethod
    def around(cls, grid: Grid, x: float, y: float, half_width_m: float) -> "Window":
        """Cells within ``+-half_width_m`` (rounded to whole cells) of the cell holding ``(x, y)``.

        This is the square of eqs. 14/15 on the grid, clipped to the work area.
        """
        h = half_width_cells(half_width_m, grid.dx)
        iy, ix = cell_index(grid, x, y)
        return cls(max(iy - h, 0), min(iy + h + 1, grid.ny), max(ix - h, 0), min(ix + h + 1, grid.nx))

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, columns)`` of the window."""
        return (self.iy1 - self.iy0, self.ix1 - self.ix0)

    @property
    def iy(self) -> np.ndarray:
        """Row indices of the window's cells."""
        return np.arange(self.iy0, self.iy1)

    @property
    def ix(self) -> np.ndarray:
        """Column indices of the window's cells."""
        return np.arange(self.ix0, self.ix1)

    def grown(self, cells: int) -> "Window":
        """The window enlarged by ``cells`` on every side (not clipped)."""
        return Window(self.iy0 - cells, self.iy1 + cells, self.ix0 - cells, self.ix1 + cells)


def cell_index(grid: Grid, x: float, y: float) -> tuple[int, int]:
    """``grid.cell_of`` for one point, as Python ints (clipped to the grid); fast for scalars."""
    ix = min(max(math.floor((x - grid.xmin) / grid.dx), 0), grid.nx - 1)
    iy = min(max(math.floor((y - grid.ymin) / grid.dx), 0), grid.ny - 1)
    return int(iy), int(ix)


def half_width_cells(half_width_m: float, dx: float) -> int:
    """A half-width in m as a whole number of cells of size ``dx`` m (90 m at 10 m -> 9)."""
    return int(round(half_width_m / dx))


# --- samples as seen by an estimator --------------------------------------------------
@dataclass(frozen=True)
class SampleView:
    """Read-only columns of some samples, sorted by id (so sums do not depend on merge order).

    ``z`` is the measured log10 concentration; ``iy, ix`` the sample's cell; ``t`` in s.
    """

    id: np.ndarray
    vehicle: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    iy: np.ndarray
    ix: np.ndarray

    #: Age weights :func:`age_weight` per sample (maps with process noise); ``None``: all 1 (static map).
    weight: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.id.size)


#: A sample stops counting (weight 0, in the maps and in the reconstruction) once its standard
#: deviation under the process noise exceeds this, log10 units (the on-level band, 10^0.25: such a
#: sample no longer tells on which side of a level its cell lies).
FORGET_STD_DECADES = 0.25


def memory_s(sigma2: float, process_noise: float) -> float:
    """Age (s) at which ``sigma^2 + q a`` reaches :data:`FORGET_STD_DECADES` squared (``inf`` for q = 0)."""
    if process_noise <= 0:
        return math.inf
    return max(FORGET_STD_DECADES**2 - sigma2, 0.0) / process_noise


def age_weight(age_s, sigma2: float, process_noise: float) -> np.ndarray:
    """Weight ``sigma^2 / (sigma^2 + q a)`` of samples of age ``age_s`` (s) under the random-walk
    process noise ``q = process_noise`` ((log10 units)^2 / s): the share of a fresh sample's
    precision an old one still carries (1 at age 0 or with ``q = 0``); 0 beyond :func:`memory_s`
    (forgotten: a cell whose samples are all that old is unknown again). Negative ages count as 0."""
    a = np.maximum(np.asarray(age_s, dtype=float), 0.0)
    return np.where(a <= memory_s(sigma2, process_noise), sigma2 / (sigma2 + process_noise * a), 0.0)


@dataclass(frozen=True)
class CellStats:
    """Per-cell Gaussian of log10 concentration over a window (arrays of ``window.shape``).

    ``precision`` in 1/(log10 units)^2 (0 where nothing is known), ``mean`` in log10 kg m-3
    (the floor where nothing is known), ``var = 1/precision`` (infinity where nothing is known).
    """

    window: Window
    mean: np.ndarray
    var: np.ndarray
    precision: np.ndarray


def stats_from_information(window: Window, precision, information, prior_mean: float) -> CellStats:
    """Mean and variance from precision and precision-weighted mean sums (information form)."""
    known = precision > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        mean = np.where(known, information / np.where(known, precision, 1.0), prior_mean)
        var = np.where(known, 1.0 / np.where(known, precision, 1.0), np.inf)
    return CellStats(window, mean, var, precision)


class Estimator(Protocol):
    """Computes cell statistics for a window from the samples that reach it."""

    #: How many cells from its own a sample can influence (the map fetches samples this far out).
    reach: int

    def estimate(self, samples: SampleView, window: Window, sigma2: float, prior_mean: float) -> CellStats:
        """Statistics of ``window``'s cells; ``sigma2`` is the noise variance, (log10 units)^2."""
        ...


# --- impact-area weightings (eq. 14) ----------------------------------------------------
@dataclass(frozen=True)
class Kernel:
    """Weight of a sample at cell offsets ``(dy, dx)`` within ``+-h`` cells, as separable factors.

    ``w(dy, dx) = sum_r u[r, dy + h] * v[r, dx + h]``; outside the square the weight is 0.
    ``u, v`` have shape ``(rank, 2h + 1)``.
    """

    name: str
    h: int
    u: np.ndarray
    v: np.ndarray

    def table(self) -> np.ndarray:
        """The full ``(2h+1, 2h+1)`` weight table (rows dy, columns dx)."""
        return np.einsum("ry,rx->yx", self.u, self.v)


def literal_kernel(h: int, r_i: float) -> Kernel:
    """The literal reading of III-B: weight 1 in the sampled cell, ``r_i`` in the rest of the square.

    Exactly separable: ``r_i * box(dy) box(dx) + (1 - r_i) * delta(dy) delta(dx)``.
    """
    box = np.ones(2 * h + 1)
    delta = np.zeros(2 * h + 1)
    delta[h] = 1.0
    return Kernel("literal", h, np.stack([r_i * box, (1.0 - r_i) * delta]), np.stack([box, delta]))


def decay_kernel(h: int, r_i: float) -> Kernel:
    """Weight decaying linearly with the Euclidean distance from 1 (sampled cell) to ``r_i`` at ``h``.

    Not separable; factorised once by SVD (rank <= 2h + 1, tiny singular values dropped).
    """
    d = np.hypot(*np.meshgrid(np.arange(-h, h + 1), np.arange(-h, h + 1), indexing="ij"))
    table = 1.0 - (1.0 - r_i) * np.minimum(d / max(h, 1), 1.0)
    return _kernel_from_table("decay", table)


def gaussian_kernel(h: int, r_i: float) -> Kernel:
    """Gaussian weight, 1 in the sampled cell and ``r_i`` at distance ``h`` along an axis (separable)."""
    if not 0.0 < r_i < 1.0:
        raise InputError("r_i", r_i, "0 < r_i < 1 for the gaussian weighting")
    k = np.arange(-h, h + 1, dtype=float)
    g = np.exp(np.log(r_i) * (k / max(h, 1)) ** 2)  # exp(-k^2 / 2s^2) with value r_i at k = h
    return Kernel("gaussian", h, g[None, :], g[None, :])


def _kernel_from_table(name: str, table: np.ndarray) -> Kernel:
    """Separable factors of a square weight table by SVD."""
    u, s, vt = np.linalg.svd(table)
    keep = s > s[0] * 1e-12
    h = (table.shape[0] - 1) // 2
    return Kernel(name, h, (u[:, keep] * s[keep]).T.copy(), vt[keep].copy())


#: Named impact-area weightings (SPEC decision 3); each maps ``(h, r_i)`` to a :class:`Kernel`.
WEIGHTINGS: MappingProxyType[str, Callable[[int, float], Kernel]] = MappingProxyType(
    {"literal": literal_kernel, "decay": decay_kernel, "gaussian": gaussian_kernel}
)


def make_kernel(name: str, h: int, r_i: float) -> Kernel:
    """The named weighting over ``+-h`` cells with correlation ``r_i``."""
    if name not in WEIGHTINGS:
        raise InputError("weighting", name, f"one of {sorted(WEIGHTINGS)}")
    return WEIGHTINGS[name](h, r_i)


class ImpactAreaEstimator:
    """The paper's estimate (III-B): weighted information of the samples whose impact area covers a cell.

    Parameters
    ----------
    kernel:
        The impact-area weighting (see :data:`WEIGHTINGS`); ``kernel.h`` is ``d_imp`` in cells.
    """

    def __init__(self, kernel: Kernel):
        self.kernel = kernel
        self.reach = kernel.h
        # factors with a zero column appended: offsets outside the square index it
        self._u = np.concatenate([kernel.u, np.zeros((kernel.u.shape[0], 1))], axis=1)
        self._v = np.concatenate([kernel.v, np.zeros((kernel.v.shape[0], 1))], axis=1)

    def estimate(self, samples: SampleView, window: Window, sigma2: float, prior_mean: float) -> CellStats:
        """Precision and information sums over the window (eq. 14 square), then mean/variance."""
        k = self.kernel
        if len(samples) == 0:
            zero = np.zeros(window.shape)
            return stats_from_information(window, zero, zero, prior_mean)
        a, in_y = _factor_rows(self._u, window.iy, samples.iy, k.h)  # (rank, K, rows)
        b, in_x = _factor_rows(self._v, window.ix, samples.ix, k.h)  # (rank, K, cols)
        if samples.weight is not None:  # process noise: sample of age a counts with sigma^2 + q a
            a = a * samples.weight[None, :, None]
        rank, n = a.shape[0], a.shape[1]
        rows, cols = window.shape
        a2 = a.reshape(rank * n, rows)
        b2 = b.reshape(rank * n, cols)
        precision = (a2.T @ b2) / sigma2
        information = ((a * samples.z[None, :, None]).reshape(rank * n, rows).T @ b2) / sigma2
        reached = in_y.T.astype(float) @ in_x.astype(float)  # samples whose square covers the cell
        precision = np.where(reached > 0, precision, 0.0)  # keeps "never reached" exact (var = inf)
        return stats_from_information(window, precision, information, prior_mean)


def _factor_rows(padded: np.ndarray, cells: np.ndarray, sample_cells: np.ndarray, h: int):
    """``factor[r, cell - sample_cell + h]`` for every (r, sample, cell), 0 outside ``+-h``.

    ``padded`` is the factor ``(rank, 2h + 1)`` with a zero column appended. Returns the values
    ``(rank, K, n)`` and the mask ``(K, n)`` of cells inside the square.
    """
    off = cells[None, :] - sample_cells[:, None] + h  # (K, n)
    outside = (off < 0) | (off > 2 * h)
    off[outside] = 2 * h + 1
    return np.take(padded, off, axis=1), ~outside
