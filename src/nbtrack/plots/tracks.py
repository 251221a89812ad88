"""The sampler harness's picture (``nbtrack ablate``): tracks and samples over the true contours."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def tracks(flights: Sequence, field, path: Path, levels: Sequence[float]) -> Path:
    """Tracks (grey) and samples (on-level red, others blue) over the true level contours.

    One panel per (sampler, level): rows samplers, columns levels. The view is the tracks' extent.
    """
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
