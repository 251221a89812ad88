"""Figures of a run: the paper's Fig. 3 (a)-(d) and the metrics over time.

Functions take plain arrays (positions in m, fields in log10 kg/m^3) so they can be used on
any results folder; axes are labelled in km and kg/m^3 as in the paper.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..grid import Grid  # noqa: E402
from ..metrics import reconstruct  # noqa: E402

VEHICLE_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
LEVEL_STYLES = ("-", "--", ":", "-.")


def colour_of(vehicle: int) -> str:
    """Colour of a vehicle, consistent across figures."""
    return VEHICLE_COLOURS[vehicle % len(VEHICLE_COLOURS)]


def _km(a):
    return np.asarray(a, dtype=float) / 1000.0


def draw_field(ax, grid: Grid, field_log10: np.ndarray, floor_log10: float, levels, vmin=None):
    """Log-scale image of a field with its level contours; returns the image (for a colour bar)."""
    lv = np.log10(np.asarray(levels, dtype=float))
    vmin = float(lv.min() - 2) if vmin is None else vmin
    shown = np.ma.masked_less_equal(field_log10, max(floor_log10, vmin - 1))
    ext = [_km(e) for e in grid.extent]
    im = ax.imshow(shown, origin="lower", extent=ext, cmap="YlOrRd", vmin=vmin, vmax=float(lv.max() + 1),
                   interpolation="nearest")
    ax.contour(_km(grid.x), _km(grid.y), field_log10, levels=np.sort(lv), colors="k", linewidths=0.9)
    ax.set_xlabel("x [km]")
    ax.set_ylabel("y [km]")
    ax.set_aspect("equal")
    return im


def draw_true_contours(ax, grid: Grid, true_log10: np.ndarray, levels):
    """The true level contours, dashed grey, for comparison."""
    lv = np.sort(np.log10(np.asarray(levels, dtype=float)))
    ax.contour(_km(grid.x), _km(grid.y), true_log10, levels=lv, colors="0.45", linewidths=0.8, linestyles="--")


def _colourbar(fig, ax, im):
    cb = fig.colorbar(im, ax=ax, shrink=0.85)
    cb.set_label("log10 concentration [kg/m³]")


def snapshot(path: Path, grid: Grid, true_log10, rec_log10, floor_log10, levels, tracks, samples, title: str,
             every: int = 5) -> Path:
    """Fig. 3(a)-(c): trajectories, every ``every``-th sampling point and the interpolated field.

    ``tracks``: list per vehicle of (k, 2) positions, m. ``samples``: list per vehicle of (k, 2).
    """
    fig, ax = plt.subplots(figsize=(6.4, 5.4), constrained_layout=True)
    im = draw_field(ax, grid, rec_log10, floor_log10, levels)
    draw_true_contours(ax, grid, true_log10, levels)
    for v, (trk, smp) in enumerate(zip(tracks, samples)):
        if len(trk):
            ax.plot(_km(trk[:, 0]), _km(trk[:, 1]), color=colour_of(v), lw=0.5, alpha=0.8)
        if len(smp):
            s = smp[::every]
            ax.plot(_km(s[:, 0]), _km(s[:, 1]), "o", ms=2.0, color=colour_of(v), label=f"UAV {v + 1}")
    ax.set_xlim(_km(grid.xmin), _km(grid.xmax))
    ax.set_ylim(_km(grid.ymin), _km(grid.ymax))
    ax.set_title(title)
    if any(len(smp) for smp in samples):
        ax.legend(loc="upper left", fontsize=7, markerscale=2)
    _colourbar(fig, ax, im)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def comparison(path: Path, grid: Grid, true_log10, rec_log10, floor_log10, levels) -> Path:
    """Fig. 3(d): the final reconstruction beside the true plume."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), constrained_layout=True)
    for ax, field, title in zip(axes, (rec_log10, true_log10), ("reconstruction (linear interpolation)", "true plume")):
        im = draw_field(ax, grid, field, floor_log10, levels)
        ax.set_title(title)
    draw_true_contours(axes[0], grid, true_log10, levels)
    _colourbar(fig, axes, im)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def timeseries(path: Path, times_s, f1_by_level: dict, step_times_s, min_pair_m, max_pair_m, d_col, d_com) -> Path:
    """Metrics over time: F1 per level, minimum pair distance, maximum pair distance vs d_com."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True, constrained_layout=True)
    hours = np.asarray(times_s, dtype=float) / 3600
    for i, (level, f1) in enumerate(f1_by_level.items()):
        axes[0].plot(hours, f1, LEVEL_STYLES[i % len(LEVEL_STYLES)], marker="o", ms=3, label=f"{level:.0e} kg/m³")
    axes[0].set_ylabel("F1")
    axes[0].set_ylim(0, 1.02)
    axes[0].legend(fontsize=8)
    sh = np.asarray(step_times_s, dtype=float) / 3600
    axes[1].plot(sh, min_pair_m, lw=0.7)
    axes[1].axhline(d_col, color="r", ls="--", lw=0.8, label=f"d_col = {d_col:g} m")
    axes[1].set_ylabel("min pair distance [m]")
    axes[1].set_yscale("log")
    axes[1].legend(fontsize=8)
    axes[2].plot(sh, max_pair_m, lw=0.7)
    axes[2].axhline(d_com, color="r", ls="--", lw=0.8, label=f"d_com = {d_com:g} m")
    axes[2].set_ylabel("max pair distance [m]")
    axes[2].set_xlabel("time [h]")
    axes[2].legend(fontsize=8)
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def animate(path: Path, grid: Grid, true_log10, floor_log10, levels, traj_time_s, traj_xy, traj_target,
            sample_time_s, sample_vehicle, sample_xy, sample_log10, frames: int = 60, fps: int = 10) -> Path:
    """A GIF of a run: vehicles, their sampling points and the growing reconstruction over the true contours.

    ``traj_time_s`` (steps,), ``traj_xy`` and ``traj_target`` (steps, n, 2) in m; the samples as
    columns (time s, vehicle, (k, 2) positions m, measured log10 kg/m^3). The reconstruction of
    each frame is computed on a grid coarsened to at most 250 x 250 cells.
    """
    from matplotlib.animation import PillowWriter

    step = max(1, int(np.ceil(max(grid.nx, grid.ny) / 250)))
    coarse = Grid(grid.x0, grid.y0, grid.dx * step, grid.nx // step, grid.ny // step)
    n = traj_xy.shape[1]
    fig, ax = plt.subplots(figsize=(6.4, 5.6), constrained_layout=True)
    lv = np.log10(np.asarray(levels, dtype=float))
    blank = np.full(coarse.shape, floor_log10)
    im = ax.imshow(np.ma.masked_less_equal(blank, floor_log10), origin="lower", cmap="YlOrRd",
                   extent=[_km(e) for e in coarse.extent], vmin=float(lv.min() - 2), vmax=float(lv.max() + 1))
    draw_true_contours(ax, grid, true_log10, levels)
    dots = [ax.plot([], [], "o", ms=1.5, color=colour_of(v), alpha=0.6)[0] for v in range(n)]
    uavs = [ax.plot([], [], "^", ms=7, color=colour_of(v), mec="k", label=f"UAV {v + 1}")[0] for v in range(n)]
    goals = [ax.plot([], [], "x", ms=6, color=colour_of(v))[0] for v in range(n)]
    ax.set_xlim(_km(grid.xmin), _km(grid.xmax))
    ax.set_ylim(_km(grid.ymin), _km(grid.ymax))
    ax.set_xlabel("x [km]")
    ax.set_ylabel("y [km]")
    ax.legend(loc="upper left", fontsize=7)
    _colourbar(fig, ax, im)
    title = ax.set_title("")
    ks = np.unique(np.linspace(0, len(traj_time_s) - 1, frames).astype(int))
    writer = PillowWriter(fps=fps)
    fig.canvas.draw()  # lay the figure out once, so the frames keep their labels inside
    fig.set_layout_engine("none")
    with writer.saving(fig, str(path), dpi=80):
        for k in ks:
            t = traj_time_s[k]
            seen = sample_time_s <= t
            rec = reconstruct(sample_xy[seen, 0], sample_xy[seen, 1], sample_log10[seen], coarse, floor_log10)
            im.set_data(np.ma.masked_less_equal(rec, floor_log10))
            for v in range(n):
                mine = seen & (sample_vehicle == v)
                dots[v].set_data(_km(sample_xy[mine, 0]), _km(sample_xy[mine, 1]))
                uavs[v].set_data([_km(traj_xy[k, v, 0])], [_km(traj_xy[k, v, 1])])
                goals[v].set_data([_km(traj_target[k, v, 0])], [_km(traj_target[k, v, 1])])
            title.set_text(f"t = {t / 3600:.2f} h, {int(seen.sum())} samples")
            writer.grab_frame()
    plt.close(fig)
    return path
