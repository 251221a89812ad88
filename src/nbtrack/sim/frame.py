"""The plume frame of a mission (``sampling.map_frame = "plume"``, docs/dynamic.md): the frame the
scenario and its field define, and the team's samples as seen at a time in it.

One :class:`~nbtrack.mapping.frame.PlumeFrame` serves the vehicles' maps (each sample recorded
with the wind measured on board, :meth:`nbtrack.sim.vehicle.Vehicle.measure`) and the map at t of
the metrics, the figures and ``nbtrack animate`` (:func:`samples_in_frame`, the wind read from
the field's schedule at the sample times: the wind is uniform in the puff model, so it is the
wind the vehicle measured).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..mapping.frame import PlumeFrame
from ..plume.dynamic import source_of, wind_of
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
    return PlumeFrame((float(source[0]), float(source[1])), sp.frame_dilution)


def samples_in_frame(frame: PlumeFrame | None, scn: Scenario, fld, s: dict[str, np.ndarray],
                     t_s: float) -> dict[str, np.ndarray]:
    """The samples ``s`` (columns ``t, x, y, z``: s, m, m, log10 kg/m^3) as the plume frame sees them
    at mission time ``t_s``: re-projected from the wind at their times to the wind at ``t_s``, on the
    frame's lattice (as the maps do); ``s`` itself in the ground frame."""
    if frame is None or not s["t"].size:
        return s
    start = float(scn.plume_options.field_start)
    wd, ws = wind_of(fld, start + s["t"])
    ref = frame.reference(*(float(a) for a in wind_of(fld, start + float(t_s))))
    x, y, z = frame.project(s["x"], s["y"], s["z"], wd, ws, ref, scn.sampling.floor_log10)
    return {"t": s["t"], "x": x, "y": y, "z": z}
