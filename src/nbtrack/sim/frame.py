"""The plume frame of a mission (``sampling.map_frame = "plume"``, docs/dynamic.md): the frame the
scenario and its field define, and the team's samples as seen at a time in it.

One :class:`~nbtrack.mapping.frame.PlumeFrame` serves the vehicles' maps (each sample recorded
with the wind measured on board, :meth:`nbtrack.sim.vehicle.Vehicle.measure`) and the map at t of
the metrics, the figures and ``nbtrack animate`` (:func:`samples_in_frame`, the wind read from
the field's schedule at the sample times: the wind is uniform in the puff model, so it is the
wind the vehicle measured).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..mapping.frame import PlumeFrame, StabilityHistory
from ..plume.dynamic import source_of, stability_of, wind_of
from ..plume.gaussian import STABILITY_CLASSES, briggs_sigmas
from ..plume.puff import MIN_TRAVEL_M
from ..scenario import Scenario


def plume_frame(scn: Scenario, fld) -> PlumeFrame | None:
    """The scenario's plume frame in ``fld`` (None in the ground frame); an InputError where the field
    has no wind schedule or no source is known (``sampling.frame_source``)."""
    sp = scn.sampling
    if sp.map_frame == "ground":
        return None
    if wind_of(fld, float(scn.plume_options.field_start)) is None:
        raise InputError("sampling.map_frame", "plume", "a field with a wind schedule (plume = \"puff\"): the field "
                         f"{scn.plume!r} has no wind to re-project the samples with; use map_frame = \"ground\"")
    source = sp.frame_source if sp.frame_source is not None else source_of(fld)
    if source is None:
        raise InputError("sampling.frame_source", None, "the source position [x, y] in m: the plume frame turns "
                         f"about it and the field {scn.plume!r} does not know it")
    sx, sy = float(source[0]), float(source[1])
    if not sp.frame_stability:
        return PlumeFrame((sx, sy), sp.frame_dilution)
    g = fld.grid
    reach = max(math.hypot(x - sx, y - sy) for x in (g.xmin, g.xmax) for y in (g.ymin, g.ymax))
    config = getattr(fld, "config", None)
    return PlumeFrame((sx, sy), sp.frame_dilution, briggs_spread, float(getattr(config, "source_height", 0.0)),
                      float(getattr(config, "receptor_height", 0.0)), reach)


def briggs_spread(r, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The Briggs rural ``(sigma_y, sigma_z)`` m at downwind distances ``r`` m under class index ``k``
    (0 = A), ``r`` clipped below as the puff model clips a puff's travel."""
    return briggs_sigmas(np.maximum(r, MIN_TRAVEL_M), STABILITY_CLASSES[int(k)])


def samples_in_frame(frame: PlumeFrame | None, scn: Scenario, fld, s: dict[str, np.ndarray],
                     t_s: float) -> dict[str, np.ndarray]:
    """The samples ``s`` (columns ``t, x, y, z``: s, m, m, log10 kg/m^3) as the plume frame sees them
    at mission time ``t_s``: re-projected from the wind at their times to the wind at ``t_s``, on the
    frame's lattice (as the maps do); ``s`` itself in the ground frame."""
    if frame is None or not s["t"].size:
        return s
    start = float(scn.plume_options.field_start)
    wd, ws = wind_of(fld, start + s["t"])
    wc = np.asarray(stability_of(fld, start + s["t"]), dtype=float)
    history = StabilityHistory.of(s["t"], wc) if frame.spread is not None else None
    ref = frame.reference(*(float(a) for a in wind_of(fld, start + float(t_s))), float(t_s), history)
    x, y, z = frame.project(s["x"], s["y"], s["z"], wd, ws, ref, scn.sampling.floor_log10, s["t"], wc)
    return {"t": s["t"], "x": x, "y": y, "z": z}
