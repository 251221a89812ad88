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

Writing (:func:`write_series`): frames of any field in time at given times, streamed one at a
time into a CF-1.8 NetCDF with an unlimited ``time`` dimension (``seconds since`` a reference
date) and, for window means, ``time_bnds``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError
from .dynamic import CallableFrames, FramedField, check_times
from .field import Field

#: Duration units accepted for a time coordinate without a reference date (factor to seconds).
DURATION_UNITS = {**dict.fromkeys(("s", "sec", "secs", "second", "seconds"), 1.0),
                  **dict.fromkeys(("min", "mins", "minute", "minutes"), 60.0),
                  **dict.fromkeys(("h", "hr", "hrs", "hour", "hours"), 3600.0),
                  **dict.fromkeys(("d", "day", "days"), 86400.0)}
#: The reference date :func:`write_series` writes (field time 0).
REFERENCE = "seconds since 2000-01-01 00:00:00"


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


def write_series(field, times, path, *, window: float | None = None, window_samples: int = 5,
                 dtype: str = "f8") -> Path:
    """Write the frames of ``field`` (anything with ``frame(t)``) at field times ``times`` s into a CF
    NetCDF ``path``, one frame at a time (module doc). With ``window`` (s), frame ``i`` is the mean of
    ``window_samples`` frames over ``[t_i - window, t_i]`` (midpoint rule), time-stamped ``t_i`` with
    ``time_bnds`` ``[t_i - window, t_i]``. ``dtype`` ``"f8"`` (lossless) or ``"f4"``. Returns the path."""
    import netCDF4

    from .io import cf_dataset

    path = Path(path)
    t = check_times(times, name="times")
    if window is not None and not (np.isfinite(window) and window > 0):
        raise InputError("window", window, "a window length > 0 s")
    if int(window_samples) < 1:
        raise InputError("window_samples", window_samples, "at least 1 frame per window")
    if dtype not in ("f4", "f8"):
        raise InputError("dtype", dtype, "'f4' or 'f8'")
    if not path.parent.is_dir():
        raise InputError("path", str(path), "a file in an existing folder")
    grid = field.grid
    skeleton = cf_dataset(grid, {}, getattr(field, "georef", None))
    try:
        nc = netCDF4.Dataset(path, "w", format="NETCDF4")
    except OSError as exc:
        raise InputError("path", str(path), f"a writable file ({exc})") from None
    with nc:
        nc.setncatts({**skeleton.attrs, "title": "nbtrack concentration field in time",
                      "description": getattr(field, "description", "")})
        nc.createDimension("time", None)
        nc.createDimension("y", grid.ny)
        nc.createDimension("x", grid.nx)
        tv = nc.createVariable("time", "f8", ("time",))
        tv.setncatts({"units": REFERENCE, "calendar": "standard", "standard_name": "time", "axis": "T"})
        if window is not None:
            nc.createDimension("nv", 2)
            tv.bounds = "time_bnds"
            bv = nc.createVariable("time_bnds", "f8", ("time", "nv"))
        for name in ("x", "y") + (("crs",) if "crs" in skeleton else ()):
            var = skeleton[name]
            v = nc.createVariable(name, var.dtype, var.dims)
            v.setncatts(dict(var.attrs))
            v[...] = var.values
        cv = nc.createVariable("concentration", dtype, ("time", "y", "x"), zlib=False,
                               chunksizes=(1, grid.ny, grid.nx))
        cv.setncatts({"units": Field.units, "long_name": "ground-level mass concentration",
                      "standard_name": "mass_concentration_in_air",
                      **({"grid_mapping": "crs"} if "crs" in skeleton else {}),
                      **({"cell_methods": "time: mean"} if window is not None else {})})
        for i, ti in enumerate(t):
            if window is None:
                values = field.frame(float(ti)).values
            else:
                sub = ti - window + (np.arange(window_samples) + 0.5) * window / window_samples
                values = np.mean([field.frame(float(s)).values for s in sub], axis=0)
                bv[i] = (ti - window, ti)
            cv[i] = values
            tv[i] = ti
    return path
