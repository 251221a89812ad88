"""The Done-when table of issue 16 from campaign tables: per group and level, over the seeds, the
time-mean figures of the map at t against the truth at t (t >= output.settle_hours).

    python benchmarks/table_over_time.py campaigns/veering-eval/results.csv campaigns/veering-lawnmower/results.csv

Groups are (scenario, strategy, sampling.map_frame — ``plume+stability`` where
sampling.frame_stability is on, ``+reach`` where sampling.outer_reach is —, q: sampling.process_noise, or the q per level ``q1/q2/q3`` of
sampling.level_process_noise); per level: seeds, the mean over seeds of ``f1_time_mean`` (and its
smallest seed value), of ``contour_mean_m_time_mean`` and ``contour_p95_m_time_mean`` (their
largest), the worst F1 at any time of any seed, the lag; per group the smallest connectivity share, the smallest
pair distance between steps and the fallbacks (sum). Only runs with status ok count.
"""

from __future__ import annotations

import argparse
import math

from pathlib import Path

import pandas as pd

from nbtrack import scenario


def fmt(x: float, spec: str) -> str:
    """``x`` formatted; infinity (a time without a mapped contour) as ∞, missing as —."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return "∞" if math.isinf(x) else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="+")
    args = ap.parse_args()
    df = pd.concat([pd.read_csv(t) for t in args.tables], ignore_index=True)
    df = df[df["status"] == "ok"]
    for name, col in (("process_noise", "sampling.process_noise"), ("map_frame", "sampling.map_frame")):
        if col not in df:
            df[col] = None
        unset = df[col].isna()  # not varied: the run's own scenario says
        df.loc[unset, col] = [getattr(scenario.load(Path(f) / "config.toml").sampling, name)
                              for f in df.loc[unset, "folder"]]
    df["sampling.process_noise"] = df["sampling.process_noise"].astype(float)
    sampling = [scenario.load(Path(f) / "config.toml").sampling for f in df["folder"]]
    df["sampling.map_frame"] = [m + ("+stability" if m == "plume" and sp.frame_stability else "")
                                + ("+reach" if m == "plume" and sp.outer_reach else "")
                                for m, sp in zip(df["sampling.map_frame"], sampling)]
    # q per level where the run had one (sampling.level_process_noise), as "q1/q2/q3"
    per_level = [scenario.load(Path(f) / "config.toml").sampling.level_process_noise for f in df["folder"]]
    df["q"] = [("/".join(f"{v:g}" for v in lq) if lq else f"{q:g}")
               for lq, q in zip(per_level, df["sampling.process_noise"])]
    tags = sorted({c[len("f1_time_mean_"):] for c in df.columns if c.startswith("f1_time_mean_")}, key=float)
    print("| scenario | strategy | frame | q | level | seeds | F1 time-mean (min seed) | contour mean m (max seed) "
          "| contour p95 m (max seed) | worst F1 | lag s | connectivity | min pair m | fallbacks |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    keys = ["scenario", "strategy", "sampling.map_frame", "q"]
    for key, g in df.groupby(keys, dropna=False):
        for tag in tags:
            f1, d = g[f"f1_time_mean_{tag}"].astype(float), g[f"contour_mean_m_time_mean_{tag}"].astype(float)
            d = d.fillna(math.inf)  # a time with no mapped contour: infinite distance (null in JSON)
            p95 = g[f"contour_p95_m_time_mean_{tag}"].astype(float).fillna(math.inf)
            print(f"| {key[0]} | {key[1]} | {key[2]} | {key[3]} | {tag} | {', '.join(map(str, sorted(g['seed'])))} | "
                  f"{fmt(f1.mean(), '.3f')} ({fmt(f1.min(), '.3f')}) | {fmt(d.mean(), '.0f')} ({fmt(d.max(), '.0f')}) | "
                  f"{fmt(p95.mean(), '.0f')} ({fmt(p95.max(), '.0f')}) | "
                  f"{fmt(g[f'f1_worst_{tag}'].astype(float).min(), '.3f')} | "
                  f"{fmt(g[f'sample_age_median_s_time_median_{tag}'].astype(float).median(), '.0f')} | "
                  f"{fmt(g['connectivity_share'].min(), '.3f')} | {fmt(g['min_pair_distance_between_steps_m'].min(), '.1f')} | "
                  f"{int(g['mpc_fallbacks'].sum())} |")


if __name__ == "__main__":
    main()
