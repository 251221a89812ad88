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


def parse_state(doc: object, source: str | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """States (n, 4), targets (n, 2) and parameter overrides from a STATE mapping."""
    if not isinstance(doc, dict) or "vehicles" not in doc:
        raise InputError("vehicles", None, "a JSON object with a 'vehicles' list", source)
    vehicles = doc["vehicles"]
    if not isinstance(vehicles, list) or not vehicles:
        raise InputError("vehicles", vehicles, "a non-empty list of vehicles", source)
    states, targets = [], []
    for i, veh in enumerate(vehicles):
        try:
            states.append([float(veh[k]) for k in ("x", "y", "vx", "vy")])
            tx, ty = veh["target"]
            targets.append([float(tx), float(ty)])
        except (KeyError, TypeError, ValueError):
            raise InputError(f"vehicles[{i}]", veh,
                             'numbers "x", "y", "vx", "vy" and "target": [xs, ys]', source) from None
    st, tg = np.array(states), np.array(targets)
    if not (np.all(np.isfinite(st)) and np.all(np.isfinite(tg))):
        raise InputError("vehicles", "non-finite", "finite numbers", source)
    overrides = dict(doc.get("params", {}) or {})
    overrides.update({k: v for k, v in doc.items() if k not in ("vehicles", "params")})
    return st, tg, overrides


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
    """Read a STATE.json file; problems raise :class:`InputError`."""
    p = Path(path)
    try:
        return json.loads(p.read_text())
    except OSError as exc:
        raise InputError("STATE.json", str(p), f"a readable file ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError("STATE.json", str(p), f"valid JSON ({exc.msg}, line {exc.lineno})") from None
