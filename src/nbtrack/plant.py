"""The vehicle's motion: a planar double integrator (paper eq. 2, Section IV-B).

One definition serves the controller (the MLD model's ``A_v``, ``B_v`` are :func:`matrices`),
the simulated UAV (:func:`step`) and the metrics (:func:`positions_during`, the flight between
two steps). State per vehicle ``(x, y, vx, vy)`` in m and m/s, input ``(ax, ay)`` in m/s^2,
held constant over a step of ``T`` s::

    p+ = p + T v + T^2/2 a,    v+ = v + T a
"""

from __future__ import annotations

import numpy as np


def matrices(T: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_v, B_v)`` of eq. 2 for one vehicle and a step of ``T`` s: shapes (4, 4) and (4, 2)."""
    A = np.array([[1, 0, T, 0], [0, 1, 0, T], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)
    B = np.array([[T * T / 2, 0], [0, T * T / 2], [T, 0], [0, T]], dtype=float)
    return A, B


def step(states: np.ndarray, inputs: np.ndarray, T: float) -> np.ndarray:
    """States after one step of ``T`` s: ``states`` (n, 4), ``inputs`` (n, 2); a new (n, 4) array."""
    st = np.asarray(states, dtype=float).reshape(-1, 4)
    a = np.asarray(inputs, dtype=float).reshape(-1, 2)
    out = st.copy()
    out[:, :2] += T * st[:, 2:] + 0.5 * T * T * a
    out[:, 2:] += T * a
    return out


def positions_during(positions: np.ndarray, velocities: np.ndarray, inputs: np.ndarray,
                     times: np.ndarray) -> np.ndarray:
    """Positions (len(times), n, 2), m, at ``times`` s into a step that starts at ``positions`` (n, 2)
    with ``velocities`` (n, 2) and constant ``inputs`` (n, 2)."""
    t = np.asarray(times, dtype=float)[:, None, None]
    return positions[None] + t * velocities[None] + 0.5 * t**2 * inputs[None]
