"""A map in the plume's frame: samples re-projected with the wind they were taken in (issue 16).

A plume in a wind that turns and strengthens slowly is, to a first approximation, the steady
plume of the wind *now*: the same shape about the source, turned with the wind and diluted by
its speed (the Gaussian plume's concentration at a fixed downwind distance scales as ``1/u``).
So a sample taken at ``p`` m and time ``t_s`` in the wind ``(phi_s, u_s)`` (direction the wind
blows *from*, degrees clockwise from north; speed m/s) says about the plume at a later time, in
the wind ``(phi, u)``, what a sample at ``p'`` would::

    p' = s + R(phi_s - phi) (p - s)                 (R(a): rotation by a, counter-clockwise)
    z' = z + log10(u_s / u)                          (with dilution; z in log10 kg m-3)

``s`` is the source, a stated assumption of the frame (the field's source by default,
``sampling.frame_source``). The plume's axis points to ``270 deg - phi`` from +x, so a wind
veering clockwise by ``d phi`` turns the plume clockwise by ``d phi``: ``R(-d phi)``. A steady
wind gives ``p' = p``, ``z' = z`` exactly (the ground frame).

Why the current wind and not the wind of the release time (``t - r/u``; the puff train curves):
the plume at distance ``r`` points along the mean wind over its travel, ``phi(t - r/2u)`` for a
wind veering at a constant rate, so the *change* between ``t_s`` and ``t`` at that distance is
``phi(t - r/2u) - phi(t_s - r/2u) = phi(t) - phi(t_s)``: the curvature cancels while the veering
rate is constant, and where it changes the process noise covers the difference. The current
wind needs no wind history (only the sample's own record), so the projection of a sample is a
function of its record and the reference wind alone and merging stays a union of samples.

Winds are compared on a lattice (:data:`DIRECTION_STEP_DEG`, :data:`SPEED_STEP_DECADES`): the
rotation is the difference of the two directions' lattice indices times the step, the dilution
that of the speeds' (so a steady wind gives exactly the ground frame, and the error of the
lattice is at most one step: 0.05 deg, 9 m at 10 km from the source). A map's reference wind is
its newest sample's (:meth:`PlumeFrame.reference`), so it re-projects only when that crosses a
lattice step, and two maps holding the same samples project them identically whatever order
they received them in.

**The stability class** (``PlumeFrame.spread``, ``sampling.frame_stability``): a change of class
(B -> C) narrows the plume and raises its centreline, and no rotation represents it. A sample
that records the class measured with it (``wind_class``, the class index 0 = A) is taken in the
puffs released ``r / u_s`` before it at its downwind distance ``r``, i.e. under the class of the
release time ``t_s - r / u_s``; in the reference wind the puffs at ``r`` were released at
``t - r / u`` (the change travels down the plume as a front). Where the two classes differ the
sample is mapped by the similarity of the Gaussian plume at that distance::

    n' = n sigma_y,now(r) / sigma_y,then(r)                  (crosswind offset from the axis)
    z' = z + log10(f_now(r) / f_then(r)),   f = V(sigma_z) / (sigma_y sigma_z)

``V`` the vertical factor with the ground reflection at the frame's source and receptor heights
(the centreline's dilution). The class over time is the map's :class:`StabilityHistory`, a
function of its samples' records (time, class), so merging stays a union; the front's distance
is compared on a lattice of :data:`FRONT_STEP_M`. Samples without a class, nearer the source
than :data:`MIN_STABILITY_DISTANCE_M` downwind (upwind included) or at the floor value keep what
the rotation and the dilution gave them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError

#: The wind direction's lattice, degrees (0.05 deg moves a sample 10 km from the source by 9 m).
DIRECTION_STEP_DEG = 0.05
#: The wind speed's lattice, decades of m/s (0.001: 0.2 %, a tenth of the measurement noise sigma = 0.01).
SPEED_STEP_DECADES = 0.001
#: The stability front's lattice, m (12.5 s of its travel at 4 m/s).
FRONT_STEP_M = 50.0
#: Samples nearer the source than this (m, downwind) keep their class: the Briggs sigmas are fitted for
#: 100 m to 10 km, and nearer an elevated source the centreline's vertical factor is vanishingly small.
MIN_STABILITY_DISTANCE_M = 100.0

#: ``spread(r, k)``: the plume's ``(sigma_y, sigma_z)`` m at downwind distances ``r`` m (> 0) under class index ``k``.
Spread = Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class StabilityHistory:
    """The stability class over time as a set of samples recorded it (module doc): ``classes[0]``
    before ``times[0]``, ``classes[i]`` from ``times[i - 1]`` s on (``times``: the first sample of
    each later run of one class, in time order)."""

    times: tuple[float, ...]
    classes: tuple[int, ...]

    @classmethod
    def of(cls, t, klass) -> "StabilityHistory | None":
        """The history of samples at times ``t`` s with class indices ``klass`` (NaN: none recorded);
        None where no sample has a class. Depends on the set of samples only."""
        t, k = np.asarray(t, dtype=float), np.asarray(klass, dtype=float)
        ok = np.isfinite(k)
        if not ok.any():
            return None
        t, k = t[ok], k[ok]
        order = np.lexsort((k, t))
        t, k = t[order], k[order]
        start = np.flatnonzero(np.diff(k) != 0) + 1
        return cls(tuple(float(v) for v in t[start]), (int(k[0]),) + tuple(int(v) for v in k[start]))

    def at(self, tau) -> np.ndarray:
        """The class indices at times ``tau`` s."""
        return np.asarray(self.classes)[np.searchsorted(np.asarray(self.times, dtype=float), tau, side="right")]

    def agrees(self, t, klass) -> bool:
        """Whether samples at ``t`` s with classes ``klass`` leave this history as it is (each falls
        in a run of its own class, not on a run's first time)."""
        t, k = np.asarray(t, dtype=float), np.asarray(klass, dtype=float)
        ok = np.isfinite(k)
        t, k = t[ok], k[ok]
        return bool(np.array_equal(self.at(t), k) and not np.isin(t, self.times).any())


@dataclass(frozen=True)
class PlumeFrame:
    """Re-projection of samples to a reference wind about the source (module doc).

    ``source`` is ``(x, y)`` m; ``dilution`` shifts log10 values by ``log10(u_s / u)``; ``spread``
    (None: off) maps samples between stability classes, with the source's and the receptor's
    heights ``source_height``, ``receptor_height`` m in the centreline's dilution; ``reach_m``
    the farthest a sample can lie from the source (the front's lattice stops there).
    """

    source: tuple[float, float]
    dilution: bool = True
    spread: Spread | None = None
    source_height: float = 0.0
    receptor_height: float = 0.0
    reach_m: float = math.inf

    def __post_init__(self) -> None:
        sx, sy = self.source
        if not (math.isfinite(sx) and math.isfinite(sy)):
            raise InputError("sampling.frame_source", list(self.source), "a finite position [x, y] in m")

    def reference(self, direction_deg, speed, t: float | None = None,
                  history: StabilityHistory | None = None) -> tuple:
        """The wind ``(direction deg, speed m/s)`` as lattice indices (module doc); with the stability
        (``spread`` set, a ``history`` of more than one class and the reference time ``t`` s) also the
        history and each class change's front distance ``(t - change) u`` on :data:`FRONT_STEP_M`."""
        ref = (int(np.rint(float(direction_deg) / DIRECTION_STEP_DEG)),
               int(np.rint(math.log10(float(speed)) / SPEED_STEP_DECADES)))
        if self.spread is None or history is None or len(history.classes) < 2 or t is None:
            return ref
        cap = math.ceil(self.reach_m / FRONT_STEP_M) + 1 if math.isfinite(self.reach_m) else None
        fronts = []
        for change in history.times:
            k = max(math.floor((float(t) - change) * float(speed) / FRONT_STEP_M), -1)
            fronts.append(k if cap is None else min(k, cap))
        return ref + (history, tuple(fronts))

    def project(self, x, y, z, wind_dir, wind_speed, ref: tuple, floor_log10: float = -math.inf,
                t=None, wind_class=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples at ``(x, y)`` m with log10 values ``z``, taken at times ``t`` s in the winds
        ``wind_dir`` (deg), ``wind_speed`` (m/s) and classes ``wind_class`` (index, NaN: none), as
        seen in the reference wind ``ref`` (:meth:`reference`): ``(x', y', z')``. Values at or below
        ``floor_log10`` (no plume) stay as they are; the class matters only where ``ref`` carries a
        history (module doc)."""
        x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
        k_dir = np.rint(np.asarray(wind_dir, dtype=float) / DIRECTION_STEP_DEG)
        a = np.deg2rad((k_dir - ref[0]) * DIRECTION_STEP_DEG)
        c, s = np.cos(a), np.sin(a)
        sx, sy = self.source
        dx, dy = x - sx, y - sy
        turned = a != 0.0  # the same wind (on the lattice): exactly where taken
        px, py = np.where(turned, sx + c * dx - s * dy, x), np.where(turned, sy + s * dx + c * dy, y)
        if self.dilution:
            k_speed = np.rint(np.log10(np.asarray(wind_speed, dtype=float)) / SPEED_STEP_DECADES)
            shift = (k_speed - ref[1]) * SPEED_STEP_DECADES
            pz = np.where(z <= floor_log10, z, np.maximum(z + shift, floor_log10))
        else:
            pz = z.copy()
        if len(ref) == 4 and t is not None and wind_class is not None:
            px, py, pz = self._restabilise(px, py, pz, z > floor_log10, t, wind_speed, wind_class, ref, floor_log10)
        return px, py, pz

    def _restabilise(self, px, py, pz, above, t, wind_speed, wind_class, ref, floor_log10):
        """The stability step of :meth:`project` (module doc) on the turned samples ``(px, py, pz)``."""
        history, fronts = ref[2], ref[3]
        a = np.deg2rad(270.0 - ref[0] * DIRECTION_STEP_DEG)  # the reference plume axis from +x
        ex, ey = math.cos(a), math.sin(a)
        dx, dy = px - self.source[0], py - self.source[1]
        r, n = dx * ex + dy * ey, dy * ex - dx * ey  # downwind distance, crosswind offset, m
        t, u = np.broadcast_to(np.asarray(t, dtype=float), r.shape), np.broadcast_to(np.asarray(wind_speed, dtype=float), r.shape)
        recorded = np.isfinite(np.broadcast_to(np.asarray(wind_class, dtype=float), r.shape))
        then = history.at(t - r / u)
        now = np.asarray(history.classes)[(np.asarray(fronts, dtype=float)[None, :] * FRONT_STEP_M
                                           >= r[:, None]).sum(axis=1)]
        moved = np.flatnonzero(recorded & (r >= MIN_STABILITY_DISTANCE_M) & (then != now))
        if not moved.size:
            return px, py, pz
        rm = r[moved]
        sy0, sz0, sy1, sz1 = (np.empty_like(rm) for _ in range(4))
        for classes, sy, sz in ((then[moved], sy0, sz0), (now[moved], sy1, sz1)):
            for k in np.unique(classes):
                sel = classes == k
                sy[sel], sz[sel] = self.spread(rm[sel], int(k))
        px, py, pz = px.copy(), py.copy(), pz.copy()
        nm = n[moved] * (sy1 / sy0)
        px[moved] = self.source[0] + rm * ex - nm * ey
        py[moved] = self.source[1] + rm * ey + nm * ex
        shift = (self._log_centreline(sy1, sz1) - self._log_centreline(sy0, sz0)) / math.log(10.0)
        lifted = above[moved]
        pz[moved] = np.where(lifted, np.maximum(pz[moved] + shift, floor_log10), pz[moved])
        return px, py, pz

    def _log_centreline(self, sigma_y, sigma_z) -> np.ndarray:
        """The natural log of the Gaussian plume's centreline factor ``V(sigma_z) / (sigma_y sigma_z)``
        (``V``: the vertical factor with the ground reflection), m^-2."""
        h, zr = self.source_height, self.receptor_height
        log_v = np.logaddexp(-0.5 * ((zr - h) / sigma_z) ** 2, -0.5 * ((zr + h) / sigma_z) ** 2)
        return log_v - np.log(sigma_y) - np.log(sigma_z)
