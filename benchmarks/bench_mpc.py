"""Per-solve time of one controller step (issue 5; paper vs fast, issue 7).

    python benchmarks/bench_mpc.py [--states 20] [--formulations paper fast] [--seed 0]

For each kind of step (typical tracking, near-collision, connectivity limit; 3 vehicles,
n_gamma = 8, N = 5) it solves the same seeded random states with each formulation, in one
process, one vehicle controller per formulation (persistent models, as in the closed loop,
warmed up once on other states),
and prints median / p95 / max of the step time (model update + solve + decode) in ms, the
binaries left and, with two formulations, the per-state ratio of the medians.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nbtrack.control import MPCParams
from nbtrack.control.mpc import VehicleController
from nbtrack.control.situations import KINDS, random_situation
from nbtrack.control.tracking import build_tracking_model


def _controller(params: MPCParams) -> VehicleController:
    models = {n: build_tracking_model(n, params) for n in range(1, params.n_max + 1)}
    return VehicleController(params, models)


def _stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return f"{np.median(a):8.2f} {np.percentile(a, 95):8.2f} {a.max():8.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=20, help="random states per kind")
    ap.add_argument("--formulations", nargs="+", default=["paper", "fast"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-gamma", type=int, default=8)
    args = ap.parse_args(argv)
    base = MPCParams(n_gamma=args.n_gamma, time_limit_s=10.0)
    print(f"3 vehicles, n_gamma = {base.n_gamma}, N = {base.N}, {args.states} states per kind, "
          f"HiGHS single-threaded; ms per step (median p95 max)")
    print(f"{'kind':15s} {'form':6s} {'median':>8s} {'p95':>8s} {'max':>8s}  binaries  status")
    for kind in KINDS:
        rng = np.random.default_rng([args.seed, KINDS.index(kind)])
        states = [random_situation(kind, rng, base) for _ in range(args.states)]
        times: dict[str, list[float]] = {}
        objs: dict[str, list[float]] = {}
        for form in args.formulations:
            ctrl = _controller(MPCParams(**{**base.__dict__, "formulation": form}))
            for kind_w in KINDS:  # build the lazily made models once, outside the timing
                ctrl.control(*random_situation(kind_w, np.random.default_rng(99), base))
            times[form], objs[form], nbin, bad = [], [], [], 0
            for st, tg in states:
                t0 = time.perf_counter()
                _, info = ctrl.control(st, tg)
                times[form].append(1e3 * (time.perf_counter() - t0))
                nbin.append(info.n_binaries)
                bad += info.status != "optimal"
            print(f"{kind:15s} {form:6s} {_stats(times[form])}  {np.median(nbin):8.0f}  "
                  f"{'all optimal' if not bad else f'{bad} not optimal'}")
        if len(args.formulations) == 2:
            a, b = (np.asarray(times[f]) for f in args.formulations)
            print(f"{kind:15s} ratio  {np.median(a) / np.median(b):8.1f}x median, "
                  f"{np.percentile(a, 95) / np.percentile(b, 95):.1f}x p95, "
                  f"{a.max() / b.max():.1f}x max ({args.formulations[0]} / {args.formulations[1]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
