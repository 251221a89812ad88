"""A seeded family of Gaussian plumes, hard cases covered on purpose (issue 20).

``family(seed)`` draws a :class:`~nbtrack.plume.gaussian.GaussianPlume` with numpy's seeded
Generator from the ranges of :class:`FamilyRanges` and keeps the first draw whose three levels
(:data:`LEVELS`, the paper's) are closed contours inside the work area
(:attr:`~nbtrack.plume.field.LevelRegion.closed`) and that meets its *class*:

- every plume's start (``record["start"]``) lies in its faint tail, ``start_decades`` (2-4)
  decades below the lowest level, and 1-2.5 km (``start_distance_m``) in a straight line
  from the highest level's region (which lies inside the others, so at most 2.5 km from every
  level's region): the start is drawn, uniformly among the cells at the drawn value that far from
  the region and at least :data:`START_MARGIN_M` from the border (:func:`draw_start`); the
  default scenario's start area (the mission's starts) lies below the lowest level;
- the class is ``CLASSES[seed % 4]``, so any four consecutive seeds hold every class:

  ``narrow``  the highest level's region is 60-150 m wide (narrower than the +-90 m action area is
              tall);
  ``long``    the lowest level's contour is at least 15 km long;
  ``cliff``   a ground release (H <= 2 m) whose lowest-level contour is crossed by a jump of at
              least 4 decades between neighbouring cells (the source's edge: floor to level in a cell);
  ``broad``   the highest level's region wider than 150 m (the ordinary case);

- every plume's highest-level region is at least 60 m wide (six cells; narrower is out of scope).

Rejected draws are counted. The draw (parameters, class, rejections, the measured widths, contour
lengths, cliff and start decades) is in :attr:`FamilyPlume.record` and the field's description.
Seeds 0-49 are for tuning, 1500-1599 held out; 1000-1099 (the first family's held-out seeds),
1100-1199, 1200-1299, 1300-1399 and 1400-1499 (this family's first four held-out sets) are spent,
tuning cases now (benchmarks/bench_family.py, docs/tracking.md).

A scenario names a family plume as ``plume = "family:SEED"`` (:func:`parse_source`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field as dc_field

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .field import Field, LevelRegion
from .gaussian import DEFAULT_GRID, DEFAULT_START_AREA, STABILITY_CLASSES, GaussianPlume

#: The levels every family plume must close, kg m-3 (the paper's, Sec. IV-A).
LEVELS = (1e-7, 1e-6, 1e-5)
#: The named classes, drawn in turn: ``CLASSES[seed % len(CLASSES)]``.
CLASSES = ("narrow", "long", "cliff", "broad")
#: The default scenario's start area (the mission's starts), which every member keeps below the
#: lowest level: ``(xmin, xmax, ymin, ymax)``, m.
MISSION_START_AREA = DEFAULT_START_AREA
#: Smallest distance of the family's start from the work area's border, m.
START_MARGIN_M = 200.0
#: Band of a start cell's value about the drawn value, decades.
START_BAND_DECADES = 0.02
#: Prefix of a scenario's ``plume`` naming a family member: ``"family:SEED"``.
SOURCE_PREFIX = "family:"
#: Draws tried before the ranges count as unable to give a plume of the class.
MAX_DRAWS = 4000
#: Cell of the coarse pre-check (the start, the lowest level closed), m.
COARSE_CELL_M = 50.0
#: Class bounds: narrow region width (m), long contour length (m), cliff jump (decades per cell)
#: and release height (m), smallest width of the highest level (m).
NARROW_WIDTH_M = (60.0, 150.0)
LONG_CONTOUR_M = 15_000.0
CLIFF_DECADES = 4.0
CLIFF_MAX_HEIGHT_M = 2.0
MIN_WIDTH_M = 60.0


def _pair(name: str, v, lo: float = -math.inf, hi: float = math.inf) -> tuple[float, float]:
    """``v`` as a finite ``(low, high)`` with ``lo <= low <= high <= hi``, or InputError."""
    try:
        a, b = (float(x) for x in v)
    except (TypeError, ValueError):
        raise InputError(f"family.{name}", v, "a (low, high) pair of numbers") from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
        raise InputError(f"family.{name}", v, f"a (low, high) pair with {lo:g} <= low <= high <= {hi:g}")
    return a, b


@dataclass(frozen=True)
class FamilyRanges:
    """What the family draws from (uniform unless said; a range per stability class for the wind).

    ``strength`` kg s-1 (log-uniform), ``source_height`` m, ``turn_rate`` deg per km (either
    sign), ``source_x``/``source_y`` m, ``wind_direction`` deg (where the wind comes from),
    ``start_decades`` decades below the lowest level at the start, ``start_distance_m`` the
    straight-line distance from the start to the highest level's region, m (issue 20's own case
    started 2.3 km from its source; from 4-8 km, the first family's medians, the flight to the
    level alone takes 6-11 % of a 2 h flight at 10 m/s; nearer than 1 km the start sits on the
    source's edge rather than in a tail), ``stabilities`` the classes drawn
    (uniformly), ``wind_speed`` per class m s-1 (the Pasquill-Gifford table's: strong winds are
    never very unstable or very stable).
    """

    strength: tuple[float, float] = (0.05, 5.0)
    source_height: tuple[float, float] = (0.0, 30.0)
    turn_rate: tuple[float, float] = (0.0, 6.0)
    source_x: tuple[float, float] = (1500.0, 8500.0)
    source_y: tuple[float, float] = (1500.0, 8500.0)
    wind_direction: tuple[float, float] = (0.0, 360.0)
    start_decades: tuple[float, float] = (2.0, 4.0)
    start_distance_m: tuple[float, float] = (1000.0, 2500.0)
    stabilities: str = "ABCDEF"
    wind_speed: dict = dc_field(default_factory=lambda: {
        "A": (1.0, 3.0), "B": (1.0, 5.0), "C": (2.0, 6.0), "D": (2.0, 8.0), "E": (2.0, 5.0), "F": (1.0, 3.0)})

    def __post_init__(self) -> None:
        _pair("strength", self.strength, 1e-6, 1e3)
        if self.strength[0] <= 0:
            raise InputError("family.strength", self.strength, "a (low, high) pair of kg/s > 0")
        _pair("source_height", self.source_height, 0.0, 500.0)
        _pair("turn_rate", self.turn_rate, 0.0, 90.0)
        _pair("source_x", self.source_x)
        _pair("source_y", self.source_y)
        _pair("wind_direction", self.wind_direction, 0.0, 360.0)
        _pair("start_decades", self.start_decades, 0.5, 10.0)
        _pair("start_distance_m", self.start_distance_m, 0.0)
        s = str(self.stabilities).upper()
        if not s or any(c not in STABILITY_CLASSES for c in s):
            raise InputError("family.stabilities", self.stabilities, "one or more of the letters A-F")
        for c in s:
            if c not in self.wind_speed:
                raise InputError("family.wind_speed", sorted(self.wind_speed), f"a (low, high) m/s range for class {c}")
            _pair(f"wind_speed.{c}", self.wind_speed[c], 0.1, 50.0)


@dataclass(frozen=True)
class FamilyPlume:
    """One member: ``plume`` (its parameters), ``field`` on the grid, and ``record`` (the draw)."""

    seed: int
    klass: str
    plume: GaussianPlume
    field: Field
    record: dict


def check_seed(seed) -> int:
    """``seed`` as an int >= 0, or InputError."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0 or seed >= 2**63:
        raise InputError("family seed", seed, "an integer >= 0")
    return int(seed)


def parse_source(source: str) -> int | None:
    """The seed of a scenario ``plume`` of the form ``"family:SEED"``; None for any other source."""
    if not str(source).startswith(SOURCE_PREFIX):
        return None
    text = str(source)[len(SOURCE_PREFIX):].strip()
    if not text.isdigit():
        raise InputError("plume", source, f'"{SOURCE_PREFIX}SEED" with SEED an integer >= 0')
    return int(text)


def family(seed: int, ranges: FamilyRanges = FamilyRanges(), grid: Grid = DEFAULT_GRID,
           max_draws: int = MAX_DRAWS) -> FamilyPlume:
    """The family's plume number ``seed`` (module doc): deterministic per seed, ranges and grid.

    Raises InputError for a bad seed or ranges, and when ``max_draws`` draws give no plume of the class.
    """
    seed = check_seed(seed)
    if not isinstance(ranges, FamilyRanges):
        raise InputError("family ranges", type(ranges).__name__, "an nbtrack.plume.family.FamilyRanges")
    klass = CLASSES[seed % len(CLASSES)]
    rng = np.random.default_rng([seed, 20])
    coarse = Grid.from_extent(grid.xmin, grid.xmax, grid.ymin, grid.ymax, max(COARSE_CELL_M, grid.dx))
    for draw in range(max_draws):
        plume, target = _draw(rng, ranges, klass)
        if not _coarse_ok(plume, coarse, klass):
            continue
        fld = plume.field(grid)
        start = draw_start(fld, math.log10(LEVELS[0]) - target, ranges.start_distance_m, rng)
        if start is None:
            continue
        measured = measure(fld, start)
        if _accepts(klass, plume, measured):
            record = {"seed": seed, "class": klass, "rejections": draw, **asdict(plume),
                      "start": list(start), "start_decades_target": target,
                      "start_distance_range_m": list(ranges.start_distance_m), **measured}
            desc = (f"{plume.describe()}; family seed {seed}, class {klass}, {draw} draws rejected; "
                    f"start {start[0]:g}, {start[1]:g} m at {measured['start_decades']:.2f} decades below "
                    f"{LEVELS[0]:g}, {measured['levels'][-1]['start_distance_m']:.0f} m from {LEVELS[-1]:g}")
            return FamilyPlume(seed, klass, plume, Field(grid, fld.values, desc), record)
    raise InputError("family ranges", asdict(ranges),
                     f"ranges that give a closed '{klass}' plume within {max_draws} draws")


def family_field(seed: int) -> Field:
    """The field of ``family(seed)`` with the default ranges, grid and start."""
    return family(seed).field


def _draw(rng: np.random.Generator, r: FamilyRanges, klass: str) -> tuple[GaussianPlume, float]:
    """One draw of the parameters and of the start's decades below the lowest level."""
    stability = str(r.stabilities).upper()[rng.integers(len(r.stabilities))]
    lo, hi = np.log(r.strength)
    strength = float(np.exp(rng.uniform(lo, hi)))
    height = float(rng.uniform(*r.source_height))
    if klass == "cliff":
        height = float(rng.uniform(r.source_height[0], max(r.source_height[0], min(r.source_height[1], CLIFF_MAX_HEIGHT_M))))
    turn = float(rng.uniform(*r.turn_rate)) * (1.0 if rng.random() < 0.5 else -1.0)
    speed = float(rng.uniform(*r.wind_speed[stability]))
    sx, sy = float(rng.uniform(*r.source_x)), float(rng.uniform(*r.source_y))
    direction = float(rng.uniform(*r.wind_direction)) % 360.0
    target = float(rng.uniform(*r.start_decades))
    return GaussianPlume(source_x=sx, source_y=sy, source_height=height, strength=strength, wind_speed=speed,
                         wind_direction=direction, turn_rate=turn, stability=stability), target


def draw_start(fld: Field, log10_value: float, distance_m: tuple[float, float],
               rng: np.random.Generator) -> tuple[float, float] | None:
    """A cell centre (m) whose ``log10 c`` is within :data:`START_BAND_DECADES` of ``log10_value``,
    ``distance_m`` (low, high) from the highest level's region and at least
    :data:`START_MARGIN_M` from the border, picked uniformly; None where there is none, or where
    the default scenario's start area (:data:`MISSION_START_AREA`) reaches the lowest level."""
    from scipy import ndimage

    g = fld.grid
    x0, x1, y0, y1 = MISSION_START_AREA
    ix = (g.x >= x0) & (g.x <= x1)
    iy = (g.y >= y0) & (g.y <= y1)
    if np.any(fld.values[np.ix_(iy, ix)] >= LEVELS[0]):
        return None
    inner = fld.values >= LEVELS[-1]
    if not inner.any():
        return None
    distance = ndimage.distance_transform_edt(~inner, sampling=g.dx)
    xx, yy = np.meshgrid(g.x, g.y)
    margin = np.minimum.reduce([xx - g.xmin, g.xmax - xx, yy - g.ymin, g.ymax - yy])
    with np.errstate(divide="ignore"):
        near = np.abs(np.log10(fld.values) - log10_value) <= START_BAND_DECADES
    cells = np.flatnonzero(near & (distance >= distance_m[0]) & (distance <= distance_m[1]) & (margin >= START_MARGIN_M))
    if cells.size == 0:
        return None
    k = int(cells[rng.integers(cells.size)])
    return float(xx.flat[k]), float(yy.flat[k])


def _coarse_ok(plume: GaussianPlume, coarse: Grid, klass: str) -> bool:
    """A cheap pre-check on the coarse grid: the highest level reached, the lowest closed (and,
    for ``long``, its contour at least 90 % of :data:`LONG_CONTOUR_M`)."""
    f = plume.field(coarse)
    if not (f.max >= LEVELS[-1] and LevelRegion.of(f, LEVELS[0]).closed):
        return False
    return klass != "long" or _contour_length(f, LEVELS[0]) >= 0.9 * LONG_CONTOUR_M


def _contour_length(fld: Field, level: float) -> float:
    """Length of the contour of ``level`` (kg m-3) between the cell centres, m."""
    import contourpy

    gen = contourpy.contour_generator(fld.grid.x, fld.grid.y, fld.log10(), line_type=contourpy.LineType.Separate)
    return float(sum(np.hypot(*np.diff(line, axis=0).T).sum() for line in gen.lines(math.log10(level))))


def measure(fld: Field, start) -> dict:
    """What the family's classes are judged on: per level ``closed``, ``width_m`` (largest disc,
    m), ``contour_m`` (length, m) and ``start_distance_m`` (from the start to the region, m);
    ``cliff_decades`` (largest jump of log10 c between neighbouring cells across the lowest
    level); ``start_decades`` (below the lowest level)."""
    out: dict = {"levels": []}
    lv = fld.log10()
    for level in LEVELS:
        reg = fld.level_region(level)
        out["levels"].append({"level": level, "closed": reg.closed, "width_m": reg.width,
                              "contour_m": _contour_length(fld, level),
                              "start_distance_m": _distance_to(fld, level, start)})
    l0 = math.log10(LEVELS[0])
    out["cliff_decades"] = _cliff(lv, l0)
    out["start_decades"] = float(l0 - math.log10(max(float(fld.at(*start)), 1e-30)))
    return out


def _distance_to(fld: Field, level: float, start) -> float:
    """Distance (m) from ``start`` to the nearest cell centre at or above ``level`` (inf if none)."""
    iy, ix = np.nonzero(fld.values >= level)
    if iy.size == 0:
        return math.inf
    x, y = fld.grid.centre_of(iy, ix)
    return float(np.min(np.hypot(x - start[0], y - start[1])))


def _cliff(lv: np.ndarray, l0: float) -> float:
    """Largest ``|log10 c|`` step between neighbouring cells (rows or columns) on either side of ``l0``."""
    best = 0.0
    for a, b in ((lv[:-1], lv[1:]), (lv[:, :-1], lv[:, 1:])):
        across = (np.minimum(a, b) < l0) & (np.maximum(a, b) >= l0)
        if across.any():
            best = max(best, float(np.abs(a - b)[across].max()))
    return best


def _accepts(klass: str, plume: GaussianPlume, m: dict) -> bool:
    """Every level closed, the highest at least :data:`MIN_WIDTH_M` wide, and the class's condition."""
    lv = m["levels"]
    if not all(x["closed"] for x in lv) or lv[-1]["width_m"] < MIN_WIDTH_M:
        return False
    if klass == "narrow":
        return NARROW_WIDTH_M[0] <= lv[-1]["width_m"] <= NARROW_WIDTH_M[1]
    if klass == "long":
        return lv[0]["contour_m"] >= LONG_CONTOUR_M
    if klass == "cliff":
        return plume.source_height <= CLIFF_MAX_HEIGHT_M and m["cliff_decades"] >= CLIFF_DECADES
    return lv[-1]["width_m"] > NARROW_WIDTH_M[1]
