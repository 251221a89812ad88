"""The embedded dynamic plume: a Gaussian puff model in a time-varying wind (issue 16).

A point source at ``(x_s, y_s, H)`` releases a puff every ``Δ`` s of field time, at
``τ_k = k Δ`` (k any integer), carrying the mass emitted over ``(τ_k - Δ, τ_k]``::

    M_k = ∫ Q(t) dt over (τ_k - Δ, τ_k]                (kg; Q: the source schedule, a step)

The wind is uniform in space and changes in time (:class:`nbtrack.config.Puff`: direction and
speed piecewise linear or stepped between schedule points, stability a step). A puff moves with
it and spreads with the Briggs rural sigmas of its travel distance (:func:`briggs_sigmas`, the
steady plume's, with the stability class in force at its release)::

    X_k(t) = (x_s, y_s) + ∫_{τ_k}^{t} u(t') (cos a(t'), sin a(t')) dt'     a = 270° - direction
    s_k(t) = ∫_{τ_k}^{t} u(t') dt'                                         (travel distance)
    C(x, y, z, t) = Σ_k M_k / ((2π)^{3/2} σ_y,k² σ_z,k) exp(-|(x, y) - X_k|² / (2 σ_y,k²))
                    [exp(-(z - H)² / (2 σ_z,k²)) + exp(-(z + H)² / (2 σ_z,k²))]    (ground reflection)

with ``σ_x = σ_y`` (the along-wind spread of a puff taken equal to the crosswind one) and
``s_k`` clipped below at :data:`MIN_TRAVEL_M`. In a constant wind the sum approaches the steady
Gaussian plume (:func:`nbtrack.plume.gaussian.gaussian_plume`) once the puffs overlap
(``u Δ`` well below ``σ_y``). The integrals are the trapezoid rule on the release lattice
(exact for a constant wind; within one ``Δ`` of a stepped change).

Puffs that can no longer reach the work area are dropped: a puff whose travel distance is beyond
:attr:`PuffField.max_travel` (where even its displacement plus ``N_SIGMA`` sigma cannot reach the
farthest corner) is not made, and a puff whose ``N_SIGMA``-sigma box misses the area is culled.
Points are evaluated directly (``at``); a whole frame (``frame(t)``) uses the separability of
each puff's Gaussian in x and y: one matrix product ``G_y^T diag(A) G_x``.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..config import Puff
from ..errors import InputError
from ..grid import Grid
from .field import Field
from .gaussian import STABILITY_CLASSES, briggs_sigmas

#: A puff's travel distance is clipped below at this (m) for its sigmas (a fresh puff is not a point).
MIN_TRAVEL_M = 1.0
#: Puffs count out to this many sigma (exp(-N^2 / 2) = 3.7e-6 of a puff's peak at 5).
N_SIGMA = 5.0
#: Whole frames kept by :meth:`PuffField.frame` (metrics and figures ask for the same times again).
CACHED_FRAMES = 4


@dataclass(frozen=True)
class Puffs:
    """The puffs alive at one field time: centre ``(x, y)`` m, ``sigma_y``, ``sigma_z`` m, ``mass``
    kg, ``travel`` m and release time ``released`` s; one entry per puff (arrays of one length)."""

    x: np.ndarray
    y: np.ndarray
    sigma_y: np.ndarray
    sigma_z: np.ndarray
    mass: np.ndarray
    travel: np.ndarray
    released: np.ndarray

    def take(self, keep: np.ndarray) -> "Puffs":
        return Puffs(*(getattr(self, f)[keep] for f in self.__dataclass_fields__))

    def __len__(self) -> int:
        return int(self.x.size)


class PuffField:
    """The Gaussian puff model of ``config`` (:class:`nbtrack.config.Puff`) as a field in time
    (:class:`nbtrack.plume.PlumeField`, unbounded span; module doc)."""

    is_dynamic = True

    def __init__(self, config: Puff = Puff()):
        if not isinstance(config, Puff):
            raise InputError("puff", type(config).__name__, "an nbtrack.config.Puff section")
        self.config = config
        c = config
        self.grid = Grid.from_extent(*c.extent, c.cell)
        self.georef = None
        self.notes = ()
        self.description = self.describe()
        w = c.wind
        self._wt = np.array([p.t for p in w])
        self._wdir = np.array([p.direction for p in w])
        self._wspeed = np.array([p.speed for p in w])
        self._wclass = np.array([STABILITY_CLASSES.index(p.stability) for p in w])
        self._st = np.array([p.t for p in c.source])
        self._sq = np.array([p.strength for p in c.source])
        # the emitted mass up to each source point (the step's integral), kg, from the first point
        self._smass = np.concatenate(([0.0], np.cumsum(self._sq[:-1] * np.diff(self._st))))
        self.max_travel = self._max_travel()
        self.max_age = self.max_travel / float(self._wspeed.min())
        self._frames: OrderedDict[float, Field] = OrderedDict()

    # --- the schedules ------------------------------------------------------------------------
    def wind(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wind at field times ``t`` s: direction (deg, from), speed (m/s), class index (0 = A)."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self._wt, t, side="right") - 1, 0, self._wt.size - 1)
        if self.config.wind_interpolation == "step":
            return self._wdir[i], self._wspeed[i], self._wclass[i]
        return np.interp(t, self._wt, self._wdir), np.interp(t, self._wt, self._wspeed), self._wclass[i]

    def strength(self, t) -> np.ndarray:
        """Source strength at field times ``t`` s, kg/s (a step; held before the first point)."""
        i = np.clip(np.searchsorted(self._st, np.asarray(t, dtype=float), side="right") - 1, 0, self._st.size - 1)
        return self._sq[i]

    def emitted(self, t) -> np.ndarray:
        """Mass emitted from the first source point's time to field time ``t`` s, kg (negative before it)."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self._st, t, side="right") - 1, 0, self._st.size - 1)
        return self._smass[i] + self._sq[i] * (t - self._st[i])

    # --- the puffs ------------------------------------------------------------------------------
    def puffs(self, t: float) -> Puffs:
        """The puffs at field time ``t`` s that can reach the work area (module doc)."""
        c, dt = self.config, self.config.release_interval
        t = float(t)
        k_hi = int(np.floor(t / dt + 1e-9))
        k = np.arange(k_hi - int(np.ceil(self.max_age / dt)) - 1, k_hi + 1)
        tau = k * dt
        lattice = np.append(tau, t)  # release times, then now
        direction, speed, cls = self.wind(lattice)
        a = np.deg2rad(270.0 - direction)
        vx, vy = speed * np.cos(a), speed * np.sin(a)
        # the integrals from each release time to t: trapezoid on the lattice, summed backwards
        h = np.diff(lattice)
        seg = [0.5 * h * (v[:-1] + v[1:]) for v in (vx, vy, speed)]
        dx, dy, travel = (np.cumsum(s[::-1])[::-1] for s in seg)
        mass = self.emitted(tau) - self.emitted(tau - dt)
        keep = (travel <= self.max_travel) & (mass > 0)
        p = self._spread(c.source_x + dx[keep], c.source_y + dy[keep], travel[keep], cls[:-1][keep],
                         mass[keep], tau[keep])
        g = self.grid
        reach = N_SIGMA * p.sigma_y
        inside = ((p.x + reach >= g.xmin) & (p.x - reach <= g.xmax)
                  & (p.y + reach >= g.ymin) & (p.y - reach <= g.ymax))
        return p.take(inside)

    def _spread(self, x, y, travel, cls, mass, released) -> Puffs:
        """Briggs sigmas of each puff's travel distance under its release's class."""
        sy, sz = np.empty_like(travel), np.empty_like(travel)
        s = np.maximum(travel, MIN_TRAVEL_M)
        for ci in np.unique(cls):
            sel = cls == ci
            sy[sel], sz[sel] = briggs_sigmas(s[sel], STABILITY_CLASSES[int(ci)])
        return Puffs(x, y, sy, sz, mass, travel, released)

    def _amplitude(self, p: Puffs) -> np.ndarray:
        """Each puff's peak ground-level concentration factor, kg m-3 (with the image source)."""
        c = self.config
        z, hgt = c.receptor_height, c.source_height
        with np.errstate(under="ignore"):
            vertical = (np.exp(-0.5 * ((z - hgt) / p.sigma_z) ** 2) + np.exp(-0.5 * ((z + hgt) / p.sigma_z) ** 2))
        return p.mass / ((2.0 * np.pi) ** 1.5 * p.sigma_y**2 * p.sigma_z) * vertical

    # --- the PlumeField protocol ---------------------------------------------------------------
    @property
    def span(self) -> None:
        """Unbounded: the model is defined at every field time."""
        return None

    def at(self, x, y, t=None) -> np.ndarray:
        """Concentration (kg m-3) at points ``(x, y)`` m and field times ``t`` s (broadcast; ``None``
        = 0), summed directly over the puffs."""
        x, y, t = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, 0.0 if t is None else t)))
        if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(t).all()):
            raise InputError("(x, y, t)", "non-finite values", "finite positions in m and times in s")
        out = np.zeros(x.shape)
        for ti in np.unique(t):
            sel = t == ti
            p = self.puffs(float(ti))
            if not len(p):
                continue
            amp = self._amplitude(p)
            r2 = (x[sel][:, None] - p.x) ** 2 + (y[sel][:, None] - p.y) ** 2
            with np.errstate(under="ignore"):
                out[sel] = np.exp(-0.5 * r2 / p.sigma_y**2) @ amp
        return out if out.ndim else out[()]

    def frame(self, t: float | None = None) -> Field:
        """The whole-grid truth at field time ``t`` s (default 0): ``G_y^T diag(A) G_x`` (module doc)."""
        t = 0.0 if t is None else float(t)
        f = self._frames.get(t)
        if f is None:
            f = Field(self.grid, self.grid_values(t), f"{self.description} [t = {t:g} s]")
            self._frames[t] = f
            while len(self._frames) > CACHED_FRAMES:
                self._frames.popitem(last=False)
        return f

    def grid_values(self, t: float, column: bool = False) -> np.ndarray:
        """The concentration (kg m-3) on the grid's cell centres at field time ``t`` s, (ny, nx);
        ``column=True``: the vertical integral over z >= 0 instead (kg m-2, what mass conservation sums)."""
        p, g = self.puffs(t), self.grid
        if not len(p):
            return np.zeros(g.shape)
        amp = p.mass / (2.0 * np.pi * p.sigma_y**2) if column else self._amplitude(p)
        inv = -0.5 / p.sigma_y**2
        with np.errstate(under="ignore"):
            gx = np.exp(inv[:, None] * (g.x[None, :] - p.x[:, None]) ** 2)
            gy = np.exp(inv[:, None] * (g.y[None, :] - p.y[:, None]) ** 2)
        return gy.T @ (amp[:, None] * gx)

    def fingerprint(self) -> str:
        """SHA-256 of the model's parameters (the field is a function of them)."""
        return hashlib.sha256(json.dumps(self.config.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()

    def _max_travel(self) -> float:
        """Travel distance (m) beyond which a puff of any scheduled class cannot reach the area:
        ``s - N_SIGMA sigma_y(s)`` beyond the farthest corner's distance from the source."""
        c, g = self.config, self.grid
        far = max(np.hypot(xc - c.source_x, yc - c.source_y) for xc in (g.xmin, g.xmax) for yc in (g.ymin, g.ymax))
        s = np.geomspace(1.0, 1e7, 4000)
        worst = 0.0
        for ci in np.unique(self._wclass):
            sy, _ = briggs_sigmas(s, STABILITY_CLASSES[int(ci)])
            reach = np.flatnonzero(s - N_SIGMA * sy <= far)  # distances from which a puff may still reach
            worst = max(worst, s[min(reach[-1] + 1, s.size - 1)] if reach.size else s[0])
        return float(worst)

    def describe(self) -> str:
        c = self.config
        w0, w1 = c.wind[0], c.wind[-1]
        return (f"Gaussian puff model (Briggs rural): source at ({c.source_x:g} m, {c.source_y:g} m), "
                f"H = {c.source_height:g} m, {len(c.source)} source point(s), a puff every "
                f"{c.release_interval:g} s; wind {w0.speed:g} m/s from {w0.direction:g} deg class {w0.stability}"
                + (f" -> {w1.speed:g} m/s from {w1.direction:g} deg class {w1.stability} "
                   f"({c.wind_interpolation}, {len(c.wind)} points)" if len(c.wind) > 1 else "")
                + f"; receptor at z = {c.receptor_height:g} m")

    def __repr__(self) -> str:
        return f"PuffField({self.description!r})"
