"""Injected faults: lost vehicles and lost messages (issue 9).

What a fault means in the simulation (the scenario's ``[faults]`` section):

Vehicle loss (``[[faults.vehicle_loss]] vehicle, at, reassign``)
    From the first step at or after ``at`` s the vehicle is gone for good: it stops where it is
    (velocity 0), takes no samples, draws no sampling points, sends and receives nothing, is in
    no one's MPC subsystem and in no pair metric (distances, connectivity, d_com share are over
    the remaining vehicles). Its trajectory rows are NaN from then on. Samples it shared before
    the loss stay in the others' maps; those it never shared are lost with it. With
    ``reassign = true`` its level is taken over by the nearest remaining vehicle, preferring one
    whose own level another remaining vehicle also tracks (so no level is dropped when that can
    be avoided); the taker draws a new sampling point for its new level at once.
Message drop (``faults.message_drop = p``)
    Every step, every link of the range graph (a pair within ``comm_range``) independently fails
    to carry that step's sample exchange with probability ``p``. Samples then flow over the
    connected components of the surviving links (multi-hop, as without faults).
Outages (``[[faults.outages]] start, end, vehicles``)
    During ``[start, end)`` s every link touching one of ``vehicles`` (all links when empty)
    is down.

Communication faults affect the exchange of map samples only; the MPC still knows the states and
sampling points of the vehicles in range (an assumed separate low-rate state channel), so
collision avoidance and connectivity keeping are unaffected. A dropped exchange is not lost:
:class:`nbtrack.mapping.Exchange` remembers per pair what has been delivered and re-sends the
rest at the next contact.

Random drops use their own generator (spawned from the scenario seed after the existing ones),
so runs without faults draw exactly what they drew before faults existed.
"""

from __future__ import annotations

import numpy as np

from ..config import Faults, VehicleLoss


def generator(seed: int, n_vehicles: int) -> np.random.Generator:
    """The fault generator of a run: ``SeedSequence(seed)``'s child ``2 n`` (spawned after the
    vehicles' noise and sampler generators, :func:`nbtrack.sim.vehicle.generators`), so a run
    without faults draws exactly what it drew before faults existed."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(2 * n_vehicles + 1)[-1])


def due_losses(faults: Faults, alive: np.ndarray, t: float) -> list[VehicleLoss]:
    """The losses (in scenario order) of vehicles still alive whose time ``at`` s has come by ``t`` s."""
    return [loss for loss in faults.vehicle_loss if alive[loss.vehicle] and loss.at <= t + 1e-9]


def pick_taker(lost: int, positions: np.ndarray, alive: np.ndarray, levels: np.ndarray) -> int | None:
    """The vehicle that takes over ``lost``'s level: the nearest alive one, spares first (ties by index).

    A spare is a vehicle whose level another alive vehicle also tracks. ``positions`` (n, 2) m.
    Returns None when no vehicle is left.
    """
    others = [v for v in np.flatnonzero(alive) if v != lost]
    if not others:
        return None
    dist = {v: float(np.hypot(*(positions[v] - positions[lost]))) for v in others}

    def spare(v: int) -> bool:
        return any(np.isclose(levels[w], levels[v], rtol=1e-12) for w in others if w != v)

    return int(min(others, key=lambda v: (not spare(v), dist[v], v)))


def delivered_links(faults: Faults, positions: np.ndarray, alive: np.ndarray, comm_range: float, t: float,
                    rng: np.random.Generator, counts: dict) -> np.ndarray:
    """Adjacency (n, n) of the links that carry this step's sample exchange.

    A link joins two alive vehicles within ``comm_range`` m that are not in an outage at ``t`` s
    and whose exchange was not dropped. With ``message_drop > 0`` exactly ``n (n - 1) / 2`` uniforms
    are drawn from ``rng`` every step, whatever the geometry, so the stream stays aligned.
    ``counts["links_dropped"]`` and ``counts["links_in_outage"]`` are increased by the links lost.
    """
    p = np.asarray(positions, dtype=float)
    n = len(p)
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    adj = (d2 <= comm_range * comm_range) & alive[:, None] & alive[None, :]
    np.fill_diagonal(adj, False)
    down = _outage_mask(faults, n, t)
    counts["links_in_outage"] += int(np.triu(adj & down).sum())
    adj &= ~down
    if faults.message_drop > 0:
        iu = np.triu_indices(n, k=1)
        drop = np.zeros((n, n), dtype=bool)
        drop[iu] = rng.random(iu[0].size) < faults.message_drop
        drop |= drop.T
        counts["links_dropped"] += int(np.triu(adj & drop).sum())
        adj &= ~drop
    return adj


def _outage_mask(faults: Faults, n: int, t: float) -> np.ndarray:
    """Links (n, n) down because of an outage covering ``t`` s."""
    down = np.zeros((n, n), dtype=bool)
    for out in faults.outages:
        if out.start - 1e-9 <= t < out.end - 1e-9:
            if not out.vehicles:
                down[:] = True
            else:
                hit = np.zeros(n, dtype=bool)
                hit[list(out.vehicles)] = True
                down |= hit[:, None] | hit[None, :]
    return down
