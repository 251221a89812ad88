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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

#: The wind direction's lattice, degrees (0.05 deg moves a sample 10 km from the source by 9 m).
DIRECTION_STEP_DEG = 0.05
#: The wind speed's lattice, decades of m/s (0.001: 0.2 %, a tenth of the measurement noise sigma = 0.01).
SPEED_STEP_DECADES = 0.001


@dataclass(frozen=True)
class PlumeFrame:
    """Re-projection of samples to a reference wind about the source (module doc).

    ``source`` is ``(x, y)`` m; ``dilution`` shifts log10 values by ``log10(u_s / u)``.
    """

    source: tuple[float, float]
    dilution: bool = True

    def __post_init__(self) -> None:
        sx, sy = self.source
        if not (math.isfinite(sx) and math.isfinite(sy)):
            raise InputError("sampling.frame_source", list(self.source), "a finite position [x, y] in m")

    @staticmethod
    def reference(direction_deg, speed) -> tuple[int, int]:
        """The wind ``(direction deg, speed m/s)`` as lattice indices (module doc)."""
        return (int(np.rint(float(direction_deg) / DIRECTION_STEP_DEG)),
                int(np.rint(math.log10(float(speed)) / SPEED_STEP_DECADES)))

    def project(self, x, y, z, wind_dir, wind_speed, ref: tuple[int, int],
                floor_log10: float = -math.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples at ``(x, y)`` m with log10 values ``z``, taken in the winds ``wind_dir`` (deg)
        and ``wind_speed`` (m/s), as seen in the reference wind ``ref`` (:meth:`reference`):
        ``(x', y', z')``. Values at or below ``floor_log10`` (no plume) stay as they are."""
        x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
        k_dir = np.rint(np.asarray(wind_dir, dtype=float) / DIRECTION_STEP_DEG)
        a = np.deg2rad((k_dir - ref[0]) * DIRECTION_STEP_DEG)
        c, s = np.cos(a), np.sin(a)
        sx, sy = self.source
        dx, dy = x - sx, y - sy
        turned = a != 0.0  # the same wind (on the lattice): exactly where taken
        px, py = np.where(turned, sx + c * dx - s * dy, x), np.where(turned, sy + s * dx + c * dy, y)
        if not self.dilution:
            return px, py, z.copy()
        k_speed = np.rint(np.log10(np.asarray(wind_speed, dtype=float)) / SPEED_STEP_DECADES)
        shift = (k_speed - ref[1]) * SPEED_STEP_DECADES
        return px, py, np.where(z <= floor_log10, z, np.maximum(z + shift, floor_log10))
