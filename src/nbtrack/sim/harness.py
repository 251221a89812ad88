"""The sampler harness (``nbtrack ablate``): one vehicle, no controller, each sampler and level.

The vehicle flies straight at ``v_max`` to its sampling point, dwells ``N_m`` and samples: the
mission's own vehicle step (:func:`~nbtrack.sim.vehicle.team_step`, same bookkeeping, same random
streams) with a straight-line pilot instead of the MPC. For every
start, level and sampler it flies ``seeds`` flights and reports, per SPEC "How we measure":

- *first reach*: time of the first sample whose true concentration is within 10^0.25 of the
  level (|log10 c - log10 l| <= 0.25), s; missing if never;
- *on-level share*: share of all the flight's samples within that band.

:func:`run_ablation` returns the per-flight results; :func:`summarise` the table;
:func:`write_report` writes CSV, markdown and the track pictures.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import plots
from ..config import Control, Sampling
from ..errors import InputError
from ..levels import ON_LEVEL_DECADES
from ..mapping import Exchange
from ..metrics import on_level_share
from ..sampling import TIE_TOL, Sampler, TeamContext, bind_team, make_sampler, new_map
from .vehicle import StraightPilot, Vehicle, generators, team_step

#: The paper's levels, kg m-3.
LEVELS = (1e-7, 1e-6, 1e-5)


@dataclass(frozen=True)
class HarnessConfig:
    """What the harness flies.

    ``hours`` of flight per run, ``seeds`` runs per (start, level, sampler) with seeds
    ``0 .. seeds-1``; the sampling section; the control section's ``v_max`` (m/s, the straight-line
    speed) and ``sample_time`` (s, the time step).
    """

    hours: float = 2.0
    seeds: int = 5
    samplers: tuple[str, ...] = ("paper", "random")
    levels: tuple[float, ...] = LEVELS
    sampling: Sampling = Sampling()
    control: Control = Control()

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hours) and self.hours > 0):
            raise InputError("hours", self.hours, "a flight time > 0 h")
        if int(self.seeds) != self.seeds or self.seeds < 1:
            raise InputError("seeds", self.seeds, "an integer >= 1")
        if not self.samplers:
            raise InputError("samplers", self.samplers, "at least one sampler name")
        for name in self.samplers:
            make_sampler(name, self.sampling)  # validates the name
        if not self.levels or not all(math.isfinite(v) and v > 0 for v in self.levels):
            raise InputError("levels", self.levels, "one or more concentrations > 0 kg m-3")

    @property
    def steps(self) -> int:
        """Steps of one flight."""
        return int(round(self.hours * 3600.0 / self.control.sample_time))


@dataclass
class Flight:
    """One flight: the track (positions at every step, m), the samples and their true log10 values."""

    sampler: str
    level: float
    start: str
    seed: int
    track: np.ndarray
    sample_t: np.ndarray
    sample_xy: np.ndarray
    sample_true_log10: np.ndarray
    expired: int
    proposals: int = 0
    full_ties: int | None = None  #: two-stage proposals whose n_c candidates all tied in stage 2

    @property
    def on_level(self) -> np.ndarray:
        """Which samples lie within the on-level band."""
        return np.abs(self.sample_true_log10 - math.log10(self.level)) <= ON_LEVEL_DECADES

    @property
    def first_reach_s(self) -> float:
        """Time of the first on-level sample, s (nan if none)."""
        hit = np.flatnonzero(self.on_level)
        return float(self.sample_t[hit[0]]) if hit.size else float("nan")

    def result(self) -> dict:
        """The flight's figures as a flat record."""
        return {"start": self.start, "level": self.level, "sampler": self.sampler, "seed": self.seed,
                "samples": int(self.sample_t.size), "expired": self.expired,
                "stage2_tie_share": (self.full_ties / self.proposals
                                     if self.proposals and self.full_ties is not None else float("nan")),
                "first_reach_s": self.first_reach_s,
                "on_level_share": on_level_share(self.sample_true_log10, self.level)}


def fly(field, sampler: Sampler, level: float, start, seed: int, config: HarnessConfig, start_name: str = "") -> Flight:
    """Fly one vehicle for ``config.hours`` with ``sampler`` on ``level`` kg m-3 from ``start`` (m).

    ``steps + 1`` vehicle steps at t = 0, T_s, ..., each measuring, planning and flying straight
    (the last one's flight is not used): the track holds the ``steps + 1`` positions.
    """
    vehicle = Vehicle(0, start, level, sampler, new_map(config.sampling, field.grid, 0), config.sampling,
                      generators(seed, 1)[0])
    pilot = StraightPilot(config.control.v_max, config.control.sample_time)
    dt, n = config.control.sample_time, config.steps
    track = np.empty((n + 1, 2))
    st, sxy, expired, full_ties = [], [], 0, 0
    two_stage = hasattr(sampler, "select")
    proposals = 0
    for k in range(n + 1):
        track[k] = vehicle.position
        if k == n:
            proposals = vehicle.proposals  # the points drawn for the flight (the last step only measures)
        before = vehicle.proposals
        step = team_step([vehicle], field, k * dt, pilot)
        for _, point, _ in step.samples:
            st.append(k * dt)
            sxy.append((point.x, point.y))
        expired += len(step.expired)
        if k < n and vehicle.proposals > before and two_stage:
            full_ties += _all_tied(vehicle.last_proposal, level)
    sxy = np.asarray(sxy).reshape(-1, 2)
    floor = config.sampling.floor
    true = np.log10(np.maximum(np.asarray(field.at(sxy[:, 0], sxy[:, 1]), dtype=float), floor))
    return Flight(sampler.name, level, start_name, seed, track, np.asarray(st), sxy, true, expired,
                  proposals, full_ties if two_stage else None)


@dataclass(frozen=True)
class TeamFlight:
    """A team flown on one level by :func:`fly_team`: each vehicle's sample positions (k, 2) m
    and, per step, each vehicle's distance to its nearest teammate (steps, n) m."""

    sample_xy: list[np.ndarray]
    nearest_m: np.ndarray


def fly_team(field, name: str, level: float, starts, seed: int, config: HarnessConfig,
             share: bool = True) -> TeamFlight:
    """Fly ``len(starts)`` vehicles, all with strategy ``name`` on ``level`` kg m-3, as :func:`fly`
    does one; the team context is bound (every vehicle assigned ``level``) and, with ``share``,
    the maps are exchanged every step (all vehicles in range; otherwise never).
    """
    n, sp = len(starts), config.sampling
    vehicles = [Vehicle(v, start, level,
                        bind_team(make_sampler(name, sp), TeamContext(v, n, field.grid, levels=(level,) * n)),
                        new_map(sp, field.grid, v), sp, rngs)
                for v, (start, rngs) in enumerate(zip(starts, generators(seed, n)))]
    exchange = Exchange([v.map for v in vehicles])
    pilot = StraightPilot(config.control.v_max, config.control.sample_time)
    out: list[list] = [[] for _ in range(n)]
    nearest = []
    for k in range(config.steps + 1):
        step = team_step(vehicles, field, k * config.control.sample_time, pilot,
                         (lambda pos: exchange.share(pos, math.inf)) if share else None)
        for v, point, _ in step.samples:
            out[v].append(step.states[v, :2].copy())
        if k:
            d = np.hypot(*(step.states[:, None, :2] - step.states[None, :, :2]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            nearest.append(d.min(axis=1))
    return TeamFlight([np.asarray(o).reshape(-1, 2) for o in out], np.asarray(nearest).reshape(-1, n))


def _all_tied(prop, level: float) -> bool:
    """True if every stage-1 candidate of ``prop`` is equally close to ``level`` (stage 2 is a coin toss)."""
    gap = np.abs(prop.stats.mean.ravel()[prop.candidates] - math.log10(level))
    return bool(gap.size > 1 and np.all(gap - gap.min() <= TIE_TOL))


def default_starts(field, outside=None, level: float = 1e-7, min_from_max: float = 2000.0) -> dict[str, tuple[float, float]]:
    """The two starts: ``outside`` the plume and ``inside-1e-7``, just inside the ``level`` region.

    ``outside`` defaults to the first default start of :mod:`nbtrack.plume` (zero concentration).
    The inside start is the cell centre nearest to ``outside`` whose true log10 concentration is
    within 0.1 above ``log10(level)`` and, where the field has such cells, at least ``min_from_max`` m
    from the field's maximum (so it is not beside the source, where every level is close).
    """
    if outside is None:
        from ..plume import DEFAULT_START

        outside = DEFAULT_START[0]
    lv = field.log10()
    l10 = math.log10(level)
    gx, gy = np.meshgrid(field.grid.x, field.grid.y)
    my, mx = np.unravel_index(np.argmax(lv), lv.shape)
    far = np.hypot(gx - field.grid.x[mx], gy - field.grid.y[my]) >= min_from_max
    if not bool(field.grid.contains(outside[0], outside[1])) or float(field.at(outside[0], outside[1])) >= level:
        raise InputError("outside start", tuple(outside), f"a point in the work area below {level:g} kg m-3")
    band = (lv >= l10) & (lv <= l10 + 0.1)
    if not band.any():
        raise InputError("field", field.description or "field", f"a field with a region just above {level:g} kg m-3")
    if (band & far).any():  # away from the source if the field allows
        band &= far
    d = np.where(band, np.hypot(gx - outside[0], gy - outside[1]), np.inf)
    iy, ix = np.unravel_index(np.argmin(d), d.shape)
    return {"outside": (float(outside[0]), float(outside[1])),
            f"inside-{level:g}": (float(field.grid.x[ix]), float(field.grid.y[iy]))}


def run_ablation(field, config: HarnessConfig = HarnessConfig(), starts: dict | None = None,
                 progress=None) -> list[Flight]:
    """All flights: every start x level x sampler x seed. ``progress(i, n)`` is called after each."""
    starts = default_starts(field) if starts is None else starts
    jobs = [(s, lv, name, seed) for s in starts for lv in config.levels for name in config.samplers
            for seed in range(config.seeds)]
    out = []
    for i, (s, lv, name, seed) in enumerate(jobs):
        sampler = make_sampler(name, config.sampling)
        out.append(fly(field, sampler, lv, starts[s], seed, config, s))
        if progress is not None:
            progress(i + 1, len(jobs))
    return out


def summarise(flights: Sequence[Flight]) -> list[dict]:
    """One row per (start, level, sampler): seeds, seeds that reached, median first reach, on-level share."""
    groups: dict[tuple, list[Flight]] = {}
    for f in flights:
        groups.setdefault((f.start, f.level, f.sampler), []).append(f)
    rows = []
    for (start, level, sampler), fs in groups.items():
        reach = np.array([f.first_reach_s for f in fs])
        share = np.array([on_level_share(f.sample_true_log10, level) for f in fs])
        ok = np.isfinite(reach)
        rows.append({"start": start, "level": level, "sampler": sampler, "seeds": len(fs),
                     "reached": int(ok.sum()),
                     "first_reach_median_s": float(np.median(reach[ok])) if ok.any() else float("nan"),
                     "on_level_mean": _nanmean(share), "on_level_sd": float(np.nanstd(share)),
                     "samples_mean": float(np.mean([f.sample_t.size for f in fs])),
                     "stage2_tie_share": _nanmean([f.result()["stage2_tie_share"] for f in fs])})
    return rows


def _nanmean(values) -> float:
    """Mean over the finite values; nan if there are none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def markdown_table(rows: Sequence[dict]) -> str:
    """The summary as a markdown table."""
    head = ("| start | level (kg m-3) | sampler | reached | first reach, median (s) | on-level share (mean ± sd) | samples | stage-2 all tied |\n"
            "|---|---|---|---|---|---|---|---|\n")
    body = "".join(
        f"| {r['start']} | {r['level']:g} | {r['sampler']} | {r['reached']}/{r['seeds']} | "
        f"{_fmt_s(r['first_reach_median_s'])} | {r['on_level_mean']:.3f} ± {r['on_level_sd']:.3f} | "
        f"{r['samples_mean']:.0f} | {_fmt_share(r['stage2_tie_share'])} |\n" for r in rows)
    return head + body


def _fmt_share(v: float) -> str:
    return "—" if not math.isfinite(v) else f"{v:.2f}"


def _fmt_s(v: float) -> str:
    return "—" if not math.isfinite(v) else f"{v:.0f}"


def write_report(flights: Sequence[Flight], field, out_dir: Path, config: HarnessConfig, wall_s: float | None = None) -> list[Path]:
    """Write ``runs.csv``, ``summary.csv``, ``summary.md`` and ``tracks-<start>.png`` into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = summarise(flights)
    paths = [_write_csv(out_dir / "runs.csv", [f.result() for f in flights]),
             _write_csv(out_dir / "summary.csv", rows)]
    md = out_dir / "summary.md"
    note = (f"{config.hours:g} h flights, seeds 0..{config.seeds - 1}, v_max {config.control.v_max:g} m/s, "
            f"sampling {config.sampling.model_dump()}" + (f", wall {wall_s:.0f} s" if wall_s is not None else ""))
    md.write_text(f"# Sampler harness\n\n{note}\n\n{markdown_table(rows)}")
    paths.append(md)
    for start in dict.fromkeys(f.start for f in flights):
        paths.append(plots.tracks([f for f in flights if f.start == start and f.seed == 0], field,
                                 out_dir / f"tracks-{start}.png", config.levels))
    return paths


def _write_csv(path: Path, rows: Sequence[dict]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


def ablate(field=None, config: HarnessConfig = HarnessConfig(), out_dir: Path | None = None, progress=None,
           outside=None):
    """Run the harness on ``field`` (default plume if ``None``); write the report if ``out_dir``.

    ``outside`` is the start outside the plume, m (see :func:`default_starts`).

    Returns ``(flights, summary rows, wall seconds)``.
    """
    if field is None:
        from ..plume import default_plume

        field = default_plume()
    t0 = time.perf_counter()
    starts = default_starts(field, outside, level=min(config.levels))
    flights = run_ablation(field, config, starts, progress=progress)
    wall = time.perf_counter() - t0
    if out_dir is not None:
        write_report(flights, field, out_dir, config, wall)
    return flights, summarise(flights), wall
