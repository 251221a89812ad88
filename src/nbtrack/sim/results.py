"""From a finished record to figures: the metrics of a run and its results folder."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import metrics, plots
from ..plume import Field
from ..plume.contours import write_contours
from ..scenario import Scenario, dumps
from . import recorder as rec_io
from .recorder import Recorder
from .timeline import Timeline, truth_at


@dataclass
class Result:
    """A finished (or stopped) run: its scenario, record, metrics and where it was written.

    ``field`` is the truth at the run's end (``plume.frame(t_end)``: the field itself when static);
    ``plume`` the field the run flew in (a :class:`~nbtrack.plume.PlumeField`; None: ``field``)."""

    scenario: Scenario
    field: Field
    record: Recorder
    metrics: dict
    out: Path | None = None
    reconstruction_log10: np.ndarray | None = field(default=None, repr=False)
    #: Rows of ``metrics_over_time.csv`` (:data:`nbtrack.metrics.TIME_COLUMNS`), the end included.
    over_time: list = field(default_factory=list, repr=False)
    plume: object | None = field(default=None, repr=False)
    #: The maps (log10 kg/m^3) already made at snapshot times before the end (s -> field):
    #: :attr:`nbtrack.sim.timeline.Timeline.kept`; the figures remake the others.
    snapshot_maps: dict = field(default_factory=dict, repr=False)

    @property
    def flown(self):
        """The field as flown: :attr:`plume`, or :attr:`field` when it is not given."""
        return self.plume if self.plume is not None else self.field

    @property
    def levels(self) -> list[dict]:
        return self.metrics["levels"]


def reconstruction_at(rec: Recorder, fld: Field, t: float, scn: Scenario) -> np.ndarray:
    """The team's reconstruction (SPEC decision 11) of the map as it stands at ``t`` s (all samples
    taken up to ``t``; with process noise, those not yet forgotten, age-weighted)."""
    tl = Timeline(scn, fld)
    return tl.reconstruction(tl.samples(rec), t, fld.grid)


def evaluate(rec: Recorder, fld: Field, scn: Scenario, wall_s: float,
             timeline: Timeline | None = None) -> tuple[dict, np.ndarray, list]:
    """All figures of SPEC "How we measure" for a record; returns (metrics, final reconstruction,
    rows over time). The final scores compare the map at the end with the truth at the end; per
    level, the time-mean and worst figures over ``t >= output.settle_hours`` come from the rows
    over time (``timeline``'s, the end's row added)."""
    floor = scn.sampling.floor
    dt = scn.control.sample_time
    t_end = rec.done * dt
    tl = timeline if timeline is not None else Timeline(scn, fld)
    truth = truth_at(scn, fld, t_end).log10(floor)
    taken = tl.samples(rec)
    final = tl.reconstruction(taken, t_end, fld.grid)
    maps = tl.level_maps(taken, t_end, final)  # each level's map at the end, at its own q
    over_time = list(rec.over_time) + (tl.rows(rec, t_end, final, maps) if rec.done else [])
    settled = metrics.settled_summary(over_time, scn.output.settle_hours * 3600)
    xy = np.column_stack([rec.sample_array("x_m"), rec.sample_array("y_m")]) if rec.samples else np.empty((0, 2))
    true_at = np.log10(np.maximum(rec.sample_array("true_kg_m3"), floor)) if rec.samples else np.empty(0)
    level_col = rec.sample_array("level_kg_m3") if rec.samples else np.empty(0)
    levels = []
    for lv in scn.levels:
        mine = np.isclose(level_col, lv, rtol=1e-9)
        scores = metrics.level_scores(maps[lv], truth, fld.grid, lv, xy, true_at[mine]).as_dict()
        present = bool(np.any(truth >= np.log10(lv)))
        if not present:  # no true region at the end: reported as absent, not as F1 of a missing contour
            scores.update({k: float("nan") for k in ("f1", "iou", "contour_mean_m", "contour_p95_m",
                                                     "hausdorff_m", "coverage")})
        levels.append({**scores, "region": "present" if present else "absent", **settled.get(float(lv), {})})
    done = slice(0, rec.done)
    solves = rec.solve_seconds
    out = {
        "levels": levels,
        "connectivity_share": float(np.mean(rec.connected[done])) if rec.done else float("nan"),
        "within_dcom_share": float(np.mean(rec.within_dcom[done])) if rec.done else float("nan"),
        "min_pair_distance_m": float(rec.min_pair[done].min()) if rec.done else float("inf"),
        "min_pair_distance_between_steps_m": float(rec.min_pair_between_steps[done].min())
        if rec.done else float("inf"),
        "max_pair_distance_m": float(rec.max_pair[done].max()) if rec.done else 0.0,
        "mpc": {**metrics.timing_summary(solves), "fallbacks": int(rec.fallbacks),
                "time_limit_hits": int(rec.time_limit_hits), "solves": len(solves)},
        "samples": len(rec.samples),
        "steps": int(rec.done),
        "sim_s": float(t_end),
        "wall_s": float(wall_s),
        "realtime_factor": float(t_end / wall_s) if wall_s > 0 else float("inf"),
        "seed": int(scn.seed),
    }
    return out, final, over_time


def f1_timeseries(over_time: list, levels) -> tuple[np.ndarray, dict]:
    """F1 per level every ``output.metrics_interval`` s (and at the end), from the rows over time
    (NaN where the level is absent)."""
    times = np.array(sorted({r["time_s"] for r in over_time}), dtype=float)
    f1 = {lv: [r["f1"] for r in over_time if r["level_kg_m3"] == float(lv)] for lv in levels}
    return times, f1


def write_folder(out: Path, result: Result) -> Path:
    """Write the results folder of ``result`` into ``out`` (created if needed)."""
    out = Path(out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    scn, rec, fld = result.scenario, result.record, result.field
    dt = scn.control.sample_time
    floor = scn.sampling.floor
    (out / "config.toml").write_text(dumps(scn))
    rec_io.write_metrics(out / "metrics.json", result.metrics)
    rec_io.write_samples(out / "samples.csv", rec, fld.georef)
    rec_io.write_trajectories(out / "trajectories.csv", rec, dt, fld.georef)
    truth = fld.log10(floor)  # the truth at the end
    final = result.reconstruction_log10
    rec_io.write_reconstruction(out / "reconstruction.nc", fld.grid, final, truth, floor, fld.georef)
    write_contours(out / "contours.geojson", final, fld.grid, scn.levels, georef=fld.georef,
                   properties={"source": "reconstruction", "sim_s": rec.done * dt})
    times, f1 = f1_timeseries(result.over_time, scn.levels)
    write_f1_over_time(out / "f1_over_time.csv", times, f1)
    rec_io.write_metrics_over_time(out / "metrics_over_time.csv", result.over_time)
    _figures(figs, result, truth, final, times, f1)
    return out


def level_tag(level: float) -> str:
    """A level as a column suffix: ``1e-07`` (shortest exact ``g`` form for levels like ``2.5e-07``)."""
    short = f"{level:.0e}"
    return short if float(short) == level else f"{level:g}"


def write_f1_over_time(path: Path, times: np.ndarray, f1: dict) -> None:
    """``f1_over_time.csv``: ``time_s``, then ``f1_<level>`` per level, every ``output.metrics_interval``."""
    levels = sorted(f1)
    lines = ["time_s," + ",".join(f"f1_{level_tag(lv)}" for lv in levels)]
    lines += [f"{t:g}," + ",".join(f"{f1[lv][i]:.6g}" for lv in levels) for i, t in enumerate(times)]
    path.write_text("\n".join(lines) + "\n")


def _figures(figs: Path, result: Result, truth: np.ndarray, final: np.ndarray, times: np.ndarray,
             f1: dict) -> None:
    scn, rec, fld = result.scenario, result.record, result.field
    dt = scn.control.sample_time
    floor_l = np.log10(scn.sampling.floor)
    t_end = rec.done * dt
    snaps = [h * 3600 for h in scn.output.snapshot_hours if h * 3600 < t_end] + [t_end]
    vehicle_col = rec.sample_array("vehicle") if rec.samples else np.empty(0)
    time_col = rec.sample_array("time_s") if rec.samples else np.empty(0)
    xy = np.column_stack([rec.sample_array("x_m"), rec.sample_array("y_m")]) if rec.samples else np.empty((0, 2))
    centres = plots.centres_km(fld.grid)  # one mesh for every contour below
    for letter, t in zip("abc", snaps[-3:] if len(snaps) > 3 else snaps):
        k = int(round(t / dt))
        tracks = [rec.trajectory[:k, v, :2] for v in range(rec.n_vehicles)]
        samples = [xy[(vehicle_col == v) & (time_col <= t)] for v in range(rec.n_vehicles)]
        field_t = final if t == t_end else result.snapshot_maps[t] if t in result.snapshot_maps \
            else reconstruction_at(rec, result.flown, t, scn)
        moving = t != t_end and getattr(result.flown, "is_dynamic", False)  # a static truth is the end's
        truth_t = truth_at(scn, result.flown, t).log10(scn.sampling.floor) if moving else truth
        plots.snapshot(figs / f"fig3{letter}_{t / 3600:.1f}h.png", fld.grid, truth_t, field_t, floor_l, scn.levels,
                       tracks, samples, f"t = {t / 3600:.1f} h (every 5th sampling point)", centres=centres)
    plots.comparison(figs / "fig3d_reconstruction.png", fld.grid, truth, final, floor_l, scn.levels, centres)
    steps = np.arange(rec.done) * dt
    plots.f1_over_time(figs / "f1_over_time.png", result.over_time, scn.levels, scn.output.settle_hours)
    plots.timeseries(figs / "metrics_over_time.png", times, f1, steps,
                     rec.min_pair_between_steps[: rec.done], rec.max_pair[: rec.done], scn.control.d_col,
                     scn.control.d_com)


def animate_folder(folder: Path, out: Path | None = None, frames: int = 60, field=None) -> Path:
    """Animate a results folder (``nbtrack animate DIR``): writes ``animation.mp4`` in it by default
    (``animation.gif`` where ffmpeg is not installed). ``field``: the run's field (a dynamic one is
    drawn as it moves; default: the truth at the end from ``reconstruction.nc``).

    A folder that is not a complete, well-formed run (missing or malformed files) is an
    :class:`~nbtrack.errors.InputError` naming the file."""
    from ..errors import InputError
    from ..scenario import load

    folder = Path(folder)
    for name in ("config.toml", "samples.csv", "trajectories.csv", "reconstruction.nc"):
        if not (folder / name).is_file():
            raise InputError("results folder", str(folder), f"a folder written by nbtrack run (no {name})")
    scn = load(folder / "config.toml")
    grid, truth = _read_truth(folder / "reconstruction.nc", scn.sampling.floor)
    n = len(scn.vehicles)
    traj = _read_table(folder / "trajectories.csv", len(rec_io.TRAJECTORY_COLUMNS))
    if traj.shape[0] % n:
        raise InputError("trajectories.csv", str(folder / "trajectories.csv"),
                         f"one row per step and vehicle ({traj.shape[0]} rows for {n} vehicles)")
    traj = traj.reshape(-1, n, traj.shape[1])
    smp = _read_table(folder / "samples.csv", len(rec_io.SAMPLE_COLUMNS))
    if smp.size and not (np.all(smp[:, 4] > 0) and np.all(np.isin(smp[:, 1], np.arange(n)))):
        raise InputError("samples.csv", str(folder / "samples.csv"),
                         f"measured concentrations > 0 and vehicle numbers 0..{n - 1}")
    out = Path(out) if out is not None else folder / "animation.mp4"
    truth_of = in_frame = None
    if field is not None and getattr(field, "is_dynamic", False):
        def truth_of(t: float) -> np.ndarray:
            return truth_at(scn, field, t).log10(scn.sampling.floor)
    if scn.sampling.map_frame == "plume":  # the map at t as the run's maps and metrics saw it
        if field is None:
            raise InputError("sampling.map_frame", "plume", "the run's field (its wind re-projects the samples): "
                             f"{scn.plume!r} could not be loaded")
        tl = Timeline(scn, field)
        taken = {"t": smp[:, 0], "x": smp[:, 2], "y": smp[:, 3], "z": np.log10(smp[:, 4])}

        def in_frame(t: float):
            s = tl.in_frame(taken, t)
            return s["x"], s["y"], s["z"]
    return plots.animate(out, grid, truth, np.log10(scn.sampling.floor), scn.levels, traj[:, 0, 0],
                         traj[:, :, 2:4], traj[:, :, 8:10], smp[:, 0], smp[:, 1].astype(int), smp[:, 2:4],
                         np.log10(smp[:, 4]), frames=frames, truth_of=truth_of, sigma2=scn.sampling.noise_variance,
                         process_noise=scn.sampling.process_noise, in_frame=in_frame)


def _read_table(path: Path, columns: int) -> np.ndarray:
    """A results CSV (header line, then at least ``columns`` numeric columns) as an array."""
    from ..errors import InputError

    try:
        a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(path.name, str(path), f"a CSV table written by nbtrack run ({exc})") from None
    if a.size and a.shape[1] < columns:
        raise InputError(path.name, str(path), f"at least {columns} columns per row")
    return a.reshape(-1, a.shape[1] if a.size else columns)


def _read_truth(path: Path, floor: float):
    """The grid (in the run's metres) and the true log10 field of a ``reconstruction.nc``."""
    import xarray as xr

    from ..errors import InputError
    from ..grid import Grid

    try:
        with xr.open_dataset(path) as ds:
            origin = ds["crs"].attrs if "crs" in ds else {}
            x = ds["x"].values - float(origin.get("nbtrack_x_origin", 0.0))
            y = ds["y"].values - float(origin.get("nbtrack_y_origin", 0.0))
            truth = np.log10(np.maximum(ds["concentration"].values, floor))
        grid = Grid(float(x[0]), float(y[0]), float(x[1] - x[0]), len(x), len(y))
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 -- xarray/netCDF raise many types for a bad file
        raise InputError("reconstruction.nc", str(path), f"a NetCDF file written by nbtrack run "
                                                         f"({type(exc).__name__}: {exc})") from None
    if truth.shape != grid.shape:
        raise InputError("reconstruction.nc", str(path), f"a concentration of shape {grid.shape}")
    return grid, truth
