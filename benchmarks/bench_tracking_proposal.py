"""Cost of one ``track`` proposal on a map densely sampled for hours (issue 4: ~<= 1 ms).

    python benchmarks/bench_tracking_proposal.py [--hours 6.5]

Flies the harness vehicle on the default plume's 1e-5 contour (the densest: ~3000 samples on
2 km after 6.5 h) and on 1e-7, then times ``select`` at the last 200 sample positions (median, p95).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nbtrack.plume import default_plume
from nbtrack.sampling import make_sampler, new_map
from nbtrack.sim.harness import HarnessConfig, fly


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--hours", type=float, default=6.5)
    ap.add_argument("--sampler", default="track")
    args = ap.parse_args()
    field = default_plume()
    config = HarnessConfig(hours=args.hours)
    for level in (1e-5, 1e-7):
        sampler = make_sampler(args.sampler, config.sampling)
        f = fly(field, sampler, level, (500.0, 500.0), 0, config, "outside")
        m = new_map(config.sampling, field.grid, 0)
        rng = np.random.default_rng(0)
        for (x, y), t, z in zip(f.sample_xy, f.sample_t, f.sample_true_log10):
            m.record(float(t), float(x), float(y), float(z + rng.normal(0.0, 0.01)))
        times, reach = [], []
        for x, y in f.sample_xy[-200:]:
            t0 = time.perf_counter()
            p = sampler.select(m, (x, y), level, rng)
            times.append(time.perf_counter() - t0)
            w = p.stats.window
            reach.append(len(m.samples_in(w.grown(sampler.estimator_for(m).reach))))
        ms = 1e3 * np.array(times)
        print(f"{args.sampler} level {level:g}: {len(m)} samples, {np.median(reach):.0f} in reach (median): "
              f"proposal median {np.median(ms):.2f} ms, p95 {np.percentile(ms, 95):.2f} ms")


if __name__ == "__main__":
    main()
