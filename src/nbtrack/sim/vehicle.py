"""One vehicle and one step of a team: the only per-vehicle step, shared by the mission and the harness.

A :class:`Vehicle` is a UAV as the paper's loop sees it: its state ``(x, y, vx, vy)`` (m, m/s),
its own map, its sampler and assigned level, its current sampling point (SPEC decision 4) and its
two random generators (measurement noise, sampler ties). :func:`team_step` advances a team by one
T_s (SPEC "The system in one picture")::

    1. measure  every live vehicle dwells on its point; once processed it samples (own map)
    2. share    the caller's exchange of samples (range graph, faults; or all / none)
    3. plan     a new sampling point where none is pending
    4. fly      the caller's pilot moves the team: the distributed MPC on the double
                integrator (:class:`MPCPilot`), or straight lines at v_max (:class:`StraightPilot`,
                the sampler harness)

Random streams (one policy for every caller, :func:`generators`): each vehicle's noise and sampler
generators are spawned from the run's seed, ``SeedSequence(seed).spawn(2 n)``, noise first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from .. import plant
from ..config import Sampling
from ..mapping import ProbabilisticMap
from ..plume.dynamic import stability_of, wind_of
from ..sampling import PointEvent, PointStatus, Proposal, Sampler, SamplingPoints, measure


def generators(seed: int, n: int) -> list[tuple[np.random.Generator, np.random.Generator]]:
    """``(noise, sampler)`` generators of ``n`` vehicles from ``seed``: ``SeedSequence(seed).spawn(2 n)``,
    the first ``n`` for the noise. (A run's fault generator is spawned after these.)"""
    seeds = np.random.SeedSequence(seed).spawn(2 * n)
    return [(np.random.default_rng(seeds[v]), np.random.default_rng(seeds[n + v])) for v in range(n)]


class Vehicle:
    """A UAV: state, map, sampler, level, sampling point and random generators.

    Parameters
    ----------
    index:
        Its index in the team (the map's owner number).
    start:
        Start position ``(x, y)``, m; it starts at rest.
    level:
        Assigned concentration level, kg m-3.
    sampler:
        Its strategy (bound to the team where it takes a team context).
    map:
        Its own map (empty).
    sampling:
        The sampling section (noise, floor, lifetime, dwell).
    rngs:
        Its ``(noise, sampler)`` generators (:func:`generators`).
    """

    def __init__(self, index: int, start, level: float, sampler: Sampler, map: ProbabilisticMap,
                 sampling: Sampling, rngs: tuple[np.random.Generator, np.random.Generator]):
        self.index = int(index)
        self.state = np.array([float(start[0]), float(start[1]), 0.0, 0.0])
        self.level = float(level)
        self.sampler = sampler
        self.map = map
        self.sampling = sampling
        self.noise_rng, self.sampler_rng = rngs
        self.points = SamplingPoints(map.grid, sampling.lifetime, sampling.dwell)
        self.alive = True
        self.proposals = 0  #: sampling points drawn so far
        #: The last two-stage decision (``None`` for samplers without ``select``).
        self.last_proposal: Proposal | None = None

    @property
    def position(self) -> np.ndarray:
        """``(x, y)``, m (a view of the state)."""
        return self.state[:2]

    # --- the phases of a step ---------------------------------------------------------------
    def measure(self, fld, t: float) -> tuple[PointEvent, float | None]:
        """Phase 1: dwell at ``t`` s; when the point is processed, measure the true field there with
        noise (log10, SPEC decision 1) and record it in the own map. Returns the bookkeeping's event
        and the measured log10 value (None unless processed)."""
        event = self.points.update(float(self.state[0]), float(self.state[1]), t)
        if event.status is not PointStatus.PROCESSED:
            return event, None
        p, s = event.point, self.sampling
        z = measure(fld, p.x, p.y, s.noise_variance, s.floor, self.noise_rng)
        wind = None
        if self.map.frame is not None:  # a map in the plume frame: the wind measured on board with the sample
            d, u = wind_of(fld, t)
            wind = (float(d), float(u), float(stability_of(fld, t)))
        self.map.record(t, p.x, p.y, z, wind)
        return event, z

    def plan(self, t: float) -> None:
        """Phase 3: a new sampling point (created at ``t`` s) from the sampler if none is pending."""
        if self.points.point is not None:
            return
        select = getattr(self.sampler, "select", None)  # two-stage samplers expose their decision
        pos = (float(self.state[0]), float(self.state[1]))
        if select is None:
            x, y = self.sampler.propose(self.map, pos, self.level, self.sampler_rng)
        else:
            self.last_proposal = select(self.map, pos, self.level, self.sampler_rng)
            x, y = self.last_proposal.x, self.last_proposal.y
        self.proposals += 1
        self.points.assign(x, y, t)

    @property
    def target(self) -> tuple[float, float]:
        """The current sampling point ``(x, y)``, m (NaN when none)."""
        p = self.points.point
        return (p.x, p.y) if p is not None else (math.nan, math.nan)

    def lose(self) -> None:
        """The vehicle is gone: it stops where it is and draws no more points."""
        self.alive = False
        self.state[2:] = 0.0
        self.points.point = None

    # --- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """What a step changes: state, level, alive, point bookkeeping, generators, map, counters."""
        return {"state": self.state.copy(), "level": self.level, "alive": self.alive,
                "points": self.points.state_dict(), "proposals": self.proposals,
                "rng": {"noise": self.noise_rng.bit_generator.state, "sampler": self.sampler_rng.bit_generator.state},
                "map": self.map.state_dict()}

    def load_state(self, d: dict) -> None:
        """Restore what :meth:`state_dict` returned (into a vehicle built from the same scenario)."""
        state = np.asarray(d["state"], dtype=float)
        if state.shape != (4,):
            raise ValueError(f"vehicle {self.index}: a state of 4 numbers expected, got shape {state.shape}")
        self.state = state.copy()
        self.level, self.alive = float(d["level"]), bool(d["alive"])
        self.points.load_state(d["points"])
        self.proposals = int(d["proposals"])
        self.noise_rng.bit_generator.state = d["rng"]["noise"]
        self.sampler_rng.bit_generator.state = d["rng"]["sampler"]
        self.map.load_state(d["map"])


# --- pilots: phase 4 ------------------------------------------------------------------------------
@dataclass
class Flight:
    """What phase 4 did: the new states (n, 4), the applied inputs (n, 2) m/s^2 and the controller's
    ``(vehicle, SolveInfo)`` of every solve (empty without a controller)."""

    states: np.ndarray
    inputs: np.ndarray
    solves: list = field(default_factory=list)


class Pilot(Protocol):
    """Moves the team one step towards its sampling points."""

    def fly(self, states: np.ndarray, targets: np.ndarray, alive: np.ndarray) -> Flight:
        ...

    def cold_start(self) -> None:
        """Forget any warm solver state (a pilot without solvers does nothing)."""
        ...


class MPCPilot:
    """The paper's pilot: every vehicle's own MILP (:class:`~nbtrack.control.DistributedMPC`), then the
    double integrator. A lost vehicle is in no subsystem (its position hidden at infinity) and stays put."""

    def __init__(self, mpc, sample_time: float, n_vehicles: int, plans=None):
        self.mpc = mpc
        self.sample_time = float(sample_time)
        self.n_vehicles = int(n_vehicles)
        #: the communicated plans (:class:`~nbtrack.control.plans.PlanCoordinator`) or None (the paper's scheme)
        self.plans = plans

    def deliver(self, components) -> None:
        """This step's message exchange: the plans travel with the samples (the components of the links
        that carried them)."""
        if self.plans is not None:
            self.plans.deliver(components)

    def fly(self, states: np.ndarray, targets: np.ndarray, alive: np.ndarray) -> Flight:
        n = states.shape[0]
        seen = states if alive.all() else np.where(alive[:, None], states, [np.inf, np.inf, 0.0, 0.0])
        if self.plans is not None:
            inputs, solves = self.plans.fly(states, seen, targets, alive)
        else:
            inputs, solves = np.zeros((n, 2)), []
            for v in np.flatnonzero(alive):
                inputs[v], info = self.mpc.control(int(v), seen, targets)
                solves.append((int(v), info))
        moved = plant.step(states, inputs, self.sample_time)
        moved[~alive] = states[~alive]
        return Flight(moved, inputs, solves)

    def cold_start(self) -> None:
        """Restart every controller's solvers cold (their plans are kept)."""
        self.mpc.cold_start()
        if self.plans is not None:
            self.plans.cold_start()

    def state_dict(self) -> dict:
        """Every vehicle's controller memory (its last plan and its age)."""
        out = {"controllers": [self.mpc.controller(v).state_dict() for v in range(self.n_vehicles)]}
        if self.plans is not None:
            out["plans"] = self.plans.state_dict()
        return out

    def load_state(self, d: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        if len(d["controllers"]) != self.n_vehicles:
            raise ValueError(f"{self.n_vehicles} controllers expected, got {len(d['controllers'])}")
        for v, c in enumerate(d["controllers"]):
            self.mpc.controller(v).load_state(c)
        if self.plans is not None:
            self.plans.load_state(d["plans"])


class StraightPilot:
    """The sampler harness's pilot: straight at ``v_max`` towards the point, no controller, no limits
    on acceleration; vehicles may coincide. Inputs are recorded as 0."""

    def __init__(self, v_max: float, sample_time: float):
        self.reach = float(v_max) * float(sample_time)
        self.sample_time = float(sample_time)

    def cold_start(self) -> None:
        """No solvers: nothing to restart."""

    def fly(self, states: np.ndarray, targets: np.ndarray, alive: np.ndarray) -> Flight:
        moved = states.copy()
        for v in np.flatnonzero(alive):
            x, y = step_towards(states[v, 0], states[v, 1], targets[v, 0], targets[v, 1], self.reach)
            moved[v] = (x, y, (x - states[v, 0]) / self.sample_time, (y - states[v, 1]) / self.sample_time)
        return Flight(moved, np.zeros((states.shape[0], 2)))


def step_towards(x: float, y: float, tx: float, ty: float, reach: float) -> tuple[float, float]:
    """Move from ``(x, y)`` straight towards ``(tx, ty)`` by at most ``reach`` m."""
    dx, dy = tx - x, ty - y
    d = math.hypot(dx, dy)
    if d <= reach:
        return tx, ty
    return x + dx * reach / d, y + dy * reach / d


# --- one step of a team ---------------------------------------------------------------------------
@dataclass
class TeamStep:
    """What one :func:`team_step` did: the states at its start (n, 4), the targets flown to (n, 2, NaN
    where none), the :class:`Flight`, the samples taken ``(vehicle, point, z)`` and the vehicles whose
    point expired unprocessed."""

    states: np.ndarray
    targets: np.ndarray
    flight: Flight
    samples: list
    expired: list


def team_step(vehicles: list[Vehicle], fld, t: float, pilot: Pilot,
              share: Callable[[np.ndarray], None] | None = None) -> TeamStep:
    """Advance ``vehicles`` by one step at time ``t`` s in the true field ``fld`` (module doc).

    ``share(positions)`` exchanges samples after the measurements (positions (n, 2) at the step's
    start); ``None`` shares nothing. The vehicles' states are updated to the pilot's new states.
    """
    live = [v for v in vehicles if v.alive]
    states = np.array([v.state for v in vehicles]).reshape(-1, 4)
    samples, expired = [], []
    for v in live:  # 1. measure
        event, z = v.measure(fld, t)
        if z is not None:
            samples.append((v.index, event.point, z))
        elif event.status is PointStatus.EXPIRED:
            expired.append(v.index)
    if share is not None:  # 2. share
        share(states[:, :2].copy())
    for v in live:  # 3. plan
        v.plan(t)
    targets = np.array([v.target for v in vehicles], dtype=float).reshape(-1, 2)
    alive = np.array([v.alive for v in vehicles], dtype=bool)
    flight = pilot.fly(states, targets, alive)  # 4. fly
    for v, new in zip(vehicles, flight.states):
        v.state = new.copy()
    return TeamStep(states, targets, flight, samples, expired)
