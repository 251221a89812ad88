"""The rate of change of a dynamic field near its levels: the random-walk process noise it implies.

For mission times t every ``--step`` s and a lag ``--lag`` s, takes the cells within the on-level
band (10^0.25) of each level at t and the change of their log10 concentration over the lag;
``q = mean(dz^2) / lag`` ((log10 units)^2 / s) is the variance rate of a random walk with the same
spread of changes at that lag (docs/dynamic.md, "Choosing q"). Prints per level the rms change,
the q it implies and the memory (age at which sigma^2 + q a reaches 0.25^2).

    python benchmarks/field_rate.py examples/veering_wind.toml --lag 900
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from nbtrack import scenario
from nbtrack.levels import ON_LEVEL_DECADES
from nbtrack.mapping.estimate import memory_s
from nbtrack.sim.loop import load_field
from nbtrack.sim.timeline import truth_at


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--lag", type=float, default=900.0, help="lag, s (a typical revisit time)")
    ap.add_argument("--step", type=float, default=1800.0, help="time between evaluations, s")
    args = ap.parse_args()
    scn = scenario.load(args.scenario)
    fld = load_field(scn)
    floor = scn.sampling.floor
    times = np.arange(0.0, scn.duration - args.lag + 1e-9, args.step)
    print(f"{args.scenario}: lag {args.lag:g} s, {len(times)} times, q = mean(dz^2) / lag")
    print(f"{'level':>8} {'rms dz':>8} {'q':>10} {'memory h':>9}")
    for lv in scn.levels:
        ll = math.log10(lv)
        dz2 = []
        for t in times:
            a, b = truth_at(scn, fld, t).log10(floor), truth_at(scn, fld, t + args.lag).log10(floor)
            band = np.abs(a - ll) <= ON_LEVEL_DECADES
            dz2.append((b[band] - a[band]) ** 2)
        d = np.concatenate(dz2)
        q = float(d.mean() / args.lag)
        print(f"{lv:8.0e} {math.sqrt(d.mean()):8.3f} {q:10.2e} {memory_s(scn.sampling.noise_variance, q) / 3600:9.2f}")


if __name__ == "__main__":
    main()
