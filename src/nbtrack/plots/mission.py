"""Figures of a run: the paper's Fig. 3 (a)-(d) and the metrics over time.

Functions take plain arrays (positions in m, fields in log10 kg/m^3) so they can be used on
any results folder; axes are labelled in km and kg/m^3 as in the paper.
"""

from __future__ import annotations

import math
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


#: Resolution of the run's figures (dots per inch).
DPI = 150


def image_pixels(ax, dpi: float) -> tuple[tuple[np.ndarray, tuple[float, float]], ...]:
    """The whole pixels an image filling the axes ``ax`` is drawn into when its figure is saved at
    ``dpi`` (after the aspect adjustment; matplotlib rounds an image's box to whole pixels, half up
    in x and half down in y): per axis, x then y, the pixel centres and the block's two edges, as
    fractions of the axes' span (0 at its left or bottom, 1 at its right or top)."""
    ax.apply_aspect()
    box = ax.get_position()
    width_in, height_in = ax.figure.get_size_inches()
    out = []
    for lo, hi, first, last in ((box.x0 * width_in * dpi, box.x1 * width_in * dpi, math.floor(box.x0 * width_in * dpi + 0.5),
                                 math.floor(box.x1 * width_in * dpi + 0.5 + 1e-8)),
                                (box.y0 * height_in * dpi, box.y1 * height_in * dpi,
                                 math.ceil(box.y0 * height_in * dpi - 0.5 - 1e-8), math.ceil(box.y1 * height_in * dpi - 0.5))):
        span = hi - lo
        out.append(((np.arange(first, last) + 0.5 - lo) / span, ((first - lo) / span, (last - lo) / span)))
    return tuple(out)


def reduced(field: np.ndarray, extent, pixels) -> tuple[np.ndarray, list[float]]:
    """``field`` (rows, columns of cells over ``extent`` = (left, right, bottom, top)) as a raster of
    the ``pixels`` of :func:`image_pixels`, and that raster's extent: at each pixel centre, the cell
    matplotlib's nearest resampling picks (the cell under the centre, at Agg's 1/256 pixel
    precision). A dimension with no more cells than pixels is kept whole, over ``extent``."""
    picks, ext = [], []
    for n, (lo, hi), (centres, edges) in zip(field.shape[::-1], (extent[:2], extent[2:]), pixels):
        if len(centres) >= n:
            picks.append(np.arange(n))
            ext += [lo, hi]
            continue
        picks.append(np.minimum(np.floor(np.floor(centres * n * 256 + 0.5) / 256), n - 1).astype(np.intp))
        ext += [lo + edges[0] * (hi - lo), lo + edges[1] * (hi - lo)]
    return field[np.ix_(picks[1], picks[0])], ext


def centres_km(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """The cell centres of ``grid`` as two (ny, nx) arrays x, y in km (``np.meshgrid``, as a contour
    of the 1-D centres makes them): made once, they serve every contour of fields on that grid."""
    return tuple(np.meshgrid(_km(grid.x), _km(grid.y)))


def draw_field(ax, grid: Grid, field_log10: np.ndarray, floor_log10: float, levels, vmin=None, dpi=None,
               centres=None):
    """Log-scale image of a field with its level contours; returns the image (for a colour bar).

    With ``dpi`` (the resolution the figure will be saved at), the image is the field
    :func:`reduced` to the pixels the axes cover (:func:`image_pixels`), so drawing it resamples no
    more cells than there are pixels; the contours are traced on the whole field either way, at
    ``centres`` (:func:`centres_km`; default: made here). The view is the grid's extent."""
    lv = np.log10(np.asarray(levels, dtype=float))
    vmin = float(lv.min() - 2) if vmin is None else vmin
    ext = [_km(e) for e in grid.extent]
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    image, box = (field_log10, ext) if dpi is None else reduced(field_log10, ext, image_pixels(ax, dpi))
    shown = np.ma.masked_less_equal(image, max(floor_log10, vmin - 1))
    # Nearest cell per pixel, coloured after resampling ("data" stage): the same pixels as colouring
    # every cell first (matplotlib's "auto" choice when cells are smaller than 3 pixels), without
    # an RGBA copy of the whole image (issue 19).
    im = ax.imshow(shown, origin="lower", extent=box, cmap="YlOrRd", vmin=vmin, vmax=float(lv.max() + 1),
                   interpolation="nearest", interpolation_stage="data")
    ax.contour(*(centres or centres_km(grid)), field_log10, levels=np.sort(lv), colors="k", linewidths=0.9)
    ax.set_xlabel("x [km]")
    ax.set_ylabel("y [km]")
    return im


def draw_true_contours(ax, grid: Grid, true_log10: np.ndarray, levels, centres=None):
    """The true level contours, dashed grey, for comparison (at ``centres``, as in :func:`draw_field`)."""
    lv = np.sort(np.log10(np.asarray(levels, dtype=float)))
    ax.contour(*(centres or centres_km(grid)), true_log10, levels=lv, colors="0.45", linewidths=0.8, linestyles="--")


def _colourbar(fig, im, rect=None, ax=None):
    """The colour bar of ``im``: in the figure rectangle ``rect`` (left, bottom, width, height), or
    beside ``ax`` (laid out by the figure's layout engine)."""
    cb = fig.colorbar(im, cax=fig.add_axes(rect)) if rect is not None else fig.colorbar(im, ax=ax, shrink=0.85)
    cb.set_label("log10 concentration [kg/m³]")


# Fixed layouts (figure fractions: left, bottom, width, height): the places matplotlib's constrained
# layout gives the paper scenario's figures, without its cost (text extents of every tick, per figure).
SNAPSHOT_AXES = ((0.0994, 0.0877, 0.7305, 0.8657),)
SNAPSHOT_COLOURBAR = (0.8827, 0.1526, 0.031, 0.7359)
COMPARISON_AXES = ((0.0575, 0.0923, 0.376, 0.8616), (0.5051, 0.0923, 0.376, 0.8616))
COMPARISON_COLOURBAR = (0.9307, 0.1569, 0.016, 0.7324)
THREE_ROWS = tuple((0.0, b, 0.0, 0.2966) for b in (0.6966, 0.3773, 0.0631))  # left, width per figure


def _place(axes, rects, left=None, width=None) -> None:
    """Put ``axes`` at the fixed ``rects`` (with ``left``/``width`` overriding each rect's)."""
    for ax, (x, y, w, h) in zip(np.ravel(axes), rects):
        ax.set_position((x if left is None else left, y, w if width is None else width, h))


def snapshot(path: Path, grid: Grid, true_log10, rec_log10, floor_log10, levels, tracks, samples, title: str,
             every: int = 5, centres=None) -> Path:
    """Fig. 3(a)-(c): trajectories, every ``every``-th sampling point and the interpolated field.

    ``tracks``: list per vehicle of (k, 2) positions, m. ``samples``: list per vehicle of (k, 2).
    ``centres``: the grid's :func:`centres_km`, when several figures share them.
    """
    centres = centres or centres_km(grid)
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    _place([ax], SNAPSHOT_AXES)
    im = draw_field(ax, grid, rec_log10, floor_log10, levels, dpi=DPI, centres=centres)
    draw_true_contours(ax, grid, true_log10, levels, centres)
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
    _colourbar(fig, im, SNAPSHOT_COLOURBAR)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def comparison(path: Path, grid: Grid, true_log10, rec_log10, floor_log10, levels, centres=None) -> Path:
    """Fig. 3(d): the final reconstruction beside the true plume (``centres`` as in :func:`snapshot`)."""
    centres = centres or centres_km(grid)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    _place(axes, COMPARISON_AXES)
    for ax, field, title in zip(axes, (rec_log10, true_log10), ("reconstruction (linear interpolation)", "true plume")):
        im = draw_field(ax, grid, field, floor_log10, levels, dpi=DPI, centres=centres)
        ax.set_title(title)
    draw_true_contours(axes[0], grid, true_log10, levels, centres)
    _colourbar(fig, im, COMPARISON_COLOURBAR)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def timeseries(path: Path, times_s, f1_by_level: dict, step_times_s, min_pair_m, max_pair_m, d_col, d_com) -> Path:
    """Metrics over time: F1 per level, minimum pair distance, maximum pair distance vs d_com."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    _place(axes, THREE_ROWS, left=0.0973, width=0.8967)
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
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def movie_writer(path: Path, fps: int):
    """``(path, writer)``: an mp4 through ffmpeg when it is installed and ``path`` ends in .mp4, else
    a GIF through Pillow (``path`` with the suffix .gif)."""
    from matplotlib.animation import FFMpegWriter, PillowWriter, writers

    path = Path(path)
    if path.suffix.lower() == ".mp4" and writers.is_available("ffmpeg"):
        return path, FFMpegWriter(fps=fps)
    return path.with_suffix(".gif"), PillowWriter(fps=fps)


def animate(path: Path, grid: Grid, true_log10, floor_log10, levels, traj_time_s, traj_xy, traj_target,
            sample_time_s, sample_vehicle, sample_xy, sample_log10, frames: int = 60, fps: int = 10,
            truth_of=None, sigma2: float = 1e-4, process_noise: float = 0.0, in_frame=None) -> Path:
    """An animation of a run: the true field at t (left) beside the map as it stands at t (right),
    the vehicles, their targets and sampling points; the true contours at t dashed on both.

    ``traj_time_s`` (steps,), ``traj_xy`` and ``traj_target`` (steps, n, 2) in m; the samples as
    columns (time s, vehicle, (k, 2) positions m, measured log10 kg/m^3). ``truth_of(t)`` gives
    the true log10 field at mission time ``t`` on ``grid`` (a dynamic field); without it
    ``true_log10`` is the truth throughout. The map at t is :func:`~nbtrack.metrics.reconstruct_at`
    with the run's noise ``sigma2`` and ``process_noise``, of the samples as ``in_frame(t)``
    places them (``(x, y, z)`` columns; the plume frame's re-projection) if given. Both are drawn on a grid coarsened to at
    most 250 x 250 cells. Writes an mp4 where ffmpeg is installed and ``path`` ends in .mp4, else a
    GIF (:func:`movie_writer`); returns the file written.
    """
    from ..metrics import reconstruct_at

    step = max(1, int(np.ceil(max(grid.nx, grid.ny) / 250)))
    coarse = Grid(grid.x0, grid.y0, grid.dx * step, grid.nx // step, grid.ny // step)
    def coarsen(a):
        return np.asarray(a)[::step, ::step][: coarse.ny, : coarse.nx]

    static_truth = coarsen(true_log10)
    n = traj_xy.shape[1]
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.4), constrained_layout=True)
    lv = np.log10(np.asarray(levels, dtype=float))
    ext = [_km(e) for e in coarse.extent]
    blank = np.ma.masked_less_equal(np.full(coarse.shape, floor_log10), floor_log10)
    images, contours = [], [None, None]
    for ax, title in zip(axes, ("true field at t", "map at t (reconstruction)")):
        images.append(ax.imshow(blank, origin="lower", cmap="YlOrRd", extent=ext, vmin=float(lv.min() - 2),
                                vmax=float(lv.max() + 1)))
        ax.set_xlim(_km(grid.xmin), _km(grid.xmax))
        ax.set_ylim(_km(grid.ymin), _km(grid.ymax))
        ax.set_xlabel("x [km]")
        ax.set_ylabel("y [km]")
        ax.set_title(title, fontsize=9)
    ax = axes[1]
    dots = [ax.plot([], [], "o", ms=1.5, color=colour_of(v), alpha=0.6)[0] for v in range(n)]
    uavs = [a.plot([], [], "^", ms=7, color=colour_of(v), mec="k", label=f"UAV {v + 1}")[0]
            for a in axes for v in range(n)]
    goals = [ax.plot([], [], "x", ms=6, color=colour_of(v))[0] for v in range(n)]
    axes[0].legend(loc="upper left", fontsize=7)
    _colourbar(fig, images[0], ax=axes)
    title = fig.suptitle("")
    ks = np.unique(np.linspace(0, len(traj_time_s) - 1, frames).astype(int))
    path, writer = movie_writer(path, fps)
    fig.canvas.draw()  # lay the figure out once, so the frames keep their labels inside
    fig.set_layout_engine("none")
    with writer.saving(fig, str(path), dpi=80):
        for k in ks:
            t = traj_time_s[k]
            seen = sample_time_s <= t
            truth = coarsen(truth_of(t)) if truth_of is not None else static_truth
            mx, my, mz = in_frame(t) if in_frame is not None else (sample_xy[:, 0], sample_xy[:, 1], sample_log10)
            rec = reconstruct_at(t, sample_time_s, mx, my, mz, coarse, floor_log10, sigma2, process_noise)
            for i, (im, shown) in enumerate(zip(images, (truth, rec))):
                im.set_data(np.ma.masked_less_equal(shown, floor_log10))
                if contours[i] is not None:
                    contours[i].remove()
                contours[i] = axes[i].contour(_km(coarse.x), _km(coarse.y), truth, levels=np.sort(lv), colors="0.3",
                                              linewidths=0.8, linestyles="--")
            for v in range(n):
                mine = seen & (sample_vehicle == v)
                dots[v].set_data(_km(sample_xy[mine, 0]), _km(sample_xy[mine, 1]))
                for j in (0, 1):
                    uavs[j * n + v].set_data([_km(traj_xy[k, v, 0])], [_km(traj_xy[k, v, 1])])
                goals[v].set_data([_km(traj_target[k, v, 0])], [_km(traj_target[k, v, 1])])
            title.set_text(f"t = {t / 3600:.2f} h, {int(seen.sum())} samples")
            writer.grab_frame()
    plt.close(fig)
    return path


def f1_over_time(path: Path, rows: list[dict], levels, settle_h: float) -> Path:
    """F1, the contour's mean distance and the area above each level over time
    (``metrics_over_time.csv`` rows): the map at t against the truth at t. The times a level is
    absent from the truth are marked on the F1 axis (x), not drawn as F1 = 0; the areas show the
    map following a shrinking plume down (truth solid, map dashed)."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    _place(axes, THREE_ROWS, left=0.111, width=0.8831)
    for i, level in enumerate(levels):
        mine = [r for r in rows if r["level_kg_m3"] == float(level)]
        h = np.array([r["time_s"] for r in mine]) / 3600
        style = dict(ls=LEVEL_STYLES[i % len(LEVEL_STYLES)], marker="o", ms=3)
        line = axes[0].plot(h, [r["f1"] for r in mine], label=f"{level:.0e} kg/m³", **style)[0]
        c = line.get_color()
        axes[1].plot(h, [r["contour_mean_m"] for r in mine], color=c, **style)
        axes[2].plot(h, [r["true_area_m2"] / 1e6 for r in mine], color=c, ls="-", lw=1.2)
        axes[2].plot(h, [r["est_area_m2"] / 1e6 for r in mine], color=c, ls="--", lw=1.2)
        gone = np.array([r["region"] == "absent" for r in mine], dtype=bool)
        if gone.any():
            axes[0].plot(h[gone], np.zeros(gone.sum()), "x", color=c, ms=6, clip_on=False,
                         label=f"{level:.0e} absent from the truth")
    for ax in axes:
        ax.axvline(settle_h, color="0.6", lw=0.8, ls=":")
    axes[0].set_ylabel("F1 (map at t vs truth at t)")
    axes[0].set_ylim(0, 1.02)
    axes[0].legend(fontsize=7)
    axes[1].set_ylabel("contour mean distance [m]")
    d = np.array([r["contour_mean_m"] for r in rows], dtype=float)
    if np.any(np.isfinite(d) & (d > 0)):
        axes[1].set_yscale("log")
    axes[2].set_ylabel("area above the level [km²]\n(truth solid, map dashed)")
    a = np.array([[r["true_area_m2"], r["est_area_m2"]] for r in rows], dtype=float)
    if np.any(a > 0):
        axes[2].set_yscale("log")
    axes[2].set_xlabel("time [h]")
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
