"""Fields in time in NetCDF files: a CF ``time`` dimension in and out (issue 16).

Reading (:func:`read_series`, called by :func:`nbtrack.plume.read_field` for a variable with a
time dimension of several frames):

- The frame times come from the time coordinate's CF ``units``: ``"<unit> since <date>"`` in
  any CF calendar (decoded by cftime), or a plain duration unit (``s``, ``minutes``, ``hours``,
  ``days``). They must increase strictly; frames need not be evenly spaced.
- CF ``time_bnds`` (the coordinate's ``bounds`` attribute): a frame that is a mean over its
  window stands for the window, so it is placed at the window's *centre*. Why the centre: a
  mean over ``[a, b]`` of a field that changes smoothly equals the field at ``(a + b) / 2`` to
  second order (exactly for a linear trend), so log-linear interpolation between centres has
  no lag; placing it at the end point (the usual time stamp of a mean) lags the truth by half
  a window, and a piecewise-constant hold over the window jumps at every window edge.
- Field time 0 is the first frame's (placed) time; the date it stands for is in the notes.
- Frames are read lazily, one ``isel`` slice at a time, through the same pipeline as a steady
  field (variable, height, units, projection), so a series costs a few frames of memory.

Writing: :func:`nbtrack.plume.io.write_series` (frames of any field in time streamed into a
CF-1.8 NetCDF with an unlimited ``time`` dimension and, for window means, ``time_bnds``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from .dynamic import CallableFrames, FramedField, check_times

#: Duration units accepted for a time coordinate without a reference date (factor to seconds).
DURATION_UNITS = {**dict.fromkeys(("s", "sec", "secs", "second", "seconds"), 1.0),
                  **dict.fromkeys(("min", "mins", "minute", "minutes"), 60.0),
                  **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), 3600.0),
                  **dict.fromkeys(("d", "day", "days"), 86400.0)}


def decode_seconds(values, units, calendar, src: str, name: str):
    """CF times ``values`` in ``units`` (``calendar``) as seconds since the first value's date, and that
    date (or None for a plain duration unit). Raises InputError naming ``name.units``."""
    v = np.asarray(values, dtype=float)
    u = str(units or "").strip()
    if " since " in f" {u.lower()} ":
        import cftime

        try:
            dates = cftime.num2date(v.reshape(-1), u, calendar=str(calendar or "standard"),
                                    only_use_cftime_datetimes=True)
        except Exception as exc:  # cftime raises ValueError and others for bad units/calendars
            raise InputError(f"{name}.units", units, f"CF time units cftime can decode ({exc})", src) from None
        ref = dates[0]
        return np.array([(d - ref).total_seconds() for d in dates]).reshape(v.shape), ref
    factor = DURATION_UNITS.get(u.lower())
    if factor is None:
        raise InputError(f"{name}.units", units or None, "CF time units: '<unit> since <date>' (any CF "
                         "calendar) or a duration unit (s, minutes, hours, days)", src)
    return v * factor, None


def read_series(path: Path, ds, da, dims: Sequence[str], reader: Callable, variable, opts: dict) -> FramedField:
    """The series of variable ``da`` along its time dimension ``dims[0]`` as a :class:`FramedField`
    (module doc); ``reader(path, variable, time_index=i, **opts)`` reads frame ``i`` as a Field."""
    src, tdim = str(path), str(dims[0])
    if tdim not in ds.variables:
        raise InputError(f"coordinate {tdim}", None, f"a coordinate variable {tdim} giving the frame times", src)
    tc = ds[tdim]
    units, calendar = tc.attrs.get("units"), tc.attrs.get("calendar")
    raw = np.asarray(tc.values, dtype=float)
    notes = []
    bounds = tc.attrs.get("bounds")
    if bounds is not None:
        placed = _window_centres(ds, str(bounds), tdim, raw, units, calendar, src)
        notes.append(f"frames placed at the centres of their {bounds} windows (a window mean stands "
                     "for its window)")
    else:
        placed = raw
    seconds, ref = decode_seconds(np.concatenate(([raw[0]], placed)), units, calendar, src, tdim)
    times = check_times(seconds[1:], src, tdim)
    origin = times[0]
    times = times - origin
    when = f"{ref + _timedelta(origin)}" if ref is not None else f"{origin:g} s of {tdim}"
    notes.append(f"{times.size} frames along {tdim} over {times[-1]:g} s; field time 0 = {when} (the first "
                 "frame), read lazily")
    first = reader(path, variable, time_index=0, **opts)
    frames = CallableFrames(times.size, lambda i: reader(path, variable, time_index=i, **opts).values)
    return FramedField(first.grid, times, frames, first.description.split(" [")[0] + "; " + "; ".join(notes),
                       first.georef, tuple(first.notes) + tuple(notes))


def _window_centres(ds, name: str, tdim: str, raw: np.ndarray, units, calendar, src: str) -> np.ndarray:
    """The centres of the CF bounds ``name`` (n, 2) of time coordinate ``tdim``, in its units."""
    if name not in ds.variables:
        raise InputError(f"{tdim}.bounds", name, "the name of a bounds variable in the file", src)
    b = np.asarray(ds[name].values, dtype=float)
    if b.shape != (raw.size, 2) or not np.isfinite(b).all():
        raise InputError(name, f"shape {b.shape}", f"finite bounds of shape ({raw.size}, 2)", src)
    bu = ds[name].attrs.get("units", units)
    if bu != units:  # CF: bounds share the coordinate's units
        raise InputError(f"{name}.units", bu, f"the units of {tdim} ({units})", src)
    if not (b[:, 1] > b[:, 0]).all():
        i = int(np.argmax(~(b[:, 1] > b[:, 0])))
        raise InputError(name, f"window {i} = [{b[i, 0]:g}, {b[i, 1]:g}]", "windows [start, end] with end > start", src)
    return b.mean(axis=1)


def _timedelta(seconds: float):
    import datetime

    return datetime.timedelta(seconds=float(seconds))
