"""A publication-quality picture of a concentration field (paper Fig. 1).

Log colour scale in kg m-3, axes in km, the tracked levels drawn as labelled
contours, optionally the UAVs' start positions. Draws on a bare
:class:`matplotlib.figure.Figure` (no pyplot state, no display needed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..plume import Field


def _level_label(level: float) -> str:
    """``1e-07`` -> ``$10^{-7}$`` (mathtext) for a decade, else ``1.5e-07``."""
    exponent = np.log10(level)
    if np.isclose(exponent, round(exponent)):
        return rf"$10^{{{int(round(exponent))}}}$"
    return f"{level:.2g}"


#: Okabe-Ito colours (colour-blind safe) for the level contours, lowest level first.
_CONTOUR_COLOURS = ("#0072B2", "#009E73", "#56B4E9", "#E69F00", "#CC79A7", "#D55E00")


def _tip(field: Field, level: float, peak: tuple[int, int]) -> tuple[float, float]:
    """Centre (km) of the cell at or above ``level`` farthest from cell ``peak`` ``(iy, ix)``.

    That is where the level's contour reaches farthest from the maximum (the plume's
    downwind tip), a spot where a label reads well.
    """
    iy, ix = np.nonzero(field.values >= level)
    k = int(np.argmax((iy - peak[0]) ** 2 + (ix - peak[1]) ** 2))
    x, y = field.grid.centre_of(iy[k], ix[k])
    return float(x) / 1000.0, float(y) / 1000.0


def plot_field(field: Field, path, levels=(1e-7, 1e-6, 1e-5), *, starts=None, source=None,
               title: str | None = None, vmin: float | None = None, dpi: int = 200) -> Path:
    """Write a PNG/PDF/SVG picture of ``field`` to ``path`` and return the path.

    Parameters
    ----------
    field:
        The concentration field, kg m-3.
    levels:
        Concentration levels (kg m-3) drawn as labelled contours.
    starts:
        Optional ``(n, 2)`` array of start positions (m), drawn as markers.
    source:
        Optional source position ``(x, y)`` (m), drawn as a star.
    title:
        Picture title; by default none (the caption belongs to the paper).
    vmin:
        Bottom of the colour scale, kg m-3; by default two decades below the lowest
        level. Lower values share the lowest colour; the top is the field's maximum.
    dpi:
        Resolution of raster outputs.
    """
    from matplotlib import colormaps, patheffects
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    path = Path(path)
    if not path.parent.is_dir():
        raise InputError("png", str(path), "a file in an existing folder")
    levels = sorted(float(v) for v in levels)
    g = field.grid
    if vmin is None:
        vmin = 10.0 ** (np.floor(np.log10(levels[0] if levels else 1e-7)) - 2)
    vmax = max(field.max, 10.0 * vmin)
    shown = np.clip(field.values, vmin, None)
    km = [e / 1000.0 for e in g.extent]
    xs, ys = g.x / 1000.0, g.y / 1000.0

    cmap = colormaps["magma_r"]
    fig = Figure(figsize=(6.4, 5.4), layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(shown, origin="lower", extent=km, cmap=cmap,
                   norm=LogNorm(vmin=vmin, vmax=vmax), interpolation="nearest")
    present = [v for v in levels if field.values.min() < v <= field.max]
    if present:
        colours = [_CONTOUR_COLOURS[i % len(_CONTOUR_COLOURS)] for i in range(len(present))]
        halo = [patheffects.withStroke(linewidth=3.0, foreground="white")]
        ax.contour(xs, ys, field.values, levels=present, colors="white", linewidths=3.2)
        ax.contour(xs, ys, field.values, levels=present, colors=colours, linewidths=1.5)
        peak = np.unravel_index(int(np.argmax(field.values)), field.values.shape)
        peak_km = (xs[peak[1]], ys[peak[0]])
        for v, colour in zip(present, colours):
            tip = _tip(field, v, peak)
            away = np.subtract(tip, peak_km)
            away = away / max(float(np.hypot(*away)), 1e-9)
            ax.annotate(_level_label(v), tip, xytext=16.0 * away, textcoords="offset points",
                        fontsize=10, color=colour, ha="center", va="center", path_effects=halo)
    if source is not None:
        ax.plot(source[0] / 1000.0, source[1] / 1000.0, "*", color="black", markersize=9,
                markeredgecolor="white", markeredgewidth=0.6, linestyle="none", label="source")
    if starts is not None:
        starts = np.asarray(starts, dtype=float).reshape(-1, 2) / 1000.0
        ax.plot(starts[:, 0], starts[:, 1], "^", color="#D55E00", markersize=5,
                markeredgecolor="white", markeredgewidth=0.6, linestyle="none", label="UAV start")
    if starts is not None or source is not None:
        ax.legend(loc="lower right", fontsize=8, framealpha=0.9)
    cbar = fig.colorbar(im, ax=ax, extend="min", shrink=0.9)
    cbar.set_label(r"concentration (kg m$^{-3}$)")
    for v, colour in zip(present, colours if present else []):
        cbar.ax.axhline(v, color=colour, linewidth=2.0)
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=10)
    fig.savefig(path, dpi=dpi)
    return path
