"""Summaries of a campaign table: mean +- 95 % confidence interval and comparison plots.

``nbtrack report TABLE`` reads the tidy table written by :mod:`nbtrack.campaign` and, per
group (scenario, strategy and every varied parameter; seeds are the replicates) and level:

- prints F1, mean contour distance (m) and coverage as ``mean +- half-width`` of the 95 %
  confidence interval of the mean (Student t with n - 1 degrees of freedom, n = successful
  seeds; a run with no reconstructed contour has no contour distance and is left out of that
  column's n, shown as ``n=``);
- draws box plots across seeds (``report_boxes.png``) and the mean F1 over time per strategy
  from each run folder's ``f1_over_time.csv`` (``report_f1_time.png``; runs without the file
  are listed as missing).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

#: The metrics summarised per level: column prefix -> (label, format).
SUMMARY_METRICS = {"f1": ("F1", "{:.3f}"), "contour_mean_m": ("contour mean m", "{:.0f}"),
                   "coverage": ("coverage", "{:.3f}")}
#: Columns that are not group keys even though they are not metrics.
_NOT_KEYS = {"run_id", "seed", "status", "error", "folder"}


@dataclass(frozen=True)
class Interval:
    """Mean and half-width of its 95 % t confidence interval over ``n`` finite values."""

    mean: float
    half: float
    n: int

    def text(self, fmt: str) -> str:
        """``mean +- half`` (``-`` when nothing is known, no interval for one value)."""
        if self.n == 0:
            return "-"
        m = fmt.format(self.mean)
        return m if self.n == 1 else f"{m} ± {fmt.format(self.half)}"


def t_interval(values, confidence: float = 0.95) -> Interval:
    """Mean and t-distribution half-width of ``values`` (NaN/inf left out)."""
    from scipy import stats

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = v.size
    if n == 0:
        return Interval(math.nan, math.nan, 0)
    if n == 1:
        return Interval(float(v[0]), math.nan, 1)
    half = stats.t.ppf(0.5 + confidence / 2, n - 1) * v.std(ddof=1) / math.sqrt(n)
    return Interval(float(v.mean()), float(half), n)


def load_table(path: str | Path):
    """The campaign table as a DataFrame (all rows, failed ones included)."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise InputError("table", str(path), "a results.csv written by nbtrack sweep")
    try:
        frame = pd.read_csv(path, encoding="utf-8")
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError("table", str(path), f"a CSV table written by nbtrack sweep ({type(exc).__name__}: "
                                             f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    missing = [c for c in ("run_id", "scenario", "strategy", "seed", "status") if c not in frame.columns]
    if missing:
        raise InputError("table", str(path), f"a campaign table (missing columns {missing})")
    cols = list(frame.columns)
    if not cols.index("scenario") < cols.index("status"):
        raise InputError("table", str(path), "the columns in nbtrack sweep's order (scenario before status)")
    frame["status"] = frame["status"].astype(str)
    for c in (c for c in cols if re.fullmatch(r"(f1|contour_mean_m|coverage)_.*", c)):
        frame[c] = pd.to_numeric(frame[c], errors="coerce")  # a damaged cell is a missing value, not a crash
    return frame


def levels_of(frame) -> list[str]:
    """The level tags of the table's per-level columns (``1e-07``), ascending."""
    tags = {m.group(1) for c in frame.columns if (m := re.fullmatch(r"f1_(\d.*e[-+]\d+)", c))}
    return sorted(tags, key=float)


def group_keys(frame) -> list[str]:
    """Columns identifying a group: scenario (if several), strategy and each varied field (the table's
    columns from ``scenario`` to ``status``, seed excepted)."""
    cols = list(frame.columns)
    params = cols[cols.index("scenario"):cols.index("status")] if "scenario" in cols else ["strategy"]
    return [c for c in params if c not in _NOT_KEYS and (c == "strategy" or frame[c].nunique() > 1)]


def summary_rows(frame) -> list[dict]:
    """Per group and level: the intervals of :data:`SUMMARY_METRICS` over successful seeds."""
    ok = frame[frame["status"] == "ok"]
    keys = group_keys(frame)
    rows = []
    for group, part in ok.groupby(keys, sort=False):
        group = group if isinstance(group, tuple) else (group,)
        for tag in levels_of(frame):
            row = dict(zip(keys, group), level=tag, runs=len(part))
            for prefix in SUMMARY_METRICS:
                col = f"{prefix}_{tag}"
                row[prefix] = t_interval(part[col]) if col in part else Interval(math.nan, math.nan, 0)
            rows.append(row)
    return rows


def markdown(rows: list[dict], frame) -> str:
    """The summary as a markdown table (mean ± 95 % CI half-width)."""
    keys = group_keys(frame)
    head = keys + ["level", "runs"] + [label for label, _ in SUMMARY_METRICS.values()]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r[k]) for k in keys] + [r["level"], str(r["runs"])]
        for prefix, (_, fmt) in SUMMARY_METRICS.items():
            iv: Interval = r[prefix]
            cells.append(iv.text(fmt) + (f" (n={iv.n})" if 0 < iv.n < r["runs"] else ""))
        lines.append("| " + " | ".join(cells) + " |")
    failed = frame[frame["status"] != "ok"]
    if len(failed):
        lines.append(f"\n{len(failed)} failed run(s): " + ", ".join(failed["run_id"].astype(str)))
    return "\n".join(lines) + "\n"


# --- plots ---------------------------------------------------------------------------------
def _label(frame, keys: list[str], group) -> str:
    group = group if isinstance(group, tuple) else (group,)
    return " ".join(str(g) for k, g in zip(keys, group) if k != "scenario" or frame[k].nunique() > 1)


def box_plots(frame, path: Path) -> Path:
    """Box plots across seeds: one panel per metric and level, one box per group."""
    from .plots import campaign_boxes

    ok = frame[frame["status"] == "ok"]
    keys, tags = group_keys(frame), levels_of(frame)
    groups = list(ok.groupby(keys, sort=False))
    panels = {(label, tag): [part[f"{prefix}_{tag}"].to_numpy(dtype=float) for _, part in groups]
              for prefix, (label, _) in SUMMARY_METRICS.items() for tag in tags}
    return campaign_boxes(path, [_label(frame, keys, g) for g, _ in groups], panels, len(SUMMARY_METRICS), len(tags))


def f1_curves(frame, table_dir: Path) -> tuple[dict, list[str]]:
    """Per group: (times s, mean F1 per level tag) over its runs' ``f1_over_time.csv``; missing run ids."""
    import pandas as pd

    ok = frame[frame["status"] == "ok"]
    keys = group_keys(frame)
    curves, missing = {}, []
    for group, part in ok.groupby(keys, sort=False):
        series = []
        for rid, folder in zip(part["run_id"], part["folder"]):
            f = Path(folder) if Path(folder).is_absolute() else table_dir / "runs" / str(rid)
            f = f / "f1_over_time.csv"
            if f.is_file():
                series.append(pd.read_csv(f))
            else:
                missing.append(str(rid))
        if series:
            n = min(len(s) for s in series)
            mean = pd.concat([s.iloc[:n].reset_index(drop=True) for s in series]).groupby(level=0).mean()
            curves[_label(frame, keys, group)] = mean
    return curves, missing


def f1_time_plot(frame, table_dir: Path, path: Path) -> tuple[Path, list[str]]:
    """Mean F1 over time per group, one panel per level; returns the path and runs lacking the data."""
    from .plots import campaign_f1_time

    curves, missing = f1_curves(frame, table_dir)
    return campaign_f1_time(path, curves, levels_of(frame)), missing


def report(table: str | Path, out: str | Path | None = None, plots: bool = True) -> tuple[str, list[Path]]:
    """Summary markdown of ``table`` and the plots written (into ``out``, default the table's folder)."""
    table = Path(table)
    frame = load_table(table)
    if not (frame["status"] == "ok").any():
        return markdown([], frame) + "no successful runs to summarise\n", []
    text = markdown(summary_rows(frame), frame)
    out = Path(out) if out is not None else table.parent
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.md").write_text(text)
    written = [out / "summary.md"]
    if plots:
        written.append(box_plots(frame, out / "report_boxes.png"))
        path, missing = f1_time_plot(frame, table.parent, out / "report_f1_time.png")
        written.append(path)
        if missing:
            text += f"\nno f1_over_time.csv for {len(missing)} run(s): " + ", ".join(missing) + "\n"
    return text, written
