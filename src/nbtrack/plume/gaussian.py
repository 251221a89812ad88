"""The embedded default plume: a steady Gaussian plume with a gently curving centreline.

The paper's plume (Fig. 1) came from SCIPUFF, which nbtrack does not ship; SPEC
decision 10 replaces it with a steady Gaussian plume of a continuous point source:

.. math::

    C(s, n, z) = \\frac{Q}{2 \\pi u \\sigma_y \\sigma_z}
                 \\exp\\left(-\\frac{n^2}{2 \\sigma_y^2}\\right)
                 \\left[\\exp\\left(-\\frac{(z - H)^2}{2 \\sigma_z^2}\\right)
                      + \\exp\\left(-\\frac{(z + H)^2}{2 \\sigma_z^2}\\right)\\right]

(kg m-3), with the second exponential the image source that reflects the plume at
the ground. ``s`` is the downwind distance along the centreline and ``n`` the
crosswind offset from it (m), ``Q`` the source strength (kg s-1), ``u`` the wind
speed (m s-1), ``H`` the release height and ``z`` the receptor height (m).
``sigma_y(s)``, ``sigma_z(s)`` are Briggs' rural (open-country) dispersion
coefficients for the Pasquill-Gifford stability classes A-F (Briggs 1973, as
tabulated e.g. in Seinfeld & Pandis, *Atmospheric Chemistry and Physics*, Table 18.3).
They are fitted for 100 m < s < 10 km and are used unchanged outside that range.

The centreline is not straight: the transport direction turns at a constant rate
(``turn_rate``, degrees per km downwind), so the centreline is a circular arc and
``(s, n)`` are the arc length and the signed distance from the arc. Upwind of the
source (``s <= 0``) the concentration is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .field import Field

#: Pasquill-Gifford stability classes, A (very unstable) .. F (stable).
STABILITY_CLASSES = ("A", "B", "C", "D", "E", "F")

# Briggs rural coefficients: sigma = a * s * (1 + b * s) ** p, s in m.
# Per class: ((a_y, b_y, p_y), (a_z, b_z, p_z)).
_BRIGGS_RURAL = {
    "A": ((0.22, 1e-4, -0.5), (0.20, 0.0, 0.0)),
    "B": ((0.16, 1e-4, -0.5), (0.12, 0.0, 0.0)),
    "C": ((0.11, 1e-4, -0.5), (0.08, 2e-4, -0.5)),
    "D": ((0.08, 1e-4, -0.5), (0.06, 1.5e-3, -0.5)),
    "E": ((0.06, 1e-4, -0.5), (0.03, 3e-4, -1.0)),
    "F": ((0.04, 1e-4, -0.5), (0.016, 3e-4, -1.0)),
}

#: The paper's work area: 10 km x 10 km in 10 m cells (1000 x 1000), origin at a corner.
DEFAULT_GRID = Grid.from_extent(0.0, 10_000.0, 0.0, 10_000.0, 10.0)

#: Where the UAVs of the default scenario start, ``(xmin, xmax, ymin, ymax)`` in m:
#: a corner upwind of the default source, where the concentration is zero (< 1e-8 kg m-3).
DEFAULT_START_AREA = (500.0, 1000.0, 500.0, 1000.0)


def _check_stability(stability: str) -> str:
    """Upper-cased class letter, or InputError."""
    cls = str(stability).strip().upper()
    if cls not in _BRIGGS_RURAL:
        raise InputError("stability", stability, "a Pasquill-Gifford class A, B, C, D, E or F")
    return cls


def briggs_sigmas(s, stability: str) -> tuple[np.ndarray, np.ndarray]:
    """Briggs rural dispersion coefficients ``(sigma_y, sigma_z)`` in m at downwind distance ``s`` (m).

    ``s`` must be > 0 (an array or scalar); ``stability`` is the class letter A-F.
    """
    (ay, by, py), (az, bz, pz) = _BRIGGS_RURAL[_check_stability(stability)]
    s = np.asarray(s, dtype=float)
    sigma_y = ay * s * (1.0 + by * s) ** py
    sigma_z = az * s * (1.0 + bz * s) ** pz
    return sigma_y, sigma_z


def gaussian_plume(s, n, z, *, strength: float, wind_speed: float, source_height: float,
                   stability: str) -> np.ndarray:
    """Concentration (kg m-3) of a straight Gaussian plume with ground reflection.

    Parameters
    ----------
    s, n, z:
        Downwind distance, crosswind offset and height above ground of the receptor, m
        (arrays that broadcast). Where ``s <= 0`` (upwind) the result is 0.
    strength:
        Source strength Q, kg s-1.
    wind_speed:
        Wind speed u, m s-1.
    source_height:
        Effective release height H, m.
    stability:
        Pasquill-Gifford class A-F (Briggs rural coefficients).
    """
    s, n, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (s, n, z)))
    downwind = s > 0
    sigma_y, sigma_z = briggs_sigmas(np.where(downwind, s, 1.0), stability)
    with np.errstate(under="ignore"):
        crosswind = np.exp(-0.5 * (n / sigma_y) ** 2)
        vertical = (np.exp(-0.5 * ((z - source_height) / sigma_z) ** 2)
                    + np.exp(-0.5 * ((z + source_height) / sigma_z) ** 2))  # image source
        c = strength / (2.0 * np.pi * wind_speed * sigma_y * sigma_z) * crosswind * vertical
    return np.where(downwind, c, 0.0)


@dataclass(frozen=True)
class GaussianPlume:
    """A steady point-source plume over the work area whose centreline turns gently.

    Attributes
    ----------
    source_x, source_y:
        Source position, m (work-area coordinates).
    source_height:
        Effective release height H, m (a near-ground source: a few metres).
    strength:
        Source strength Q, kg s-1.
    wind_speed:
        Wind speed u, m s-1 (uniform with height; the plume's transport speed).
    wind_direction:
        Meteorological wind direction at the source, degrees clockwise from north (+y):
        the direction the wind blows *from* (225 = from the south-west, towards +x, +y).
    turn_rate:
        How fast the transport direction turns with downwind distance, degrees per km;
        positive turns counter-clockwise (to the left, seen downwind), 0 is a straight plume.
    stability:
        Pasquill-Gifford class, A (very unstable) .. F (stable).
    receptor_height:
        Height above ground at which the field is evaluated, m (0 = ground level).
    """

    source_x: float = 1000.0
    source_y: float = 1000.0
    source_height: float = 10.0
    strength: float = 1.5
    wind_speed: float = 3.0
    wind_direction: float = 245.0
    turn_rate: float = 4.0
    stability: str = "B"
    receptor_height: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "stability", _check_stability(self.stability))
        for name, allowed in (("source_x", None), ("source_y", None), ("wind_direction", None),
                              ("turn_rate", None), ("source_height", ">= 0"),
                              ("receptor_height", ">= 0"), ("strength", "> 0"),
                              ("wind_speed", "> 0")):
            v = getattr(self, name)
            ok = np.isfinite(v) and (allowed is None or (v >= 0 if allowed == ">= 0" else v > 0))
            if not ok:
                raise InputError(f"plume.{name}", v, f"a finite number {allowed or ''}".strip())
        if abs(self.turn_rate) > 90.0:
            raise InputError("plume.turn_rate", self.turn_rate, "a gentle turn, |rate| <= 90 deg/km")

    # --- geometry ---------------------------------------------------------------
    @property
    def transport_angle(self) -> float:
        """Direction the plume travels at the source, radians counter-clockwise from +x."""
        return np.deg2rad(270.0 - self.wind_direction)

    def plume_coordinates(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Downwind arc length ``s`` and crosswind offset ``n`` (m, left positive) of points ``(x, y)``.

        The centreline leaves the source along :attr:`transport_angle` and turns at
        ``turn_rate``: a circular arc of radius ``R = 1 / |kappa|``. ``s`` is the arc
        length to the foot of the point on the arc (negative upwind) and ``n`` the
        distance to the arc, positive on the left of the direction of travel.
        """
        dx = np.asarray(x, dtype=float) - self.source_x
        dy = np.asarray(y, dtype=float) - self.source_y
        th = self.transport_angle
        tx, ty = np.cos(th), np.sin(th)          # unit tangent at the source
        lx, ly = -ty, tx                         # unit left normal
        kappa = np.deg2rad(self.turn_rate) / 1000.0  # rad m-1
        if kappa == 0.0:
            return dx * tx + dy * ty, dx * lx + dy * ly
        sign = np.sign(kappa)
        radius = 1.0 / abs(kappa)
        ax, ay = -sign * radius * lx, -sign * radius * ly   # source minus the arc's centre
        px, py = dx + ax, dy + ay                           # point minus the arc's centre
        phi = np.arctan2(ax * py - ay * px, ax * px + ay * py)  # angle swept from the source
        return sign * radius * phi, sign * (radius - np.hypot(px, py))

    # --- concentration ------------------------------------------------------------
    def concentration(self, x, y) -> np.ndarray:
        """Concentration (kg m-3) at the work-area points ``(x, y)`` (m), vectorised."""
        s, n = self.plume_coordinates(x, y)
        return gaussian_plume(s, n, self.receptor_height, strength=self.strength,
                              wind_speed=self.wind_speed, source_height=self.source_height,
                              stability=self.stability)

    def field(self, grid: Grid = DEFAULT_GRID) -> Field:
        """The plume sampled at the cell centres of ``grid``."""
        xx, yy = np.meshgrid(grid.x, grid.y)
        return Field(grid, self.concentration(xx, yy), self.describe())

    def describe(self) -> str:
        """One line naming the model and its parameters."""
        return (
            f"Gaussian plume (Briggs rural, class {self.stability}): Q = {self.strength:g} kg/s at "
            f"({self.source_x:g} m, {self.source_y:g} m), H = {self.source_height:g} m; wind "
            f"{self.wind_speed:g} m/s from {self.wind_direction:g} deg, turning "
            f"{self.turn_rate:g} deg/km; receptor at z = {self.receptor_height:g} m"
        )


#: The parameters of the embedded default plume (SPEC decision 10).
DEFAULT_PLUME = GaussianPlume()


def default_plume() -> Field:
    """The embedded default field: :data:`DEFAULT_PLUME` on :data:`DEFAULT_GRID` (10 km x 10 km, 10 m)."""
    return DEFAULT_PLUME.field(DEFAULT_GRID)


def start_positions(n: int = 3, area: tuple[float, float, float, float] = DEFAULT_START_AREA,
                    spacing: float = 100.0) -> np.ndarray:
    """``n`` start positions (m), shape ``(n, 2)``, on a square lattice inside ``area``.

    The lattice has ``spacing`` m between neighbours and fills ``area = (xmin, xmax,
    ymin, ymax)`` row by row from its lower-left corner. Raises InputError if ``n``
    positions do not fit.
    """
    if int(n) != n or n < 1:
        raise InputError("n", n, "an integer number of vehicles >= 1")
    xmin, xmax, ymin, ymax = area
    cols = int(np.floor((xmax - xmin) / spacing)) + 1
    rows = int(np.floor((ymax - ymin) / spacing)) + 1
    if cols < 1 or rows < 1 or cols * rows < n:
        raise InputError("n", n, f"at most {max(cols, 0) * max(rows, 0)} vehicles in start area "
                         f"{area} at {spacing:g} m spacing")
    k = np.arange(int(n))
    return np.column_stack((xmin + spacing * (k % cols), ymin + spacing * (k // cols))).astype(float)


#: Start positions (m) of the paper's three UAVs on the default plume, shape (3, 2).
DEFAULT_START = start_positions(3)
DEFAULT_START.setflags(write=False)
