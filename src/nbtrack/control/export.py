"""Export one controller step's MILP (``nbtrack milp-export``).

The step is described by a mapping like the STATE.json file::

    {"vehicles": [{"x": .., "y": .., "vx": .., "vy": .., "target": [xs, ys]}, ...],
     "params": {"n_gamma": 8, "formulation": "paper", ..., "comm_range": 4000.0}}

The controlled vehicle comes first. ``params`` are optional overrides of the scenario's
``[control]`` section, by its field names (:class:`nbtrack.config.Control`: ``horizon``,
``sample_time``, ``time_limit``, ``formulation``, ``com_polygon``, ``collision_margin``, ...),
plus an optional ``comm_range`` (m); the defaults are the scenario's (formulation "fast", the
inscribed d_com polygon, the between-steps collision margin) on the default 10 km x 10 km work
area. Overrides may also be given at the top level.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from .formulation import Models, make_formulation
from .params import MPCParams


#: Most vehicles in one exported step (the scenario's control.n_max allows 8).
MAX_VEHICLES = 8


def _number(value, where: str, source: str | None) -> float:
    """A finite JSON number (not a string, not a boolean)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise InputError(where, value, "a finite number", source)
    return float(value)


def parse_state(doc: object, source: str | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """States (n, 4), targets (n, 2) and parameter overrides from a STATE mapping (strict types)."""
    if not isinstance(doc, dict) or "vehicles" not in doc:
        raise InputError("vehicles", None, "a JSON object with a 'vehicles' list", source)
    vehicles = doc["vehicles"]
    if not isinstance(vehicles, list) or not 1 <= len(vehicles) <= MAX_VEHICLES:
        raise InputError("vehicles", vehicles, f"a list of 1 to {MAX_VEHICLES} vehicles", source)
    states, targets = [], []
    for i, veh in enumerate(vehicles):
        if not isinstance(veh, dict) or set(veh) != {"x", "y", "vx", "vy", "target"}:
            raise InputError(f"vehicles[{i}]", veh, 'an object with exactly "x", "y", "vx", "vy" and '
                             '"target": [xs, ys]', source)
        states.append([_number(veh[k], f"vehicles[{i}].{k}", source) for k in ("x", "y", "vx", "vy")])
        target = veh["target"]
        if not isinstance(target, list) or len(target) != 2:
            raise InputError(f"vehicles[{i}].target", target, "[xs, ys] in m", source)
        targets.append([_number(v, f"vehicles[{i}].target", source) for v in target])
    params = doc.get("params", {})
    if not isinstance(params, dict):
        raise InputError("params", params, "an object of [control] fields (and comm_range)", source)
    overrides = dict(params)
    overrides.update({k: v for k, v in doc.items() if k not in ("vehicles", "params")})
    return np.array(states), np.array(targets), overrides


def export_step(doc: dict, out: str | Path, formulation: str | None = None,
                source: str | None = None) -> dict:
    """Build the step's MILP, solve it with nbtrack's HiGHS backend and write it to ``out``.

    Returns a summary (status, objective, sizes, solve time) for the JSON line.
    """
    st, tg, overrides = parse_state(doc, source)
    if formulation is not None:
        overrides["formulation"] = formulation
    params = MPCParams.from_overrides(overrides, source=source)
    n = st.shape[0]
    form = make_formulation(Models.build(params, sizes=(1, n)), n)
    res = form.write(str(out), st, tg)
    return {"status": res.status, "objective": res.objective if res.has_solution else None,
            "formulation": params.control.formulation, "n_vehicles": int(st.shape[0]),
            "n_binaries": int(form.n_binaries), "solve_time_s": res.time_s, "out": str(out)}


def load_state(path: str | Path) -> dict:
    """Read a STATE.json file; problems (missing, not UTF-8, not JSON) raise :class:`InputError`."""
    from ..files import read_text

    text = read_text(path, "STATE.json", "a JSON file")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("STATE.json", str(path), f"valid JSON ({exc.msg}, line {exc.lineno})") from None
