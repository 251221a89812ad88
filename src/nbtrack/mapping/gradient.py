"""A cell estimate that carries direction: locally weighted linear regression (issue 4).

The paper's impact-area estimate (eq. 14, :class:`~nbtrack.mapping.ImpactAreaEstimator`) only
*averages* samples, so a cell touched by one sample has that sample's value and stage 2 of the
sampler cannot tell candidates apart (SPEC decision 3). :class:`LocalLinearEstimator` fits, for
every cell ``c`` of the window, a plane to the samples around it (moving least squares)::

    minimise  sum_i k_i(c) (z_i - mu_c - g_c . (p_i - p_c))^2 + lam (|g_c|^2)
    k_i(c) = exp(-|p_i - p_c|^2 / (2 l^2))            (Gaussian, cut at +-reach cells)

so ``mu_c`` extrapolates along the local gradient ``g_c`` (log10 units per m) into cells no
sample has touched, and the stage-2 comparison with the level (eq. 16) becomes meaningful. The
ridge ``lam = ridge * l^2 * sum_i k_i(c)`` keeps the fit defined with one sample or collinear
samples (the gradient across such a line shrinks to 0).

The *information* of a cell is that of the paper's static Kalman filter (SPEC decision 2) with
the kernel weights as impact-area weights and an optional forgetting of old samples::

    P_c = sum_i k_i(c) a_i / sigma^2,   a_i = exp(-(t_now - t_i) / tau),   var_c = 1 / P_c

with ``t_now`` the newest sample time the query sees (the vehicle's own latest sample lies at
the centre of its action area). ``freshness_c = max_i k_i(c) a_i`` is the kernel weight of the
nearest recent sample: how recently the cell's neighbourhood was last visited. Forgetting makes a stretch of contour uncertain again as it
ages, so a tracking vehicle comes back to it (issue 4, "staying on the contour").

All sums are separable in the cell offsets (the Gaussian factorises), so a query is a dozen
``(rows x C) @ (C x cols)`` products through the same padded-factor gathers as eq. 14, over the
C distinct sampled cells in reach (samples in one cell are summed first: exact, since sampling
points are cell centres; it bounds the cost on a contour sampled for hours).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .estimate import CellStats, SampleView, Window, _factor_rows, stats_from_information

#: Kernel length scale l of the local fit, m.
DEFAULT_LENGTH_M = 50.0
#: How far (m) a sample reaches: the kernel is cut at +-reach (weight e^-4.5 = 0.011 at 3 l).
DEFAULT_REACH_M = 150.0
#: Ridge on the gradient, relative to l^2 times the cell's kernel weight.
DEFAULT_RIDGE = 0.05
#: Kernel weight below which a cell counts as unknown (prior, variance infinity).
MIN_WEIGHT = 1e-9


@dataclass(frozen=True)
class GradientStats(CellStats):
    """:class:`CellStats` plus the fitted gradient per cell, log10 units per m (+x, +y)."""

    grad_x: np.ndarray = None
    grad_y: np.ndarray = None
    prior_mean: float = -12.0
    #: ``max_i k_i(c) a_i`` per cell: 1 on a fresh sample, 0 where no (recent) sample is near.
    freshness: np.ndarray = None
    #: Cell size, m.
    dx: float = 10.0

    @property
    def grad_norm(self) -> np.ndarray:
        """|g| per cell, log10 units per m."""
        return np.hypot(self.grad_x, self.grad_y)


class LocalLinearEstimator:
    """Moving-least-squares plane per cell; information with optional forgetting (module doc).

    Parameters
    ----------
    dx:
        Cell size, m.
    length_m:
        Kernel length scale l, m.
    reach_m:
        Cut-off of the kernel, m (rounded to cells): samples farther than this in x or y do not
        influence a cell.
    ridge:
        Ridge on the gradient, relative (see module doc).
    tau_s:
        Forgetting time constant of the information, s (``inf``: never forget, as the paper).
    value_band:
        Freshness counts a sample as a visit of a cell only within about this many log10 units
        of the cell's estimate (``inf``: every sample counts).
    """

    def __init__(self, dx: float, length_m: float = DEFAULT_LENGTH_M, reach_m: float = DEFAULT_REACH_M,
                 ridge: float = DEFAULT_RIDGE, tau_s: float = math.inf, value_band: float = math.inf):
        for name, v in (("dx", dx), ("length_m", length_m), ("reach_m", reach_m)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"estimator.{name}", v, "a finite length > 0 m")
        if not (math.isfinite(ridge) and ridge > 0):
            raise InputError("estimator.ridge", ridge, "a finite ridge > 0")
        if not tau_s > 0:
            raise InputError("estimator.tau_s", tau_s, "a time constant > 0 s (inf: no forgetting)")
        if not value_band > 0:
            raise InputError("estimator.value_band", value_band, "a band > 0 log10 units (inf: none)")
        self.dx, self.length_m, self.ridge, self.tau_s = float(dx), float(length_m), float(ridge), float(tau_s)
        self.value_band = float(value_band)
        self.reach = max(1, int(round(reach_m / dx)))
        off = np.arange(-self.reach, self.reach + 1) * self.dx  # cell minus sample, m
        g = np.exp(-0.5 * (off / self.length_m) ** 2)
        # factors of the moments in (p_i - p_c) = -off: weight, weight * d, weight * d^2
        factors = np.stack([g, -off * g, off**2 * g])
        self._f = np.concatenate([factors, np.zeros((3, 1))], axis=1)  # zero column: outside

    def estimate(self, samples: SampleView, window: Window, sigma2: float, prior_mean: float) -> GradientStats:
        """Plane fit and aged information per cell of ``window`` (module doc)."""
        if len(samples) == 0:
            zero = np.zeros(window.shape)
            base = stats_from_information(window, zero, zero, prior_mean)
            return GradientStats(base.window, base.mean, base.var, base.precision, zero, zero.copy(), prior_mean,
                                 zero.copy(), self.dx)
        cells = _per_cell(samples, self._age_weights(samples.t), samples.weight)
        a, _ = _factor_rows(self._f, window.iy, cells.iy, self.reach)  # (3, C, rows): y moments 0,1,2
        b, _ = _factor_rows(self._f, window.ix, cells.ix, self.reach)  # (3, C, cols): x moments 0,1,2
        an, az = a * cells.n[None, :, None], a * cells.z_sum[None, :, None]
        s0, sx, sy = an[0].T @ b[0], an[0].T @ b[1], an[1].T @ b[0]
        sxx, syy, sxy = an[0].T @ b[2], an[2].T @ b[0], an[1].T @ b[1]
        sz, szx, szy = az[0].T @ b[0], az[0].T @ b[1], az[1].T @ b[0]
        mean, gx, gy, known = _plane(s0, sx, sy, sxx, syy, sxy, sz, szx, szy, self.ridge * self.length_m**2)
        mean = np.where(known, np.maximum(mean, prior_mean), prior_mean)  # no estimate below the floor
        aged = (a[0] * cells.age_sum[:, None]).T @ b[0]
        fresh = self._freshness(cells, a[0], b[0], mean)
        precision = np.where(known, aged, 0.0) / sigma2
        with np.errstate(divide="ignore"):
            var = np.where(precision > 0, 1.0 / np.where(precision > 0, precision, 1.0), np.inf)
        return GradientStats(window, mean, var, precision, np.where(known, gx, 0.0), np.where(known, gy, 0.0),
                             prior_mean, fresh, self.dx)

    def _freshness(self, cells: "_Cells", a0: np.ndarray, b0: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """``max_i k_i(c) a_i v_i(c)`` per cell; ``v = exp(-((z_i - mu_c) / value_band)^2 / 2)`` (1 if no band).

        With a value band, a sample counts as a visit of a cell only if its value is near the
        cell's estimate: samples of another level taken close by (where contours converge) do not
        make this level's stretch look visited.
        """
        k = (a0 * cells.age_max[:, None])[:, :, None] * b0[:, None, :]  # (C, rows, cols)
        if math.isfinite(self.value_band):
            z = cells.z_sum / cells.n
            k = k * np.exp(-0.5 * ((z[:, None, None] - mean[None]) / self.value_band) ** 2)
        return np.max(k, axis=0)

    def _age_weights(self, t: np.ndarray) -> np.ndarray:
        """a_i = exp(-(t_now - t_i) / tau), t_now the newest of ``t`` (1 everywhere if tau = inf)."""
        if not math.isfinite(self.tau_s):
            return np.ones_like(t)
        return np.exp(-(t.max() - t) / self.tau_s)


@dataclass(frozen=True)
class _Cells:
    """Samples aggregated per cell (sampling points are cell centres, so the sums stay exact)."""

    iy: np.ndarray
    ix: np.ndarray
    n: np.ndarray        #: samples in the cell
    z_sum: np.ndarray    #: sum of their log10 values
    age_sum: np.ndarray  #: sum of their age weights a_i
    age_max: np.ndarray  #: the newest one's age weight


def _per_cell(samples: SampleView, age: np.ndarray, weight: np.ndarray | None = None) -> _Cells:
    """Group ``samples`` by cell: counts, sums of z and of the age weights, the largest age weight.

    With process-noise ``weight`` (:func:`~nbtrack.mapping.estimate.age_weight`, maps that forget)
    every sample counts with its weight: ``n`` and ``z_sum`` become weighted sums and the
    information ``age_sum`` sums ``weight * a_i`` (the freshness ``age_max`` is unchanged)."""
    key = samples.iy * (int(samples.ix.max()) + 1) + samples.ix
    uniq, first, inv = np.unique(key, return_index=True, return_inverse=True)
    k = uniq.size
    age_max = np.zeros(k)
    np.maximum.at(age_max, inv, age)
    if weight is None:
        return _Cells(samples.iy[first], samples.ix[first], np.bincount(inv, minlength=k).astype(float),
                      np.bincount(inv, samples.z, k), np.bincount(inv, age, k), age_max)
    return _Cells(samples.iy[first], samples.ix[first], np.bincount(inv, weight, k),
                  np.bincount(inv, weight * samples.z, k), np.bincount(inv, weight * age, k), age_max)


def _plane(s0, sx, sy, sxx, syy, sxy, sz, szx, szy, ridge_l2: float):
    """Weighted LS of ``z = mu + g . d`` from its moment sums (arrays); returns mu, gx, gy, known.

    Eliminates ``mu`` (centred moments), adds the ridge ``ridge_l2 * s0`` to the 2x2 normal
    matrix of the gradient and solves it in closed form.
    """
    known = s0 > MIN_WEIGHT
    w = np.where(known, s0, 1.0)
    mx, my, mz = sx / w, sy / w, sz / w
    cxx = sxx - sx * mx + ridge_l2 * w
    cyy = syy - sy * my + ridge_l2 * w
    cxy = sxy - sx * my
    bx, by = szx - sx * mz, szy - sy * mz
    det = cxx * cyy - cxy**2
    gx = (cyy * bx - cxy * by) / det
    gy = (cxx * by - cxy * bx) / det
    return mz - gx * mx - gy * my, gx, gy, known
