"""Seeded random subsystem states for benchmarks and equality tests.

Three kinds of controller step, each with 3 vehicles by default (positions in m,
velocities in m/s, inside the work area and the speed polygon):

- ``"typical"``: vehicles 300-2000 m apart, each 50-400 m from its target;
- ``"near_collision"``: a pair 25-60 m apart flying at each other, targets behind the
  other vehicle; the others hundreds of metres away;
- ``"connectivity"``: a pair 2900-2995 m apart (polygonal) whose targets pull it apart.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .params import MPCParams
from .subsystem import polygonal_norm

KINDS = ("typical", "near_collision", "connectivity")


def _unit(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


def _velocity(rng: np.random.Generator, params: MPCParams, frac: float = 0.9) -> np.ndarray:
    return _unit(rng.uniform(0, 2 * np.pi)) * rng.uniform(0, frac * params.control.v_face)


def random_situation(kind: str, rng: np.random.Generator, params: MPCParams | None = None,
                     n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """States (n, 4) and targets (n, 2) of one random step of ``kind``."""
    p = MPCParams() if params is None else params
    if kind not in KINDS:
        raise InputError("kind", kind, " or ".join(KINDS))
    a, v_face = p.area, p.control.v_face
    centre = np.array([(a.xmin + a.xmax) / 2, (a.ymin + a.ymax) / 2])
    pos, vel, tgt = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    start = 0
    if kind in ("near_collision", "connectivity") and n >= 2:
        axis = _unit(rng.uniform(0, 2 * np.pi))
        if kind == "near_collision":
            gap = rng.uniform(25.0, 60.0)
            speed = rng.uniform(0.0, 0.8 * v_face, size=2)
            pos[0], pos[1] = centre - axis * gap / 2, centre + axis * gap / 2
            vel[0], vel[1] = axis * speed[0], -axis * speed[1]
            tgt[0], tgt[1] = pos[1] + axis * rng.uniform(100, 300), pos[0] - axis * rng.uniform(100, 300)
        else:
            gap = rng.uniform(2900.0, 2995.0)
            w = axis * gap
            w *= gap / polygonal_norm(w, p.control.n_gamma)  # polygonal distance = gap
            pos[0], pos[1] = centre - w / 2, centre + w / 2
            vel[0], vel[1] = -axis * rng.uniform(0, 0.8 * v_face), axis * rng.uniform(0, 0.8 * v_face)
            tgt[0], tgt[1] = pos[0] - axis * rng.uniform(100, 500), pos[1] + axis * rng.uniform(100, 500)
        start = 2
    for v in range(start, n):
        while True:  # place away from the others, within the work area
            cand = centre + _unit(rng.uniform(0, 2 * np.pi)) * rng.uniform(300.0, 1200.0)
            if start == 0 and v == 0:
                cand = centre + rng.uniform(-500, 500, size=2)
            if all(np.hypot(*(cand - pos[j])) >= 300.0 for j in range(v)):
                break
        pos[v] = cand
        vel[v] = _velocity(rng, p)
        tgt[v] = cand + _unit(rng.uniform(0, 2 * np.pi)) * rng.uniform(50.0, 400.0)
    lo, hi = np.array([a.xmin, a.ymin]) + 1.0, np.array([a.xmax, a.ymax]) - 1.0
    tgt = np.clip(tgt, lo, hi)
    return np.hstack([np.clip(pos, lo, hi), vel]), tgt
