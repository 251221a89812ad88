"""A time-invariant concentration field on a regular grid (paper Sec. III-A, IV-A).

The field is the "true" plume the simulated UAVs sample: one ground-level
concentration in kg m-3 per grid cell, indexed ``[iy, ix]`` (rows are y), with
values given at the cell centres of a :class:`nbtrack.grid.Grid`.

:class:`PlumeField` is the protocol every true field follows, static or changing in time
(:mod:`nbtrack.plume.dynamic`): ``at(x, y, t)``, ``frame(t)``, ``span`` and ``is_dynamic``.
A static :class:`Field` ignores ``t``, is its own frame and has no span.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .geo import GeoRef

#: Floor (kg m-3) below which concentrations are clipped before taking log10 (SPEC decision 1).
LOG_FLOOR = 1e-12


@dataclass(frozen=True, eq=False)
class Field:
    """Ground-level concentration on a regular grid.

    Attributes
    ----------
    grid:
        The geometry; ``values[iy, ix]`` is the concentration at ``grid.centre_of(iy, ix)``.
    values:
        Concentration, kg m-3, shape ``grid.shape == (ny, nx)``, finite and >= 0.
        Stored as a read-only float64 copy.
    description:
        Where the field comes from (model and parameters, or the file it was read from).
    units:
        Always ``"kg m-3"``; readers convert other mass concentrations on input.
    georef:
        Optional :class:`nbtrack.plume.geo.GeoRef`: how the grid's metres map to a
        coordinate reference system (and so to longitude/latitude); ``None`` when the
        field's coordinates are local metres of unknown CRS (the default plume).
    notes:
        What the reader did to the file to get this field (variable chosen, dimensions
        squeezed, coordinates snapped, projection, units converted), one sentence each.

    Raises
    ------
    InputError
        If ``values`` is not 2-D, does not match ``grid.shape``, or holds NaN,
        infinite or negative values.
    """

    grid: Grid
    values: np.ndarray
    description: str = ""
    georef: GeoRef | None = None
    notes: tuple[str, ...] = ()
    units: ClassVar[str] = "kg m-3"

    def __post_init__(self) -> None:
        if not isinstance(self.grid, Grid):
            raise InputError("grid", type(self.grid).__name__, "an nbtrack.grid.Grid")
        if self.georef is not None and not isinstance(self.georef, GeoRef):
            raise InputError("georef", type(self.georef).__name__, "an nbtrack.plume.geo.GeoRef or None")
        object.__setattr__(self, "notes", tuple(str(n) for n in self.notes))
        values = _validated_values(self.values, self.grid.shape)
        object.__setattr__(self, "values", values)

    # --- the PlumeField protocol (a static field: time is ignored) ----------------------
    is_dynamic: ClassVar[bool] = False

    @property
    def span(self) -> None:
        """A static field has no time span (``None``): it holds at every time."""
        return None

    def frame(self, t: float | None = None) -> "Field":
        """The whole-grid truth at field time ``t`` s: a static field is its own frame."""
        return self

    # --- queries ----------------------------------------------------------------
    def at(self, x, y, t=None) -> np.ndarray:
        """Concentration (kg m-3) at points ``(x, y)`` (m), by bilinear interpolation.

        ``x`` and ``y`` are scalars or arrays that broadcast together; the result has
        their broadcast shape. Between cell centres the four surrounding centres are
        blended bilinearly, so at a centre the cell's own value is returned exactly.
        Outside the hull of the cell centres (the outer half cell and anything beyond
        the work area) the coordinates are clamped to it: the field is extended by
        its edge values, never extrapolated and never NaN. ``t`` (field time, s) is
        ignored: the field does not change.
        """
        iy, ix, tx, ty = bilinear_cells(self.grid, x, y)
        return bilinear(self.values, iy, ix, tx, ty)

    def log10(self, floor: float = LOG_FLOOR) -> np.ndarray:
        """``log10`` of the values clipped below at ``floor`` (kg m-3); shape ``(ny, nx)``.

        This is the field in the log space where the maps work (SPEC decision 1).
        """
        if not (np.isfinite(floor) and floor > 0):
            raise InputError("floor", floor, "a finite concentration > 0 kg m-3")
        return np.log10(np.maximum(self.values, floor))

    @property
    def max(self) -> float:
        """Largest concentration, kg m-3."""
        return float(self.values.max())

    def superlevel(self, level: float) -> np.ndarray:
        """Boolean mask ``values >= level`` (``level`` in kg m-3), shape ``(ny, nx)``."""
        return self.values >= level

    def level_region(self, level: float) -> "LevelRegion":
        """Geometry of the super-level set ``values >= level`` (``level`` in kg m-3)."""
        return LevelRegion.of(self, level)

    def __repr__(self) -> str:
        g = self.grid
        return (
            f"Field({g.nx}x{g.ny} cells of {g.dx:g} m over x {g.xmin:g}..{g.xmax:g} m, "
            f"y {g.ymin:g}..{g.ymax:g} m; max {self.max:.3g} {self.units}; {self.description!r})"
        )


@dataclass(frozen=True)
class LevelRegion:
    """Shape of the region where a field is at or above a concentration level.

    Attributes
    ----------
    level:
        The level, kg m-3.
    cells:
        Number of cells at or above the level.
    components:
        Number of 8-connected pieces of the region.
    holes:
        Number of pieces of the region's complement that do not touch the border.
    margin:
        Smallest distance (m) from the border of the work area to the centre of a cell
        at or above the level; ``nan`` if the region is empty.
    width:
        Diameter (m) of the largest disc inside the region (twice the largest distance
        from a region cell centre to the nearest outside cell centre); 0 if empty.
    extent:
        ``(xmin, xmax, ymin, ymax)`` of the region's cell centres, m.
    touches_border:
        True if a cell of the outermost ring of the grid is at or above the level.
    """

    level: float
    cells: int
    components: int
    holes: int
    margin: float
    width: float
    extent: tuple[float, float, float, float]
    touches_border: bool

    @property
    def closed(self) -> bool:
        """One piece without holes that stays clear of the border: its contour is one closed line."""
        return self.components == 1 and self.holes == 0 and not self.touches_border

    @classmethod
    def of(cls, field: Field, level: float) -> "LevelRegion":
        """Measure ``field.values >= level``."""
        from scipy import ndimage

        g = field.grid
        mask = field.values >= level
        eight = np.ones((3, 3), dtype=bool)
        _, components = ndimage.label(mask, structure=eight)
        outside, n_outside = ndimage.label(~mask)
        edge_labels = np.unique(np.concatenate(
            (outside[0], outside[-1], outside[:, 0], outside[:, -1])))
        holes = n_outside - int(np.count_nonzero(edge_labels))
        if not mask.any():
            return cls(float(level), 0, 0, 0, float("nan"), 0.0, (np.nan,) * 4, False)
        iy, ix = np.nonzero(mask)
        x, y = g.centre_of(iy, ix)
        margin = float(np.min(np.minimum.reduce(
            [x - g.xmin, g.xmax - x, y - g.ymin, g.ymax - y])))
        padded = np.pad(mask, 1)  # the work area's outside counts as below the level
        width = 2.0 * g.dx * float(ndimage.distance_transform_edt(padded).max())
        extent = (float(x.min()), float(x.max()), float(y.min()), float(y.max()))
        touches = bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
        return cls(float(level), int(mask.sum()), int(components), int(holes), margin, width,
                   extent, touches)


def _validated_values(values, shape: tuple[int, int]) -> np.ndarray:
    """Return ``values`` as a read-only float64 array after checking shape, NaN and sign."""
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError("values", type(values).__name__, f"a numeric array ({exc})") from None
    if arr.ndim != 2:
        raise InputError("values.shape", arr.shape, f"a 2-D array of shape (ny, nx) = {shape}")
    if arr.shape != shape:
        raise InputError("values.shape", arr.shape, f"the grid's shape (ny, nx) = {shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        iy, ix = np.argwhere(bad)[0]
        raise InputError(
            "values",
            f"{int(bad.sum())} NaN/infinite cells (first at iy={iy}, ix={ix})",
            "finite concentrations in kg m-3",
        )
    neg = arr < 0
    if neg.any():
        raise InputError(
            "values",
            f"{int(neg.sum())} negative cells (min {arr.min():.3g})",
            "concentrations >= 0 kg m-3",
        )
    arr.setflags(write=False)
    return arr


def bilinear_cells(g: Grid, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Lower-left cell indices ``(iy, ix)`` and bilinear weights ``(tx, ty)`` of points ``(x, y)`` (m)
    on grid ``g`` (clamped to the hull of the cell centres, see :meth:`Field.at`)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise InputError("(x, y)", "non-finite coordinates", "finite positions in m")
    ix, tx = _cell_and_weight((x - g.x0) / g.dx, g.nx)
    iy, ty = _cell_and_weight((y - g.y0) / g.dx, g.ny)
    return iy, ix, tx, ty


def bilinear(v: np.ndarray, iy, ix, tx, ty) -> np.ndarray:
    """Blend the four cell-centre values of ``v`` around each point (from :func:`bilinear_cells`)."""
    bottom = v[iy, ix] * (1.0 - tx) + v[iy, ix + 1] * tx
    top = v[iy + 1, ix] * (1.0 - tx) + v[iy + 1, ix + 1] * tx
    out = bottom * (1.0 - ty) + top * ty
    return out if out.ndim else out[()]


@runtime_checkable
class PlumeField(Protocol):
    """What the simulation, metrics and figures ask of a true field, static or changing in time.

    ``t`` is *field* time in s (a mission at time ``t_m`` s flies in field time
    ``plume_options.start_time + t_m``). A static :class:`Field` ignores it.

    - ``grid``, ``description``, ``georef``, ``notes``: as :class:`Field`'s.
    - ``at(x, y, t)``: concentration (kg m-3) at points ``(x, y)`` m and times ``t`` s, all
      broadcast together (vectorised).
    - ``frame(t)``: the whole-grid truth at time ``t`` as a :class:`Field`.
    - ``span``: ``(t_first, t_last)`` s of field time the field is defined over (outside it
      the field is held at its first/last state), or ``None`` when unbounded.
    - ``is_dynamic``: False for a static field.
    """

    grid: Grid
    description: str
    georef: GeoRef | None
    notes: tuple[str, ...]
    is_dynamic: bool

    def at(self, x, y, t=None) -> np.ndarray: ...

    def frame(self, t: float | None = None) -> Field: ...

    @property
    def span(self) -> tuple[float, float] | None: ...


def _cell_and_weight(f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower cell index and bilinear weight for fractional index ``f`` on ``n`` centres.

    ``f`` is clamped to ``[0, n - 1]`` (edge extension); the index is in ``[0, n - 2]``
    so that ``index + 1`` is always valid, and the weight is in ``[0, 1]``.
    """
    f = np.clip(f, 0.0, n - 1.0)
    i = np.minimum(np.floor(f).astype(np.int64), n - 2)
    return i, f - i
