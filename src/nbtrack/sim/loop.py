"""The closed loop: plume, maps, samplers and the distributed MPC, one T_s step at a time.

This is the only module that knows every part. Per step ``k`` (time ``t = k T_s``) each
vehicle, in this order (SPEC "The system in one picture", decisions 4-6):

1. dwells on its sampling point and, once processed (N_m steps inside its cell), measures the
   true field there with Gaussian noise (log10 space) and adds the sample to its own map;
2. exchanges samples with every vehicle of its connected component of the range graph
   (``comm_range``, multi-hop, no delay);
3. draws a new sampling point when it has none, its point was processed, or it expired
   (T_life from creation);
4. solves its own MILP over its local subsystem and applies its own first input; the true
   motion is the double integrator.

A run is a function of its scenario, field and seed: every random draw comes from generators
spawned from ``scenario.seed``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import metrics
from ..control import DistributedMPC, MPCParams, double_integrator_step
from ..errors import InputError
from ..mapping import Exchange
from ..plume import Field, default_plume, read_field
from ..sampling import PointStatus, SamplingParams, SamplingPoints, make_sampler, measure
from ..sampling.baselines import TeamContext, bind_team
from ..scenario import Scenario, paper_scenario
from .recorder import Recorder
from .results import Result, evaluate, write_folder


def load_field(scn: Scenario, plume: str | Path | None = None) -> Field:
    """The field a scenario flies in: ``plume`` if given, else the scenario's (``"default"``)."""
    source = str(plume) if plume is not None else scn.plume
    return default_plume() if source == "default" else read_field(source)


def check_fits(scn: Scenario, fld: Field) -> list[str]:
    """Errors for a scenario that does not fit its field; returns warnings (levels out of range)."""
    g = fld.grid
    for i, v in enumerate(scn.vehicles):
        if not bool(g.contains(*v.start)):
            raise InputError(f"vehicles[{i}].start", list(v.start),
                             f"a position inside the plume's work area x in [{g.xmin:g}, {g.xmax:g}] m, "
                             f"y in [{g.ymin:g}, {g.ymax:g}] m")
    warnings = []
    top = float(fld.values.max())
    for lv in scn.levels:
        if lv > top:
            warnings.append(f"level {lv:g} kg/m3 is above the field's maximum {top:g} kg/m3: "
                            "no contour to track (its F1 will be 1 only if nothing is reconstructed above it)")
    return warnings


def mpc_params(scn: Scenario, fld: Field) -> MPCParams:
    """The controller's parameters from the scenario, Big-M from the field's work area."""
    c = scn.control
    g = fld.grid
    return MPCParams(
        N=c.horizon, T_s=c.sample_time, v_max=c.v_max, a_max=c.a_max, n_gamma=c.n_gamma,
        d_com=c.d_com, d_col=c.d_col, comm_range=scn.comm_range, q_z=c.q_z, q_delta=c.q_delta,
        q_u=c.q_u, n_max=c.n_max, time_limit_s=c.time_limit, formulation=c.formulation,
        xmin=g.xmin, xmax=g.xmax, ymin=g.ymin, ymax=g.ymax,
    )


def sampling_params(scn: Scenario) -> SamplingParams:
    """The sampler's parameters from the scenario."""
    s = scn.sampling
    return SamplingParams(
        d_act=s.action_range, d_imp=s.impact_range, n_c=s.n_candidates, t_life=s.lifetime,
        r_i=s.correlation, sigma2=s.noise_variance, n_m=s.dwell, floor=s.floor,
    )


def team_context(scn: Scenario, fld: Field, vehicle: int) -> TeamContext:
    """What a team-aware sampler (the lawnmower) is told: its index, team size, area, T_sim, limits."""
    c = scn.control
    return TeamContext(vehicle, len(scn.vehicles), fld.grid, scn.duration, c.d_com, c.v_max, c.a_max)


class Mission:
    """The state of a running mission; :meth:`step` advances it by one T_s."""

    def __init__(self, scn: Scenario, fld: Field):
        self.scenario = scn
        self.field = fld
        self.warnings = check_fits(scn, fld)
        n = len(scn.vehicles)
        self.dt = scn.control.sample_time
        self.state = np.zeros((n, 4))
        self.state[:, :2] = [v.start for v in scn.vehicles]
        self.levels = np.array([v.level for v in scn.vehicles])
        seeds = np.random.SeedSequence(scn.seed).spawn(2 * n)
        self.noise_rng = [np.random.default_rng(s) for s in seeds[:n]]
        self.sampler_rng = [np.random.default_rng(s) for s in seeds[n:]]
        sp = sampling_params(scn)
        self.sampling = sp
        self.maps = [sp.new_map(fld.grid, v) for v in range(n)]
        self.exchange = Exchange(self.maps)
        self.samplers = [bind_team(make_sampler(v.strategy or scn.sampling.strategy, sp), team_context(scn, fld, i))
                         for i, v in enumerate(scn.vehicles)]
        self.points = [SamplingPoints(fld.grid, sp.t_life, sp.n_m) for _ in range(n)]
        self.mpc = DistributedMPC(mpc_params(scn, fld))
        self.record = Recorder(n, scn.steps)
        self.k = 0

    @property
    def n(self) -> int:
        return self.state.shape[0]

    @property
    def t(self) -> float:
        """Simulated time at the start of the next step, s."""
        return self.k * self.dt

    # --- the four phases of a step --------------------------------------------------------
    def _measure(self) -> None:
        """Phase 1: dwell, and measure where a sampling point has been processed."""
        for v in range(self.n):
            x, y = self.state[v, :2]
            event = self.points[v].update(float(x), float(y), self.t)
            if event.status is PointStatus.PROCESSED:
                self._take_sample(v, event.point.x, event.point.y)

    def _take_sample(self, v: int, x: float, y: float) -> None:
        """Vehicle ``v`` measures the cell centred at ``(x, y)`` m and records it in its own map."""
        sp = self.sampling
        z = measure(self.field, x, y, sp.sigma2, sp.floor, self.noise_rng[v])
        self.maps[v].record(self.t, x, y, z)
        true = float(self.field.at(x, y))
        self.record.samples.append((self.t, v, x, y, 10.0**z, true, float(self.levels[v])))

    def _share(self, positions: np.ndarray) -> None:
        """Phase 2: exchange samples within each connected component of the range graph."""
        self.exchange.share(positions, self.scenario.comm_range)

    def _plan_points(self) -> None:
        """Phase 3: a new sampling point where none is pending (processed or expired)."""
        for v in range(self.n):
            points = self.points[v]
            if points.point is None:
                x, y = self.samplers[v].propose(self.maps[v], self.state[v, :2], float(self.levels[v]),
                                                self.sampler_rng[v])
                points.assign(x, y, self.t)

    def _control(self) -> tuple[np.ndarray, np.ndarray]:
        """Phase 4: every vehicle's own first input from its own MILP (m/s^2, shape (n, 2))."""
        targets = np.array([[p.point.x, p.point.y] for p in self.points])
        inputs, infos = self.mpc.step(self.state, targets)
        for v, info in enumerate(infos):
            self.record.solve_seconds.append(info.solve_time_s)
            if info.fallback:
                self.record.fallbacks += 1
                self.record.fallback_log.append({"t": self.t, "vehicle": v, "reason": info.fallback_reason,
                                                 "state": self.state.tolist(), "targets": targets.tolist()})
        return inputs, targets

    def step(self) -> None:
        """Advance the mission by one sample time."""
        rec, k = self.record, self.k
        positions = self.state[:, :2].copy()
        self._measure()
        self._share(positions)
        self._plan_points()
        inputs, targets = self._control()
        rec.trajectory[k] = np.column_stack([self.state, inputs, targets])
        d = metrics.pair_distances(positions)[np.triu_indices(self.n, k=1)]
        rec.max_pair[k] = d.max() if d.size else 0.0
        rec.min_pair[k] = d.min() if d.size else np.inf
        rec.within_dcom[k] = bool(np.all(d <= self.scenario.control.d_com))
        rec.connected[k] = metrics.is_connected(positions, self.scenario.comm_range)
        rec.min_pair_between_steps[k] = metrics.min_distance_between_steps(
            positions, self.state[:, 2:], inputs, self.dt)
        self.state = double_integrator_step(self.state, inputs, self.dt)
        self.k += 1
        rec.done = self.k

    def on_level_now(self) -> float:
        """Share of all samples so far that lie on their vehicle's level (for the progress bar)."""
        rows = self.record.samples
        if not rows:
            return float("nan")
        true = np.log10(np.array([r[5] for r in rows]))
        lv = np.log10(np.array([r[6] for r in rows]))
        return float(np.mean(np.abs(true - lv) <= metrics.ON_LEVEL_DECADES))


def run(scenario: Scenario | None = None, field: Field | None = None, *, out: str | Path | None = None,
        progress: bool | None = None, steps: int | None = None) -> Result:
    """Fly a whole mission and evaluate it; the Python API equal to ``nbtrack run``.

    Parameters
    ----------
    scenario:
        The mission (default: :func:`~nbtrack.scenario.paper_scenario`).
    field:
        The true field (default: the scenario's ``plume``).
    out:
        Results folder to write (nothing is written when ``None``).
    progress:
        Show a progress bar (default: the scenario's ``output.progress``).
    steps:
        Stop after this many steps (default: the whole ``duration``).
    """
    scn = scenario if scenario is not None else paper_scenario()
    fld = field if field is not None else load_field(scn)
    mission = Mission(scn, fld)
    total = scn.steps if steps is None else min(int(steps), scn.steps)
    show = scn.output.progress if progress is None else progress
    start = time.perf_counter()
    with tqdm(total=total, disable=not show, unit="step", dynamic_ncols=True) as bar:
        for k in range(total):
            mission.step()
            if show and (k % 300 == 299 or k == total - 1):
                bar.set_postfix_str(f"t={mission.t / 3600:.2f} h samples={len(mission.record.samples)} "
                                    f"on-level={mission.on_level_now():.2f}", refresh=False)
                bar.update(k + 1 - bar.n)
    wall = time.perf_counter() - start
    values, final = evaluate(mission.record, fld, scn, wall)
    values["warnings"] = mission.warnings
    result = Result(scn, fld, mission.record, values, reconstruction_log10=final)
    if out is not None:
        result.out = write_folder(Path(out), result)
    return result
