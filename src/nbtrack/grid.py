"""A regular grid of square cells over a rectangular work area (metres).

The grid is the common geometry of the plume field, the vehicles' maps and the
reconstruction. Cell ``(iy, ix)`` has its centre at ``(x0 + ix*dx, y0 + iy*dx)``;
arrays over a grid are indexed ``[iy, ix]`` (rows are y), as in CF/NetCDF files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class Grid:
    """Regular grid of square cells.

    Attributes
    ----------
    x0, y0:
        Centre of the first cell, m.
    dx:
        Cell edge length, m (the paper uses 10 m).
    nx, ny:
        Number of cells along x and y.
    """

    x0: float
    y0: float
    dx: float
    nx: int
    ny: int

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dx) and self.dx > 0):
            raise InputError("grid.dx", self.dx, "a finite cell size > 0 m")
        for name in ("nx", "ny"):
            n = getattr(self, name)
            if int(n) != n or n < 2:
                raise InputError(f"grid.{name}", n, "an integer number of cells >= 2")
        for name in ("x0", "y0"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"grid.{name}", getattr(self, name), "a finite coordinate in m")

    @classmethod
    def from_extent(cls, xmin: float, xmax: float, ymin: float, ymax: float, dx: float) -> "Grid":
        """Grid whose cells tile ``[xmin, xmax] x [ymin, ymax]`` (edges, m) with cells of ``dx`` m."""
        if not xmax > xmin:
            raise InputError("xmax", xmax, f"> xmin = {xmin} m")
        if not ymax > ymin:
            raise InputError("ymax", ymax, f"> ymin = {ymin} m")
        nx = int(round((xmax - xmin) / dx))
        ny = int(round((ymax - ymin) / dx))
        return cls(xmin + dx / 2, ymin + dx / 2, float(dx), nx, ny)

    # --- geometry -------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        """Cell-centre x coordinates, m, shape (nx,)."""
        return self.x0 + self.dx * np.arange(self.nx)

    @property
    def y(self) -> np.ndarray:
        """Cell-centre y coordinates, m, shape (ny,)."""
        return self.y0 + self.dx * np.arange(self.ny)

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape ``(ny, nx)``."""
        return (self.ny, self.nx)

    @property
    def xmin(self) -> float:
        return self.x0 - self.dx / 2

    @property
    def ymin(self) -> float:
        return self.y0 - self.dx / 2

    @property
    def xmax(self) -> float:
        return self.x0 + self.dx * (self.nx - 0.5)

    @property
    def ymax(self) -> float:
        return self.y0 + self.dx * (self.ny - 0.5)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """Outer edges ``(xmin, xmax, ymin, ymax)``, m (matplotlib's ``extent``)."""
        return (self.xmin, self.xmax, self.ymin, self.ymax)

    def contains(self, x, y) -> np.ndarray:
        """True where the point ``(x, y)`` (m) lies inside the work area."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        return (x >= self.xmin) & (x <= self.xmax) & (y >= self.ymin) & (y <= self.ymax)

    def cell_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(iy, ix)`` of the cell containing ``(x, y)``; clipped to the grid."""
        ix = np.floor((np.asarray(x, dtype=float) - self.xmin) / self.dx).astype(np.int64)
        iy = np.floor((np.asarray(y, dtype=float) - self.ymin) / self.dx).astype(np.int64)
        return np.clip(iy, 0, self.ny - 1), np.clip(ix, 0, self.nx - 1)

    def centre_of(self, iy, ix) -> tuple[np.ndarray, np.ndarray]:
        """Centre ``(x, y)`` in m of cell ``(iy, ix)``."""
        return self.x0 + self.dx * np.asarray(ix), self.y0 + self.dx * np.asarray(iy)

    def flat_index(self, iy, ix) -> np.ndarray:
        """Row-major flat index of cell ``(iy, ix)``."""
        return np.asarray(iy, dtype=np.int64) * self.nx + np.asarray(ix, dtype=np.int64)

    @property
    def bounds(self) -> "Bounds":
        """The work area's outer edges as :class:`Bounds`."""
        return Bounds(self.xmin, self.xmax, self.ymin, self.ymax)


@dataclass(frozen=True)
class Bounds:
    """A rectangular work area ``[xmin, xmax] x [ymin, ymax]``, m (the Big-M bounds of the MILP, SPEC 8)."""

    xmin: float = 0.0
    xmax: float = 10000.0
    ymin: float = 0.0
    ymax: float = 10000.0

    def __post_init__(self) -> None:
        for name in ("xmin", "xmax", "ymin", "ymax"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
                raise InputError(f"area.{name}", v, "a finite coordinate in m")
        if not self.xmax > self.xmin:
            raise InputError("area.xmax", self.xmax, f"> area.xmin = {self.xmin} m")
        if not self.ymax > self.ymin:
            raise InputError("area.ymax", self.ymax, f"> area.ymin = {self.ymin} m")
