"""A campaign's figures (``nbtrack report``): box plots across seeds and mean F1 over time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def campaign_boxes(path: Path, labels: list[str], panels: dict, rows: int, cols: int) -> Path:
    """One panel per ``(metric label, level tag)`` key of ``panels`` (row-major, ``rows`` x ``cols``),
    one box per group (``labels``) over its runs' values (non-finite values left out)."""
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.2 * rows), squeeze=False)
    for ax, ((label, tag), data) in zip(axes.ravel(), panels.items()):
        ax.boxplot([d[np.isfinite(d)] for d in data], showmeans=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{label}, level {tag} kg/m³", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def campaign_f1_time(path: Path, curves: dict, tags: list[str]) -> Path:
    """Mean F1 over time per group (``curves``: label -> table with ``time_s`` and ``f1_<tag>``),
    one panel per level tag."""
    fig, axes = plt.subplots(1, len(tags), figsize=(4 * len(tags), 3.2), squeeze=False)
    for j, tag in enumerate(tags):
        ax = axes[0][j]
        for label, c in curves.items():
            if f"f1_{tag}" in c:
                ax.plot(c["time_s"] / 3600, c[f"f1_{tag}"], marker=".", label=label)
        ax.set_title(f"mean F1, level {tag} kg/m³", fontsize=9)
        ax.set_xlabel("time, h")
        ax.set_ylim(0, 1)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
