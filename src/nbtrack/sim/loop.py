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
spawned from ``scenario.seed``. Faults (lost vehicles, lost messages) are injected as
:mod:`nbtrack.sim.faults` defines; checkpoints (:mod:`nbtrack.sim.checkpoint`) are written every
``output.checkpoint_minutes`` and :func:`resume` continues one to the same results as a run that
was never stopped. Ctrl-C stops a run at the end of the current step, writes a checkpoint and the
partial results, and raises :class:`RunInterrupted`.
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import metrics
from ..control import DistributedMPC, MPCParams
from ..errors import InputError
from ..mapping import Exchange
from ..mapping.sharing import components
from ..plant import step as double_integrator_step
from ..plume import Field, default_plume, read_field
from ..sampling import PointStatus, SamplingParams, SamplingPoints, make_sampler, measure
from ..sampling.baselines import TeamContext, bind_team
from ..scenario import Scenario, from_toml, paper_scenario
from . import checkpoint, faults
from .recorder import Recorder, write_faults
from .results import Result, evaluate, write_folder


#: Distances within this of a limit count as meeting it, m (the solver's feasibility tolerance
#: is 1e-7 on rows of order 1e3 m; a pair held at d_com lands at d_com + 1e-11 m).
DISTANCE_TOL_M = 1e-6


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
    if len(scn.vehicles) > scn.control.n_max:
        warnings.append(f"{len(scn.vehicles)} vehicles but control.n_max = {scn.control.n_max}: each vehicle "
                        "avoids only its n_max - 1 nearest neighbours, so d_col is not guaranteed in dense "
                        "groups (README, 'Safety above n_max'); check min_pair_distance_m")
    top = float(fld.values.max())
    for lv in scn.levels:
        if lv > top:
            warnings.append(f"level {lv:g} kg/m3 is above the field's maximum {top:g} kg/m3: "
                            "no contour to track (its F1 will be 1 only if nothing is reconstructed above it)")
    return warnings


def mpc_params(scn: Scenario, fld: Field) -> MPCParams:
    """The controller's parameters from the scenario, Big-M from the field's work area."""
    return MPCParams(scn.control, fld.grid.bounds, scn.comm_range)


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
    return TeamContext(vehicle, len(scn.vehicles), fld.grid, scn.duration, c.d_com, c.v_max, c.a_max,
                       tuple(v.level for v in scn.vehicles))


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
        self.alive = np.ones(n, dtype=bool)
        root = np.random.SeedSequence(scn.seed)
        seeds = root.spawn(2 * n)
        self.noise_rng = [np.random.default_rng(s) for s in seeds[:n]]
        self.sampler_rng = [np.random.default_rng(s) for s in seeds[n:]]
        self.fault_rng = np.random.default_rng(root.spawn(1)[0])  # after the others: they stay as they were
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
        self.wall_s = 0.0  # wall time spent stepping, s (summed over resumed segments)
        self._field_sha256: str | None = None

    @property
    def n(self) -> int:
        return self.state.shape[0]

    @property
    def t(self) -> float:
        """Simulated time at the start of the next step, s."""
        return self.k * self.dt

    @property
    def field_sha256(self) -> str:
        """Fingerprint of the field (computed once; checkpoints carry it)."""
        if self._field_sha256 is None:
            self._field_sha256 = checkpoint.field_fingerprint(self.field)
        return self._field_sha256

    @property
    def live(self) -> list[int]:
        """Indices of the vehicles not lost."""
        return np.flatnonzero(self.alive).tolist()

    # --- faults -----------------------------------------------------------------------------
    def _lose_vehicles(self) -> None:
        """Take out the vehicles whose loss time has come (see :mod:`nbtrack.sim.faults`)."""
        for loss in faults.due_losses(self.scenario.faults, self.alive, self.t):
            v = loss.vehicle
            self.alive[v] = False
            self.state[v, 2:] = 0.0
            self.points[v].point = None
            event = {"t": self.t, "event": "vehicle_lost", "vehicle": v, "position": self.state[v, :2].tolist(),
                     "level": float(self.levels[v]), "reassigned_to": None}
            if loss.reassign:
                taker = faults.pick_taker(v, self.state[:, :2], self.alive, self.levels)
                if taker is not None:
                    event["reassigned_to"], event["taker_previous_level"] = taker, float(self.levels[taker])
                    self.levels[taker] = self.levels[v]
                    self.points[taker].point = None  # a new point for the new level in phase 3
            self.record.events.append(event)

    # --- the four phases of a step --------------------------------------------------------
    def _measure(self) -> None:
        """Phase 1: dwell, and measure where a sampling point has been processed."""
        for v in self.live:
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
        """Phase 2: exchange samples within each connected component of the (delivered) range graph."""
        scn = self.scenario
        if self.alive.all() and not scn.faults.comm:
            self.exchange.share(positions, scn.comm_range)
            return
        adj = faults.delivered_links(scn.faults, positions, self.alive, scn.comm_range, self.t, self.fault_rng,
                                     self.record.comm)
        self.exchange.share_components(components(adj))

    def _plan_points(self) -> None:
        """Phase 3: a new sampling point where none is pending (processed or expired)."""
        for v in self.live:
            points = self.points[v]
            if points.point is None:
                x, y = self.samplers[v].propose(self.maps[v], self.state[v, :2], float(self.levels[v]),
                                                self.sampler_rng[v])
                points.assign(x, y, self.t)

    def _control(self) -> tuple[np.ndarray, np.ndarray]:
        """Phase 4: every vehicle's own first input from its own MILP (m/s^2, shape (n, 2)).

        A lost vehicle gets no input and is in no subsystem (its position is hidden at infinity).
        """
        targets = np.array([[p.point.x, p.point.y] if p.point is not None else [np.nan, np.nan]
                            for p in self.points]).reshape(-1, 2)
        if self.alive.all():
            inputs, infos = self.mpc.step(self.state, targets)
            pairs = list(enumerate(infos))
        else:
            seen = self.state.copy()
            seen[~self.alive, :2] = np.inf
            inputs, pairs = np.zeros((self.n, 2)), []
            for v in self.live:
                inputs[v], info = self.mpc.control(v, seen, targets)
                pairs.append((v, info))
        for v, info in pairs:
            self.record.solve_seconds.append(info.solve_time_s)
            if info.fallback:
                self.record.fallbacks += 1
                self.record.fallback_log.append({"t": self.t, "vehicle": v, "reason": info.fallback_reason,
                                                 "state": self.state.tolist(), "targets": targets.tolist()})
        return inputs, targets

    def step(self) -> None:
        """Advance the mission by one sample time."""
        rec, k = self.record, self.k
        self._lose_vehicles()
        rec.reserve(k + 1)
        positions = self.state[:, :2].copy()
        self._measure()
        self._share(positions)
        self._plan_points()
        inputs, targets = self._control()
        rec.trajectory[k] = np.column_stack([self.state, inputs, targets])
        rec.trajectory[k, ~self.alive] = np.nan
        self._record_team(k, positions, inputs)
        moved = double_integrator_step(self.state, inputs, self.dt)
        moved[~self.alive] = self.state[~self.alive]
        self.state = moved
        self.k += 1
        rec.done = self.k

    def _record_team(self, k: int, positions: np.ndarray, inputs: np.ndarray) -> None:
        """Pair metrics of step ``k`` over the vehicles not lost."""
        rec, live = self.record, self.alive
        p = positions[live]
        d = metrics.pair_distances(p)[np.triu_indices(p.shape[0], k=1)]
        rec.max_pair[k] = d.max() if d.size else 0.0
        rec.min_pair[k] = d.min() if d.size else np.inf
        rec.within_dcom[k] = bool(np.all(d <= self.scenario.control.d_com + DISTANCE_TOL_M))
        rec.connected[k] = metrics.is_connected(p, self.scenario.comm_range)
        rec.min_pair_between_steps[k] = metrics.min_distance_between_steps(
            p, self.state[live, 2:], inputs[live], self.dt)

    def on_level_now(self) -> float:
        """Share of all samples so far that lie on their vehicle's level (for the progress bar)."""
        rows = self.record.samples
        if not rows:
            return float("nan")
        true = np.log10(np.array([r[5] for r in rows]))
        lv = np.log10(np.array([r[6] for r in rows]))
        return float(np.mean(np.abs(true - lv) <= metrics.ON_LEVEL_DECADES))


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run after a whole step; ``result`` holds the partial results (written to
    ``result.out`` with a checkpoint there, when the run had a results folder)."""

    def __init__(self, result: Result):
        super().__init__(f"interrupted at t = {result.metrics['sim_s']:g} s")
        self.result = result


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
        Results folder to write (nothing is written when ``None``); checkpoints go there too.
    progress:
        Show a progress bar (default: the scenario's ``output.progress``).
    steps:
        Stop after this many steps (default: the whole ``duration``); with ``out``, a checkpoint
        is written where it stops, so :func:`resume` can continue it.

    Raises
    ------
    RunInterrupted
        On Ctrl-C, after the current step, the checkpoint and the partial results.
    """
    scn = scenario if scenario is not None else paper_scenario()
    fld = field if field is not None else load_field(scn)
    return _fly(Mission(scn, fld), out, progress, steps)


def resume(folder: str | Path, field: Field | None = None, *, progress: bool | None = None,
           steps: int | None = None) -> Result:
    """Continue the run whose checkpoint is in ``folder`` (its results folder) to its end.

    The scenario comes from the checkpoint; ``field`` defaults to the scenario's plume and must be
    the field the run started with. ``steps`` counts from the mission's start, as in :func:`run`.
    The results folder is rewritten; they equal those of a run that was never stopped (except the
    wall-time figures).
    """
    folder = Path(folder)
    path = folder / checkpoint.FILENAME
    meta, arrays = checkpoint.load(path)
    scn = from_toml(str(meta.get("scenario", "")), source=f"{path} (scenario)")
    fld = field if field is not None else load_field(scn)
    mission = Mission(scn, fld)
    checkpoint.restore(mission, meta, arrays, str(path))
    return _fly(mission, folder, progress, steps)


def _fly(mission: Mission, out: str | Path | None, progress: bool | None, steps: int | None) -> Result:
    """Step ``mission`` to ``steps`` (or its end), checkpointing; evaluate and write the results."""
    scn = mission.scenario
    out = Path(out) if out is not None else None
    total = scn.steps if steps is None else max(min(int(steps), scn.steps), mission.k)
    show = scn.output.progress if progress is None else progress
    every = scn.checkpoint_steps
    saved_at = None
    start = time.perf_counter()
    with _ctrl_c() as stop, tqdm(total=total, initial=mission.k, disable=not show, unit="step",
                                 dynamic_ncols=True) as bar:
        while mission.k < total and not stop.is_set():
            mission.step()
            k = mission.k
            if every is not None and k % every == 0:
                if out is not None:
                    _save(mission, out, start)
                    saved_at = k
            if show and (k % 300 == 0 or k == total):
                bar.set_postfix_str(f"t={mission.t / 3600:.2f} h samples={len(mission.record.samples)} "
                                    f"on-level={mission.on_level_now():.2f}", refresh=False)
                bar.update(k - bar.n)
    interrupted = stop.is_set() and mission.k < total
    if out is not None and saved_at != mission.k and (interrupted or mission.k < scn.steps or every is not None):
        _save(mission, out, start)
    mission.wall_s += time.perf_counter() - start
    result = _evaluate(mission, out)
    if interrupted:
        raise RunInterrupted(result)
    return result


def _save(mission: Mission, out: Path, start: float) -> None:
    """Write ``mission``'s checkpoint into the results folder ``out`` (wall time counted to now)."""
    out.mkdir(parents=True, exist_ok=True)
    wall = mission.wall_s
    mission.wall_s = wall + time.perf_counter() - start
    try:
        checkpoint.save(out / checkpoint.FILENAME, *checkpoint.capture(mission))
    finally:
        mission.wall_s = wall


def _safety_warnings(rec, scn: Scenario, dt: float) -> list[str]:
    """A warning when some pair came closer than ``control.d_col`` (at a step or between steps)."""
    d = rec.min_pair_between_steps[: rec.done]
    if d.size == 0 or not np.nanmin(d) < scn.control.d_col - DISTANCE_TOL_M:
        return []
    k = int(np.nanargmin(d))
    return [f"a pair came within {float(d[k]):.1f} m (control.d_col = {scn.control.d_col:g} m) "
            f"during step {k} (t = {k * dt:g} s); {int(np.sum(d < scn.control.d_col - DISTANCE_TOL_M))} "
            "steps in all had a pair inside d_col"]


def _evaluate(mission: Mission, out: Path | None) -> Result:
    """Metrics of the mission so far; writes the results folder (and ``faults.json``) into ``out``."""
    scn, fld, rec = mission.scenario, mission.field, mission.record
    values, final = evaluate(rec, fld, scn, mission.wall_s)
    values["warnings"] = mission.warnings + _safety_warnings(rec, scn, mission.dt)
    values["faults"] = {"vehicles_lost": int((~mission.alive).sum()), **rec.comm}
    if rec.done < scn.steps:
        values["stopped_at_step"] = int(rec.done)
    result = Result(scn, fld, rec, values, reconstruction_log10=final)
    if out is not None:
        result.out = write_folder(out, result)
        write_faults(out / "faults.json", rec)
    return result


@contextmanager
def _ctrl_c():
    """A flag set by the first Ctrl-C (SIGINT) while the block runs; a second one interrupts at once.

    Only the main thread can take signals; elsewhere the flag is never set.
    """
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.getsignal(signal.SIGINT)
    restore = previous if previous is not None else signal.default_int_handler

    def handler(signum, frame):
        flag.set()
        signal.signal(signal.SIGINT, restore)

    signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, restore)
