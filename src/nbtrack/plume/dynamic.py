"""Fields that change in time: frames on one grid, interpolated log-linearly (issue 16).

A :class:`FramedField` is a series of frames (concentration grids, kg m-3) on one
:class:`~nbtrack.grid.Grid` at increasing field times ``t_0 < t_1 < ... < t_{n-1}`` (s; not
necessarily evenly spaced). Between two frames the field is interpolated linearly in
``log10(max(c, LOG_FLOOR))`` (the maps' space, SPEC decision 1), so a plume that decays
exponentially in time is followed exactly; where both frames are at or below the floor the
result is 0. Outside ``[t_0, t_{n-1}]`` the field is held at its first/last frame
(:func:`span_warning` says when a mission ran there).

``at(x, y, t)`` blends the four cell centres around each point in time first and then
bilinearly in space, so it equals ``frame(t).at(x, y)`` to rounding.

Frames come from a lazy :class:`FrameSource` (an in-memory list, or a NetCDF file read one
frame at a time by :func:`nbtrack.plume.read_field`); at most ``resident`` frames are held.

The mission clock maps onto field time by ``field_time = plume_options.start_time + t``;
:func:`at_time` gives the sampler a static view of the field at one instant.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import Callable, Protocol, Sequence

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .field import LOG_FLOOR, Field, bilinear, bilinear_cells
from .geo import GeoRef

#: Frames a :class:`FramedField` keeps in memory by default (two to interpolate, one spare).
RESIDENT_FRAMES = 3
_LOG_FLOOR = float(np.log10(LOG_FLOOR))


class FrameSource(Protocol):
    """Where a :class:`FramedField`'s frames come from: ``len(source)`` frames, ``load(i)`` the
    ``i``-th as a (ny, nx) array of kg m-3 (validated by the caller)."""

    def __len__(self) -> int: ...

    def load(self, i: int) -> np.ndarray: ...


class ListFrames:
    """Frames held in memory (tests, small series): a sequence of (ny, nx) arrays, kg m-3."""

    def __init__(self, frames: Sequence[np.ndarray]):
        self._frames = [np.asarray(f, dtype=float) for f in frames]

    def __len__(self) -> int:
        return len(self._frames)

    def load(self, i: int) -> np.ndarray:
        return self._frames[i]


class CallableFrames:
    """``n`` frames made on demand by ``make(i)`` (e.g. a NetCDF reader of frame ``i``)."""

    def __init__(self, n: int, make: Callable[[int], np.ndarray]):
        self._n, self._make = int(n), make

    def __len__(self) -> int:
        return self._n

    def load(self, i: int) -> np.ndarray:
        return self._make(i)


def check_times(times, source: str | None = None, name: str = "time") -> np.ndarray:
    """Frame times (s) as a float array: finite, at least one, strictly increasing; else InputError."""
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.size < 1 or not np.isfinite(t).all():
        raise InputError(name, "no or non-finite times", "at least one finite frame time", source)
    step = np.diff(t)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise InputError(name, f"not increasing at frame {i} ({t[i - 1]:g} s then {t[i]:g} s)",
                         "strictly increasing frame times (frames need not be evenly spaced)", source)
    return t


class FramedField:
    """A concentration field in time: frames on one grid, log-linear between frames (module doc).

    Parameters
    ----------
    grid:
        The grid of every frame.
    times:
        Field time of each frame, s, strictly increasing.
    source:
        The frames (:class:`FrameSource`), ``len(source) == len(times)``.
    description, georef, notes:
        As :class:`~nbtrack.plume.Field`'s.
    resident:
        Most frames held in memory at once (>= 2).
    """

    is_dynamic = True

    def __init__(self, grid: Grid, times, source: FrameSource, description: str = "",
                 georef: GeoRef | None = None, notes: Sequence[str] = (), resident: int = RESIDENT_FRAMES):
        self.grid = grid
        self.times = check_times(times)
        self.times.setflags(write=False)
        if len(source) != self.times.size:
            raise InputError("frames", f"{len(source)} frames", f"one frame per time ({self.times.size})")
        if int(resident) < 2:
            raise InputError("resident", resident, "at least 2 frames in memory")
        self.source, self.resident = source, int(resident)
        self.description, self.georef, self.notes = description, georef, tuple(str(n) for n in notes)
        self._cache: OrderedDict[int, Field] = OrderedDict()
        self.loads = 0  #: frames read from the source so far (a measure of laziness)

    @property
    def span(self) -> tuple[float, float]:
        """``(t_first, t_last)``: the first and last frame's field time, s."""
        return float(self.times[0]), float(self.times[-1])

    def __len__(self) -> int:
        return int(self.times.size)

    def frame_at_index(self, i: int) -> Field:
        """Frame ``i`` as a :class:`Field` (read from the source unless resident)."""
        i = int(i)
        f = self._cache.get(i)
        if f is not None:
            self._cache.move_to_end(i)
            return f
        f = Field(self.grid, self.source.load(i), f"{self.description} [frame {i}, t = {self.times[i]:g} s]",
                  self.georef, self.notes)
        self.loads += 1
        self._cache[i] = f
        while len(self._cache) > self.resident:
            self._cache.popitem(last=False)
        return f

    def bracket(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Lower frame index ``i`` and log-linear weight ``w`` in [0, 1] of field times ``t`` (s):
        the value is ``(1 - w) * frame_i + w * frame_{i+1}`` in log10 (held outside the span)."""
        t = np.asarray(t, dtype=float)
        if not np.isfinite(t).all():
            raise InputError("t", "non-finite times", "finite field times in s")
        n = self.times.size
        if n == 1:
            return np.zeros(t.shape, dtype=np.int64), np.zeros(t.shape)
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, n - 2)
        t0, t1 = self.times[i], self.times[i + 1]
        w = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        return i.astype(np.int64), w

    def frame(self, t: float | None = None) -> Field:
        """The whole-grid truth at field time ``t`` s (default: the first frame); a frame itself
        where ``t`` is a frame time or outside the span."""
        i, w = self.bracket(self.times[0] if t is None else float(t))
        i, w = int(i), float(w)
        if w == 0.0 or len(self) == 1:
            return self.frame_at_index(i)
        if w == 1.0:
            return self.frame_at_index(i + 1)
        values = _log_blend(self.frame_at_index(i).values, self.frame_at_index(i + 1).values, w)
        return Field(self.grid, values, f"{self.description} [t = {t:g} s, log-linear between frames "
                     f"{i} and {i + 1}]", self.georef, self.notes)

    def at(self, x, y, t=None) -> np.ndarray:
        """Concentration (kg m-3) at points ``(x, y)`` m and field times ``t`` s (broadcast;
        ``None``: the first frame): the four cell centres around each point blended in time, then
        bilinearly in space (= ``frame(t).at(x, y)``)."""
        t = self.times[0] if t is None else t
        x, y, t = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, t)))
        iy, ix, tx, ty = bilinear_cells(self.grid, x, y)
        i, w = self.bracket(t)
        out = np.empty(x.shape)
        for k in np.unique(i):
            sel = i == k
            lo = self.frame_at_index(k).values
            hi = self.frame_at_index(k + 1).values if len(self) > 1 else lo
            cy, cx = iy[sel], ix[sel]
            ws = w[sel]
            corners = [_log_blend(lo[cy + a, cx + b], hi[cy + a, cx + b], ws) for a in (0, 1) for b in (0, 1)]
            bottom = corners[0] * (1.0 - tx[sel]) + corners[1] * tx[sel]
            top = corners[2] * (1.0 - tx[sel]) + corners[3] * tx[sel]
            out[sel] = bottom * (1.0 - ty[sel]) + top * ty[sel]
        return out if out.ndim else out[()]

    def fingerprint(self) -> str:
        """SHA-256 over the grid, the times and every frame (read one at a time): a resumed run
        must fly in the same field."""
        g = self.grid
        h = hashlib.sha256(repr((g.x0, g.y0, g.dx, g.nx, g.ny)).encode())
        h.update(np.ascontiguousarray(self.times).tobytes())
        for i in range(len(self)):
            f = self._cache.get(i)
            values = f.values if f is not None else np.asarray(self.source.load(i), dtype=float)
            h.update(np.ascontiguousarray(values, dtype=float).tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        g = self.grid
        return (f"FramedField({len(self)} frames over t {self.times[0]:g}..{self.times[-1]:g} s, "
                f"{g.nx}x{g.ny} cells of {g.dx:g} m; {self.description!r})")


def _log_blend(lo, hi, w):
    """``(1 - w) lo + w hi`` in log10 above :data:`LOG_FLOOR` (0 where the blend is at the floor);
    exactly ``lo`` where ``w == 0`` or ``lo == hi``, and ``hi`` where ``w == 1``."""
    lo, hi, w = np.broadcast_arrays(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float),
                                    np.asarray(w, dtype=float))
    with np.errstate(divide="ignore"):
        mixed = (1.0 - w) * np.log10(np.maximum(lo, LOG_FLOOR)) + w * np.log10(np.maximum(hi, LOG_FLOOR))
    out = np.where(mixed <= _LOG_FLOOR + 1e-9, 0.0, 10.0 ** mixed)
    return np.where((w == 0.0) | (lo == hi), lo, np.where(w == 1.0, hi, out))


# --- the mission's clock ------------------------------------------------------------------
class Instant:
    """A field at one field time ``t`` s, seen as a static field by the samplers: ``at(x, y)``
    and ``grid`` (what :func:`nbtrack.sampling.measure` asks of a field). A point asked again (the
    measurement, then the record of its true value) is answered from memory."""

    def __init__(self, field, t: float):
        self.field, self.t = field, float(t)
        self.grid = field.grid
        self._known: dict[tuple[float, float], np.ndarray] = {}

    def at(self, x, y, t=None) -> np.ndarray:
        if np.ndim(x) or np.ndim(y):
            return self.field.at(x, y, self.t)
        key = (float(x), float(y))
        if key not in self._known:
            self._known[key] = self.field.at(key[0], key[1], self.t)
        return self._known[key]


def wind_of(field, t) -> tuple[np.ndarray, np.ndarray] | None:
    """The wind of ``field`` at field times ``t`` s, ``(direction deg from, speed m/s)``, from its wind
    schedule (the puff model's :meth:`~nbtrack.plume.PuffField.wind`); None for a field without one
    (a NetCDF file, the steady default plume). An :class:`Instant` answers for its own time."""
    if isinstance(field, Instant):
        field, t = field.field, field.t
    wind = getattr(field, "wind", None)
    if wind is None:
        return None
    direction, speed, _ = wind(t)
    return direction, speed


def stability_of(field, t) -> np.ndarray | None:
    """The stability class index (0 = A .. 5 = F) of ``field`` at field times ``t`` s from its wind
    schedule (as :func:`wind_of`); None for a field without one."""
    if isinstance(field, Instant):
        field, t = field.field, field.t
    wind = getattr(field, "wind", None)
    if wind is None:
        return None
    return wind(t)[2]


def source_of(field) -> tuple[float, float] | None:
    """The source position ``(x, y)`` m a field knows (the puff model's), or None."""
    config = getattr(field.field if isinstance(field, Instant) else field, "config", None)
    if config is None or not hasattr(config, "source_x"):
        return None
    return float(config.source_x), float(config.source_y)


def at_time(field, t: float):
    """``field`` as seen at field time ``t`` s: the field itself when static (nothing changes, so
    static missions are untouched), else an :class:`Instant`."""
    return Instant(field, t) if getattr(field, "is_dynamic", False) else field


def span_warning(field, t_first: float, t_last: float) -> str | None:
    """A warning when the field times ``[t_first, t_last]`` s a mission flew leave the field's span
    (there it was held at its first/last frame), else None."""
    span = getattr(field, "span", None)
    if span is None:
        return None
    lo, hi = span
    if t_first >= lo and t_last <= hi:
        return None
    return (f"the mission flew field times {t_first:g}..{t_last:g} s but the field is defined over "
            f"{lo:g}..{hi:g} s: outside that span it was held at its first/last frame "
            "(plume_options.start_time shifts the mission in field time)")

