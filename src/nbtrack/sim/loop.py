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
from functools import lru_cache
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from .. import metrics
from ..control import DistributedMPC, MPCParams, plans
from ..control.plans import PlanCoordinator
from ..errors import InputError
from ..levels import ON_LEVEL_DECADES
from ..mapping import Exchange
from ..mapping.sharing import components
from ..plume import Field, default_plume, family_field, read_field
from ..plume.dynamic import at_time, span_warning
from ..plume.family import parse_source as family_seed
from ..plume.puff import PuffField
from ..sampling import TeamContext, bind_team, make_sampler, new_map
from ..scenario import Puff, Scenario, from_toml, paper_scenario
from . import checkpoint, faults, folder
from .frame import plume_frame
from .recorder import Recorder, write_faults
from .results import Result, evaluate, write_folder
from .timeline import Timeline
from .vehicle import MPCPilot, TeamStep, Vehicle, generators, team_step


#: Distances within this of a limit count as meeting it, m (the solver's feasibility tolerance
#: is 1e-7 on rows of order 1e3 m; a pair held at d_com lands at d_com + 1e-11 m).
DISTANCE_TOL_M = 1e-6


@lru_cache(maxsize=1)
def _shared_default_plume() -> Field:
    """The embedded default plume, made once per process (0.4-1.7 s on the 2-core machine): a
    :class:`Field` is immutable (frozen, read-only values), so the runs of a campaign's worker share
    it as they share :meth:`~nbtrack.control.formulation.Models.shared` (issue 19)."""
    return default_plume()


def load_field(scn: Scenario, plume: str | Path | None = None):
    """The field a scenario flies in (a :class:`~nbtrack.plume.PlumeField`): ``plume`` if given, else
    the scenario's (``"default"``: the steady plume; ``"puff"``: the puff model of ``scn.puff``;
    ``"family:SEED"``: :func:`nbtrack.plume.family`)."""
    source = str(plume) if plume is not None else scn.plume
    if source == "default":
        return _shared_default_plume()
    if source == "puff":
        return PuffField(scn.puff or Puff())
    seed = family_seed(source)
    return family_field(seed) if seed is not None else read_field(source, **scn.plume_options.read_options())


def check_fits(scn: Scenario, fld: Field) -> list[str]:
    """Errors for a scenario that does not fit its field; returns warnings (levels out of range)."""
    g = fld.grid
    for i, v in enumerate(scn.vehicles):
        if not bool(g.contains(*v.start)):
            raise InputError(f"vehicles[{i}].start", list(v.start),
                             f"a position inside the plume's work area x in [{g.xmin:g}, {g.xmax:g}] m, "
                             f"y in [{g.ymin:g}, {g.ymax:g}] m")
    warnings = []
    params = mpc_params(scn, fld)
    if plans.active(params, len(scn.vehicles)):
        warnings += plans.start_warnings(params, np.array([v.start for v in scn.vehicles], dtype=float))
    elif len(scn.vehicles) > scn.control.n_max:
        warnings.append(f"{len(scn.vehicles)} vehicles but control.n_max = {scn.control.n_max} and control.plans = "
                        "\"off\": each vehicle avoids only its n_max - 1 nearest neighbours, so d_col is not guaranteed "
                        "in dense groups (docs/performance.md, 'Safety above n_max'); check min_pair_distance_m")
    warnings += geometry_warnings(scn, fld)
    top = float(fld.values.max())
    for lv in scn.levels:
        if lv > top:
            warnings.append(f"level {lv:g} kg/m3 is above the field's maximum {top:g} kg/m3: "
                            "no contour to track (its F1 will be 1 only if nothing is reconstructed above it)")
    return warnings


def mpc_params(scn: Scenario, fld: Field) -> MPCParams:
    """The controller's parameters from the scenario, Big-M from the field's work area."""
    return MPCParams(scn.control, fld.grid.bounds, scn.comm_range)


#: A work area whose larger side exceeds this (m) makes the Big-M constants of eqs. 5-12 large.
LARGE_AREA_M = 100_000.0


def geometry_warnings(scn: Scenario, fld: Field) -> list[str]:
    """Warnings for a field whose geometry defeats the method: cells larger than the action area
    (the sampler can only pick the vehicle's own cell), cells too far apart to reach within a
    point's lifetime, or a work area so large that the MILP's Big-M constants dwarf its distances."""
    g, s, c = fld.grid, scn.sampling, scn.control
    out = []
    if g.dx > s.action_range:
        out.append(f"the plume's cells ({g.dx:g} m) are larger than the action range sampling.action_range = "
                   f"{s.action_range:g} m: every sampling point is the vehicle's own cell (resample the field)")
    if g.dx / 2 > c.v_max * (s.lifetime - s.dwell):
        out.append(f"half a cell ({g.dx / 2:g} m) is farther than a vehicle flies in a point's lifetime "
                   f"({c.v_max * (s.lifetime - s.dwell):g} m): points may expire before they are reached")
    side = max(g.xmax - g.xmin, g.ymax - g.ymin)
    if side > LARGE_AREA_M:
        out.append(f"the work area is {side / 1000:g} km across (> {LARGE_AREA_M / 1000:g} km): the Big-M "
                   "constants of eqs. 5-12 come from it, so solves may be slow and reach control.time_limit")
    return out


def team_context(scn: Scenario, fld: Field, vehicle: int) -> TeamContext:
    """What a team-aware sampler is told: its index, team size, area, T_sim, the control section, levels."""
    return TeamContext(vehicle, len(scn.vehicles), fld.grid, scn.duration, scn.control,
                       tuple(v.level for v in scn.vehicles))


def build_vehicles(scn: Scenario, fld: Field) -> list[Vehicle]:
    """The scenario's team at its starts: samplers bound to the team, empty maps, seeded generators."""
    rngs = generators(scn.seed, len(scn.vehicles))
    frame = plume_frame(scn, fld)
    return [Vehicle(i, v.start, v.level,
                    bind_team(make_sampler(v.strategy or scn.sampling.strategy, scn.sampling), team_context(scn, fld, i)),
                    new_map(scn.sampling, fld.grid, i, frame, scn.process_noise_of(v.level)), scn.sampling, rngs[i])
            for i, v in enumerate(scn.vehicles)]


class Mission:
    """The state of a running mission; :meth:`step` advances it by one T_s."""

    def __init__(self, scn: Scenario, fld: Field):
        self.scenario = scn
        self.field = fld
        self.start_time = scn.plume_options.field_start  # field time at t = 0, s (a dynamic field)
        self.warnings = check_fits(scn, fld.frame(self.start_time))
        n = len(scn.vehicles)
        self.dt = scn.control.sample_time
        self.vehicles = build_vehicles(scn, fld)
        self.fault_rng = faults.generator(scn.seed, n)
        self.exchange = Exchange([v.map for v in self.vehicles])
        mpc = DistributedMPC(mpc_params(scn, fld))
        coordinator = PlanCoordinator(mpc, [v.start for v in scn.vehicles]) if plans.active(mpc.params, n) else None
        self.pilot = MPCPilot(mpc, self.dt, n, coordinator)
        self.record = Recorder(n, scn.steps)
        self.timeline = Timeline(scn, fld)
        self.k = 0
        self.wall_s = 0.0  # wall time spent stepping, s (summed over resumed segments)
        self._field_sha256: str | None = None

    @property
    def n(self) -> int:
        return len(self.vehicles)

    @property
    def t(self) -> float:
        """Simulated time at the start of the next step, s."""
        return self.k * self.dt

    @property
    def state(self) -> np.ndarray:
        """Every vehicle's ``(x, y, vx, vy)``, (n, 4) (a copy)."""
        return np.array([v.state for v in self.vehicles])

    @property
    def alive(self) -> np.ndarray:
        """Which vehicles are not lost, (n,)."""
        return np.array([v.alive for v in self.vehicles], dtype=bool)

    @property
    def levels(self) -> np.ndarray:
        """Every vehicle's assigned level now, kg/m^3, (n,)."""
        return np.array([v.level for v in self.vehicles])

    @property
    def at_cold_start(self) -> bool:
        """True when the next step restarts the solvers cold: a state that resumes bit for bit."""
        return self.k % self.scenario.control.cold_start_steps == 0

    @property
    def field_sha256(self) -> str:
        """Fingerprint of the field (computed once; checkpoints carry it)."""
        if self._field_sha256 is None:
            self._field_sha256 = checkpoint.field_fingerprint(self.field)
        return self._field_sha256

    # --- one step ---------------------------------------------------------------------------
    def step(self) -> None:
        """Advance the mission by one sample time (the vehicle step of :func:`~nbtrack.sim.vehicle.team_step`)."""
        rec, k = self.record, self.k
        if k and self.at_cold_start:
            self.pilot.cold_start()  # warm state is a function of the step index (checkpoints resume exactly)
        self._lose_vehicles()
        rec.reserve(k + 1)
        truth = self.truth_now()
        self._record(k, team_step(self.vehicles, truth, self.t, self.pilot, self._share), truth)
        self.k += 1
        rec.done = self.k
        if self.timeline.due(k * self.dt):  # every output.metrics_interval: the map and the truth at t
            rec.over_time.extend(self.timeline.rows(rec, k * self.dt))

    def truth_now(self):
        """The true field as the vehicles measure it now (field time ``start_time + t``): the field
        itself when static."""
        return at_time(self.field, self.start_time + self.t)

    def field_at_end(self) -> Field:
        """The whole-grid truth at the last recorded step's field time (the field when static)."""
        return self.field.frame(self.start_time + self.record.done * self.dt)

    def _lose_vehicles(self) -> None:
        """Take out the vehicles whose loss time has come (see :mod:`nbtrack.sim.faults`)."""
        for loss in faults.due_losses(self.scenario.faults, self.alive, self.t):
            lost = self.vehicles[loss.vehicle]
            lost.lose()
            event = {"t": self.t, "event": "vehicle_lost", "vehicle": lost.index,
                     "position": lost.state[:2].tolist(), "level": lost.level, "reassigned_to": None}
            if loss.reassign:
                taker = faults.pick_taker(lost.index, self.state[:, :2], self.alive, self.levels)
                if taker is not None:
                    mate = self.vehicles[taker]
                    event["reassigned_to"], event["taker_previous_level"] = taker, mate.level
                    mate.level = lost.level
                    mate.points.point = None  # a new point for the new level in this step's planning
            self.record.events.append(event)

    def _share(self, positions: np.ndarray) -> None:
        """Phase 2: exchange samples within each connected component of the (delivered) range graph."""
        scn = self.scenario
        alive = self.alive
        if alive.all() and not scn.faults.comm:
            self.pilot.deliver(self.exchange.share(positions, scn.comm_range))
            return
        adj = faults.delivered_links(scn.faults, positions, alive, scn.comm_range, self.t, self.fault_rng,
                                     self.record.comm)
        comps = components(adj)
        self.exchange.share_components(comps)
        self.pilot.deliver(comps)

    def _record(self, k: int, step: TeamStep, truth) -> None:
        """Step ``k``'s samples (their true values from ``truth``, the field at the step's time),
        solves, trajectory rows and pair metrics."""
        rec, t, alive = self.record, self.t, self.alive
        rec.record_samples((t, v, p.x, p.y, 10.0**z, float(truth.at(p.x, p.y)), self.vehicles[v].level)
                           for v, p, z in step.samples)
        for v, info in step.flight.solves:
            rec.solve_seconds.append(info.solve_time_s)
            rec.time_limit_hits += info.status.startswith("time_limit")
            if info.fallback:
                rec.fallbacks += 1
                rec.fallback_log.append({"t": t, "vehicle": v, "reason": info.fallback_reason,
                                         "state": step.states.tolist(), "targets": step.targets.tolist()})
        inputs = step.flight.inputs
        rec.trajectory[k] = np.column_stack([step.states, inputs, step.targets])
        rec.trajectory[k, ~alive] = np.nan
        p = step.states[alive, :2]
        d = metrics.pair_distances(p)[metrics.upper_pairs(p.shape[0])]
        rec.max_pair[k] = d.max() if d.size else 0.0
        rec.min_pair[k] = d.min() if d.size else np.inf
        rec.within_dcom[k] = bool(np.all(d <= self.scenario.control.d_com + DISTANCE_TOL_M))
        rec.connected[k] = metrics.is_connected(p, self.scenario.comm_range)
        rec.min_pair_between_steps[k] = metrics.min_distance_between_steps(
            p, step.states[alive, 2:], inputs[alive], self.dt)

    def on_level_now(self) -> float:
        """Share of all samples so far that lie on their vehicle's level (for the progress bar)."""
        rows = self.record.samples
        if not rows:
            return float("nan")
        true = np.log10(np.maximum(np.array([r[5] for r in rows]), self.scenario.sampling.floor))
        lv = np.log10(np.array([r[6] for r in rows]))
        return float(np.mean(np.abs(true - lv) <= ON_LEVEL_DECADES))

    # --- checkpoints ---------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything a step changes, composed of the parts' own ``state_dict()`` (checkpoints)."""
        return {"k": int(self.k), "wall_s": float(self.wall_s), "warnings": list(self.warnings),
                "vehicles": [v.state_dict() for v in self.vehicles], "exchange": self.exchange.state_dict(),
                "pilot": self.pilot.state_dict(), "fault_rng": self.fault_rng.bit_generator.state,
                "record": self.record.state_dict()}

    def load_state(self, d: dict) -> None:
        """Restore what :meth:`state_dict` returned into a mission freshly built from the same scenario."""
        if len(d["vehicles"]) != self.n:
            raise ValueError(f"{self.n} vehicles expected, the state has {len(d['vehicles'])}")
        k = int(d["k"])
        if not 0 <= k <= self.scenario.steps:
            raise ValueError(f"step index {k} outside 0..{self.scenario.steps}")
        for v, vd in zip(self.vehicles, d["vehicles"]):
            v.load_state(vd)
        self.exchange.load_state(d["exchange"])
        self.pilot.load_state(d["pilot"])
        self.fault_rng.bit_generator.state = d["fault_rng"]
        self.record.load_state(d["record"])
        if int(d["record"]["done"]) != k:
            raise ValueError(f"step index {k} but {d['record']['done']} steps recorded")
        self.k, self.wall_s, self.warnings = k, float(d["wall_s"]), list(d["warnings"])


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run after a whole step; ``result`` holds the partial results (written with a
    checkpoint to ``result.out``, the run's work folder, when it had a results folder) and
    ``resume_as`` the folder to give ``nbtrack run --resume``."""

    def __init__(self, result: Result, resume_as: Path | None = None):
        super().__init__(f"interrupted at t = {result.metrics['sim_s']:g} s")
        self.result = result
        self.resume_as = resume_as


def estimated_bytes(scn: Scenario, fld: Field) -> int:
    """About how much a results folder of ``scn`` takes, bytes (CSV rows, NetCDF, figures, checkpoints)."""
    rows = scn.steps * len(scn.vehicles)
    checkpoints = rows * 80 if scn.output.checkpoint_minutes is not None else 0
    return int(rows * 150 + checkpoints + fld.grid.nx * fld.grid.ny * 8 + 10_000_000)


def run(scenario: Scenario | None = None, field: Field | None = None, *, out: str | Path | None = None,
        progress: bool | None = None, steps: int | None = None, force: bool = False) -> Result:
    """Fly a whole mission and evaluate it; the Python API equal to ``nbtrack run``.

    Parameters
    ----------
    scenario:
        The mission (default: :func:`~nbtrack.scenario.paper_scenario`).
    field:
        The true field (default: the scenario's ``plume``).
    out:
        Results folder (nothing is written when ``None``). It appears only when the run is complete;
        until then the run works in ``OUT.partial`` (checkpoints, partial results;
        :mod:`nbtrack.sim.folder`). An existing non-empty ``out`` is refused unless ``force``.
    progress:
        Show a progress bar (default: the scenario's ``output.progress``).
    steps:
        Stop after this many steps (default: the whole ``duration``); with ``out``, the partial
        results and a checkpoint are left in ``OUT.partial``, so :func:`resume` can continue it.
    force:
        Replace an existing ``out`` (and any unfinished ``OUT.partial``) whole.

    Raises
    ------
    RunInterrupted
        On Ctrl-C, after the current step, the checkpoint and the partial results.
    """
    scn = scenario if scenario is not None else paper_scenario()
    fld = field if field is not None else load_field(scn)
    mission = Mission(scn, fld)
    work = folder.prepare(Path(out), force, estimated_bytes(scn, fld)) if out is not None else None
    return _fly(mission, Path(out) if out is not None else None, work, progress, steps)


def resume(out: str | Path, field: Field | None = None, *, plume: str | Path | None = None,
           progress: bool | None = None, steps: int | None = None) -> Result:
    """Continue the stopped run whose results folder is ``out`` (its checkpoint is in ``OUT.partial``).

    The scenario comes from the checkpoint; ``field`` (or the file ``plume``, read with the
    scenario's ``plume_options``, for a file that has moved) defaults to the scenario's plume and
    must be the field the run started with. ``steps`` counts from the mission's start, as in :func:`run`.
    The results equal those of a run that was never stopped (except the wall-time figures).
    """
    out = Path(out)
    work = folder.reopen(out)
    path = work / checkpoint.FILENAME
    meta, state = checkpoint.load(path)
    scn = from_toml(meta["scenario"], source=f"{path} (scenario)")
    fld = field if field is not None else load_field(scn, plume)
    mission = Mission(scn, fld)
    checkpoint.restore(mission, meta, state, str(path))
    return _fly(mission, out, work, progress, steps)


#: BLAS threads while a mission flies and its results are written (None: the BLAS library's own
#: number, one per core). The mission's linear algebra is small (the 3 x 3 barycentric transforms of
#: a reconstruction's triangles, local fits), where threads cannot help; on a machine whose cores
#: are busy (a sweep's other workers, other processes) OpenBLAS's threads wait for a core at every
#: call and made one in-run reconstruction 10-100x slower (``benchmarks/bench_blas_threads.py``).
#: One thread also makes a run independent of the machine's number of cores: the puff model's sums
#: over puffs are BLAS products, whose rounding depends on how many threads split them.
BLAS_THREADS: int | None = 1


def blas_limited():
    """A context in which BLAS runs :data:`BLAS_THREADS` threads (the process's own number after it)."""
    return threadpool_limits(limits=BLAS_THREADS, user_api="blas")


def _fly(mission: Mission, out: Path | None, work: Path | None, progress: bool | None,
         steps: int | None) -> Result:
    """Step ``mission`` to ``steps`` (or its end), checkpointing into ``work``; evaluate, write the
    results into ``work`` and, when the mission is complete, move them to ``out``. BLAS runs
    :data:`BLAS_THREADS` threads meanwhile."""
    with blas_limited():
        return _fly_limited(mission, out, work, progress, steps)


def _fly_limited(mission: Mission, out: Path | None, work: Path | None, progress: bool | None,
                 steps: int | None) -> Result:
    """:func:`_fly` under its BLAS thread limit."""
    scn = mission.scenario
    total = scn.steps if steps is None else max(min(int(steps), scn.steps), mission.k)
    show = scn.output.progress if progress is None else progress
    every = scn.checkpoint_steps
    start = time.perf_counter()
    # A checkpoint must hold a state at which the solvers restart cold (Mission.at_cold_start):
    # resumed there, a run continues bit for bit. A run stopped between such steps saves the last
    # one (captured in memory) and its resume flies the steps since again.
    restart, saved_at = None, None
    with _ctrl_c() as stop, tqdm(total=total, initial=mission.k, disable=not show, unit="step",
                                 dynamic_ncols=True) as bar:
        while True:
            if work is not None and mission.at_cold_start:
                restart = _capture(mission, start)
                if every is not None and mission.k % every == 0 and mission.k != saved_at and mission.k:
                    checkpoint.write(work / checkpoint.FILENAME, *restart)
                    saved_at = mission.k
            if mission.k >= total or stop.is_set():
                break
            mission.step()
            k = mission.k
            if show and (k % 300 == 0 or k == total):
                bar.set_postfix_str(f"t={mission.t / 3600:.2f} h samples={len(mission.record.samples)} "
                                    f"on-level={mission.on_level_now():.2f}", refresh=False)
                bar.update(k - bar.n)
    interrupted = stop.is_set() and mission.k < total
    if work is not None and saved_at != mission.k:  # a kill while the results are written stays resumable
        checkpoint.write(work / checkpoint.FILENAME, *(restart if restart is not None else _capture(mission, start)))
    mission.wall_s += time.perf_counter() - start
    with _ctrl_c():  # the first Ctrl-C while writing waits for the folder; a second one stops at once
        result = _evaluate(mission, work)
    if interrupted:
        raise RunInterrupted(result, out)
    if work is not None and mission.k == scn.steps:
        result.out = folder.complete(work, out, keep=(checkpoint.FILENAME,) if every is not None else ())
    return result


def _capture(mission: Mission, start: float) -> tuple[dict, dict]:
    """``mission``'s checkpoint contents now (wall time counted to now)."""
    wall = mission.wall_s
    mission.wall_s = wall + time.perf_counter() - start
    try:
        return checkpoint.capture(mission)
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


def _time_limit_warnings(rec, scn: Scenario) -> list[str]:
    """A warning when solves reached ``control.time_limit`` (their result then depends on the machine)."""
    if not rec.time_limit_hits:
        return []
    return [f"{rec.time_limit_hits} solves reached control.time_limit = {scn.control.time_limit:g} s: their "
            "plans are incumbents (or fallbacks), and the run depends on the machine's speed"]


def _evaluate(mission: Mission, out: Path | None) -> Result:
    """Metrics of the mission so far; writes the results folder (and ``faults.json``) into ``out``."""
    scn, fld, rec = mission.scenario, mission.field, mission.record
    values, final, over_time = evaluate(rec, fld, scn, mission.wall_s, mission.timeline)
    end = mission.field_at_end()
    values["warnings"] = mission.warnings + _safety_warnings(rec, scn, mission.dt) + _time_limit_warnings(rec, scn)
    span = span_warning(mission.field, mission.start_time, mission.start_time + rec.done * mission.dt)
    values["warnings"] += [span] if span else []
    values["faults"] = {"vehicles_lost": int((~mission.alive).sum()), **rec.comm}
    if mission.pilot.plans is not None:  # communicated plans (docs/control.md, 'Safety by construction')
        values["plans"] = dict(mission.pilot.plans.counts)
    if rec.done < scn.steps:
        values["stopped_at_step"] = int(rec.done)
    result = Result(scn, end, rec, values, reconstruction_log10=final, over_time=over_time, plume=fld,
                    snapshot_maps=mission.timeline.kept)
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
