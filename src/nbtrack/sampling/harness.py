"""The sampler harness (``nbtrack ablate``): one vehicle, no controller, each sampler and level.

The vehicle flies straight at ``v_max`` to its sampling point, dwells ``n_m`` and samples, using
the same bookkeeping as the simulation (:class:`~nbtrack.sampling.SamplingPoints`). For every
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
from dataclasses import asdict, dataclass, field as dc_field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import InputError
from ..metrics import ON_LEVEL_DECADES, on_level_share
from .params import SamplingParams
from .agent import SamplingAgent
from .points import PointStatus
from .sampler import TIE_TOL, Sampler, make_sampler

#: The paper's levels, kg m-3.
LEVELS = (1e-7, 1e-6, 1e-5)


@dataclass(frozen=True)
class HarnessConfig:
    """What the harness flies.

    ``hours`` of flight per run, ``seeds`` runs per (start, level, sampler) with seeds
    ``0 .. seeds-1``, vehicle speed ``v_max`` m/s, time step ``dt`` s.
    """

    hours: float = 2.0
    seeds: int = 5
    samplers: tuple[str, ...] = ("paper", "random")
    levels: tuple[float, ...] = LEVELS
    v_max: float = 10.0
    dt: float = 1.0
    params: SamplingParams = dc_field(default_factory=SamplingParams)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hours) and self.hours > 0):
            raise InputError("hours", self.hours, "a flight time > 0 h")
        if int(self.seeds) != self.seeds or self.seeds < 1:
            raise InputError("seeds", self.seeds, "an integer >= 1")
        if not self.samplers:
            raise InputError("samplers", self.samplers, "at least one sampler name")
        for name in self.samplers:
            make_sampler(name, self.params)  # validates the name
        if not self.levels or not all(math.isfinite(v) and v > 0 for v in self.levels):
            raise InputError("levels", self.levels, "one or more concentrations > 0 kg m-3")
        if not (self.v_max > 0 and self.dt > 0):
            raise InputError("v_max, dt", (self.v_max, self.dt), "> 0")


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

    Each step: take the point to fly to (a new one if needed, created now), move straight towards
    it by at most ``v_max * dt``, then let the bookkeeping see the new position (sampling if the
    dwell is complete).
    """
    p = config.params
    agent = SamplingAgent(p.new_map(field.grid, 0), sampler, level, p, np.random.default_rng(seed))
    n_steps = int(round(config.hours * 3600.0 / config.dt))
    track = np.empty((n_steps + 1, 2))
    x, y = float(start[0]), float(start[1])
    track[0] = (x, y)
    st, sxy, expired, full_ties = [], [], 0, 0
    two_stage = hasattr(sampler, "select")
    reach = config.v_max * config.dt
    for k in range(1, n_steps + 1):
        fresh = agent.points.point is None
        goal = agent.target(x, y, (k - 1) * config.dt)
        if fresh and two_stage:
            full_ties += _all_tied(agent.last_proposal, level)
        x, y = _step_towards(x, y, goal.x, goal.y, reach)
        track[k] = (x, y)
        event = agent.observe(field, x, y, k * config.dt)
        if event.status is PointStatus.PROCESSED:
            st.append(k * config.dt)
            sxy.append((event.point.x, event.point.y))
        elif event.status is PointStatus.EXPIRED:
            expired += 1
    sxy = np.asarray(sxy).reshape(-1, 2)
    true = np.log10(np.maximum(np.asarray(field.at(sxy[:, 0], sxy[:, 1]), dtype=float), p.floor))
    return Flight(sampler.name, level, start_name, seed, track, np.asarray(st), sxy, true, expired,
                  agent.proposals, full_ties if two_stage else None)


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
    from ..mapping import Exchange
    from .baselines import TeamContext, bind_team

    p, n = config.params, len(starts)
    agents = [SamplingAgent(p.new_map(field.grid, v),
                            bind_team(make_sampler(name, p), TeamContext(v, n, field.grid, levels=(level,) * n)),
                            level, p, np.random.default_rng([seed, v])) for v in range(n)]
    exchange = Exchange([a.map for a in agents])
    pos = np.array(starts, dtype=float).reshape(n, 2)
    out: list[list] = [[] for _ in range(n)]
    nearest = []
    for k in range(1, int(round(config.hours * 3600 / config.dt)) + 1):
        for v, a in enumerate(agents):
            goal = a.target(*pos[v], (k - 1) * config.dt)
            pos[v] = _step_towards(*pos[v], goal.x, goal.y, config.v_max * config.dt)
            if a.observe(field, *pos[v], k * config.dt).status is PointStatus.PROCESSED:
                out[v].append(pos[v].copy())
        if share:
            exchange.share(pos, math.inf)
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        nearest.append(d.min(axis=1))
    return TeamFlight([np.asarray(o).reshape(-1, 2) for o in out], np.asarray(nearest).reshape(-1, n))


def _all_tied(prop, level: float) -> bool:
    """True if every stage-1 candidate of ``prop`` is equally close to ``level`` (stage 2 is a coin toss)."""
    gap = np.abs(prop.stats.mean.ravel()[prop.candidates] - math.log10(level))
    return bool(gap.size > 1 and np.all(gap - gap.min() <= TIE_TOL))


def _step_towards(x: float, y: float, tx: float, ty: float, reach: float) -> tuple[float, float]:
    """Move from ``(x, y)`` straight towards ``(tx, ty)`` by at most ``reach`` m."""
    dx, dy = tx - x, ty - y
    d = math.hypot(dx, dy)
    if d <= reach:
        return tx, ty
    return x + dx * reach / d, y + dy * reach / d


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
        sampler = make_sampler(name, config.params)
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
    cfg = asdict(config)
    note = (f"{config.hours:g} h flights, seeds 0..{config.seeds - 1}, v_max {config.v_max:g} m/s, "
            f"params {cfg['params']}" + (f", wall {wall_s:.0f} s" if wall_s is not None else ""))
    md.write_text(f"# Sampler harness\n\n{note}\n\n{markdown_table(rows)}")
    paths.append(md)
    for start in dict.fromkeys(f.start for f in flights):
        paths.append(plot_tracks([f for f in flights if f.start == start and f.seed == 0], field,
                                 out_dir / f"tracks-{start}.png", config.levels))
    return paths


def _write_csv(path: Path, rows: Sequence[dict]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


def plot_tracks(flights: Sequence[Flight], field, path: Path, levels: Sequence[float]) -> Path:
    """Tracks (grey) and samples (on-level red, others blue) over the true level contours.

    One panel per (sampler, level): rows samplers, columns levels. The view is the tracks' extent.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    samplers = list(dict.fromkeys(f.sampler for f in flights))
    fig, axes = plt.subplots(len(samplers), len(levels), figsize=(4 * len(levels), 4 * len(samplers)),
                             squeeze=False)
    lv = field.log10()
    g = field.grid
    for f in flights:
        ax = axes[samplers.index(f.sampler)][list(levels).index(f.level)]
        ax.contour(g.x, g.y, lv, levels=sorted(math.log10(v) for v in levels), colors=["0.6", "0.3", "k"],
                   linewidths=0.8)
        ax.contour(g.x, g.y, lv, levels=[math.log10(f.level)], colors="g", linewidths=1.5)
        ax.plot(f.track[:, 0], f.track[:, 1], color="0.5", lw=0.4)
        on = f.on_level
        ax.plot(f.sample_xy[~on, 0], f.sample_xy[~on, 1], ".", ms=1.5, color="tab:blue")
        ax.plot(f.sample_xy[on, 0], f.sample_xy[on, 1], ".", ms=1.5, color="tab:red")
        ax.plot(*f.track[0], "k^", ms=6)
        lo, hi = f.track.min(0), f.track.max(0)
        pad = max(300.0, 0.1 * float((hi - lo).max()))
        span = float((hi - lo).max()) / 2 + pad
        mid = (lo + hi) / 2
        ax.set_xlim(mid[0] - span, mid[0] + span)
        ax.set_ylim(mid[1] - span, mid[1] + span)
        ax.set_aspect("equal")
        ax.set_title(f"{f.sampler}, level {f.level:g}: on-level {on.mean() if on.size else float('nan'):.2f}",
                     fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"start {flights[0].start}, seed {flights[0].seed}: track grey, samples red on-level / blue off; "
                 "level green", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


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
