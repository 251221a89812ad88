"""The whole paper mission on this code and on another checkout of nbtrack, alternating, same machine.

    git worktree add /tmp/nbtrack_base b86949b          # any earlier revision
    python benchmarks/bench_versions.py --baseline /tmp/nbtrack_base --hours 6.5 --repeats 2

Each repeat flies the mission once with the baseline (its ``src`` first on ``PYTHONPATH``) and once
with this checkout, in fresh processes, alternating, so a drift in the machine's speed hits both
alike. Prints each loop wall time (the mission's own ``wall_s``: stepping only, not the writing of
results), the medians and the ratio this / baseline, and the load average before each run.
A process per run is the only way to hold two versions of one package; everything else about the
runs is the same (the default scenario, no results folder).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

RUN = """
import json, sys, time
from nbtrack import scenario, sim
scn = scenario.paper_scenario()
scn = scn.replace(duration={seconds}, output={{"progress": False}})
t0 = time.perf_counter()
res = sim.run(scn)
m = res.metrics
print(json.dumps({{"loop_s": m["wall_s"], "total_s": time.perf_counter() - t0, "mpc_median_ms": m["mpc"]["median_ms"],
                  "mpc_p99_ms": m["mpc"]["p99_ms"], "f1": [lv["f1"] for lv in m["levels"]]}}))
"""


def fly(src: Path, seconds: float) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", RUN.format(seconds=seconds)], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True, help="another nbtrack checkout (its src/ is used)")
    ap.add_argument("--hours", type=float, default=6.5, help="simulated hours of the paper mission")
    ap.add_argument("--repeats", type=int, default=2, help="runs of each version, alternating")
    args = ap.parse_args()
    here = Path(__file__).resolve().parents[1] / "src"
    runs: dict[str, list[dict]] = {"baseline": [], "this": []}
    for i in range(args.repeats):
        for name, src in (("baseline", args.baseline / "src"), ("this", here)):
            load = os.getloadavg()[0]
            r = fly(src, args.hours * 3600)
            runs[name].append(r)
            print(f"repeat {i + 1} {name:8}: loop {r['loop_s']:.1f} s (total {r['total_s']:.1f} s), MPC median "
                  f"{r['mpc_median_ms']:.2f} ms, p99 {r['mpc_p99_ms']:.2f} ms, F1 "
                  + " / ".join(f"{f:.3f}" for f in r["f1"]) + f"  [load {load:.2f}]", flush=True)
    med = {k: statistics.median(r["loop_s"] for r in v) for k, v in runs.items()}
    print(f"median loop: baseline {med['baseline']:.1f} s, this {med['this']:.1f} s, "
          f"ratio this/baseline {med['this'] / med['baseline']:.2f}")


if __name__ == "__main__":
    main()
