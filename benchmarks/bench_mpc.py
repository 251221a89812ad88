"""Per-solve time of one controller step (issue 5; paper vs fast, issue 7).

    python benchmarks/bench_mpc.py [--states 20] [--formulations paper fast] [--seed 0]
                                   [--warmup 1] [--closed-loop STEPS] [--mission-minutes MIN]

For each kind of step (typical tracking, near-collision, connectivity limit; 3 vehicles,
n_gamma = 8, N = 5) it solves the same seeded random states with each formulation, in one
process, one vehicle controller per formulation (persistent models, as in the closed loop,
first warmed up on ``--warmup`` other states of every kind, untimed), and prints median /
p95 / max of the step time (model update + solve + decode) in ms, the binaries left and,
with two formulations, the ratios. ``--closed-loop`` first flies an
orbit scenario (crossing orbits and a wide one) and times both on the recorded steps;
``--mission-minutes`` flies the paper scenario (defaults, embedded plume, seed 1) and times
both on its recorded steps: the per-step ratio of the real mission.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nbtrack.config import Control
from nbtrack.control import MPCParams
from nbtrack.control.mpc import VehicleController
from nbtrack.control.situations import KINDS, random_situation


def _controller(params: MPCParams) -> VehicleController:
    return VehicleController(params)  # builds its models of sizes 1..n_max


def _with(params: MPCParams, **control) -> MPCParams:
    """``params`` with some control fields changed."""
    return MPCParams(Control(**{**params.control.model_dump(), **control}), params.area, params.comm_range)


def _stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return f"{np.median(a):8.2f} {np.percentile(a, 95):8.2f} {a.max():8.2f}"


def _orbit_targets(t: int) -> np.ndarray:
    """Targets (3, 2) at step t: two crossing 600 m orbits in opposite senses (the vehicles
    meet near the centre: near-collision steps) and one 2400 m orbit (far from the others:
    connectivity-limit steps); each target moves at about 5 m/s."""
    a, b = 5.0 / 600.0 * (t - 150), 5.0 / 2400.0 * t  # the two small orbits meet at t = 150
    return np.array([[4400 + 600 * np.cos(a), 5000 + 600 * np.sin(a)],
                     [5600 - 600 * np.cos(a), 5000 + 600 * np.sin(a)],
                     [5000 + 2400 * np.cos(b + 2.0), 5000 + 2400 * np.sin(b + 2.0)]])


def _subsystem_steps(st: np.ndarray, tg: np.ndarray, params: MPCParams) -> list[tuple]:
    """Every vehicle's controller call at one step: (vehicle, subsystem states, targets, own
    row), the subsystem selected and ordered as :meth:`DistributedMPC.control` does."""
    from nbtrack.control import select_subsystem

    out = []
    for v in range(st.shape[0]):
        order = np.sort(select_subsystem(v, st[:, :2], params.comm_range, params.control.n_max))
        out.append((v, st[order], tg[order], int(np.searchsorted(order, v))))
    return out


def time_recorded(label: str, record: list[tuple], params: MPCParams, formulations: list[str]) -> None:
    """Time each formulation on recorded controller calls, one formulation after the other
    over the whole record (one persistent controller per vehicle, as in a flight); print the stats (median p95 p99 max mean, ms) and,
    with both formulations, the ratios."""
    times: dict[str, list[float]] = {}
    for f in formulations:
        prm = _with(params, formulation=f)
        ctrls = {v: _controller(prm) for v in sorted({call[0] for call in record})}
        times[f] = []
        for v, st, tg, own in record:
            t0 = time.perf_counter()
            ctrls[v].control(st, tg, own)
            times[f].append(1e3 * (time.perf_counter() - t0))
        a = np.asarray(times[f])
        print(f"{label:15s} {f:6s} {np.median(a):8.2f} {np.percentile(a, 95):8.2f} "
              f"{np.percentile(a, 99):8.2f} {a.max():8.2f} {a.mean():8.2f}")
    if {"paper", "fast"} <= set(times):
        a, b = np.asarray(times["paper"]), np.asarray(times["fast"])
        print(f"{label:15s} ratio  {np.median(a) / np.median(b):8.1f}x median, "
              f"{np.percentile(a, 99) / np.percentile(b, 99):.1f}x p99, "
              f"{a.mean() / b.mean():.1f}x mean (total time)  (paper / fast)")


def closed_loop(steps: int, params: MPCParams, formulations: list[str]) -> None:
    """Fly the orbit scenario with the first formulation, record every vehicle's
    subsystem per step, then time each formulation on the recorded steps."""
    from nbtrack.control import DistributedMPC, polygonal_norm
    from nbtrack.plant import step as double_integrator_step

    fly = _with(params, formulation=formulations[0])
    mpc = DistributedMPC(fly)
    st = np.array([[3800.0, 5000, 0, 0], [6200, 5000, 0, 0], [5000, 7400, 0, 0]])
    record = []
    coupled, dmin, dmax = 0, np.inf, 0.0
    for t in range(steps):
        tg = _orbit_targets(t)
        record += _subsystem_steps(st, tg, fly)
        u, infos = mpc.step(st, tg)
        coupled += sum(i.n_binaries > 0 for i in infos)
        st = double_integrator_step(st, u, fly.control.sample_time)
        d = [polygonal_norm(st[i, :2] - st[j, :2], fly.control.n_gamma) for i, j in ((0, 1), (0, 2), (1, 2))]
        dmin, dmax = min(dmin, min(d)), max(dmax, max(d))
    print(f"closed loop, orbit scenario, {steps} steps x 3 vehicles, flown with "
          f"{formulations[0]}: polygonal pair distance {dmin:.1f}..{dmax:.1f} m, "
          f"{coupled / (3 * steps):.0%} of vehicle-steps with free binaries; "
          f"ms per step (median p95 p99 max mean)")
    time_recorded("closed loop", record, params, formulations)


def mission_replay(minutes: float, formulations: list[str], seed: int = 1) -> None:
    """Fly the paper scenario's first ``minutes`` with the defaults ("fast"), rebuild every
    controller call from the recorded trajectory, and time each formulation on them."""
    from nbtrack import scenario, sim
    from nbtrack.plume import default_plume

    scn = scenario.paper_scenario().replace(duration=minutes * 60, seed=seed, output={"progress": False})
    fld = default_plume()
    params = sim.loop.mpc_params(scn, fld)
    rec = sim.run(scn, fld, progress=False).record
    record = [call for row in rec.trajectory[:rec.done]
              for call in _subsystem_steps(row[:, :4], row[:, 6:8], params)]
    print(f"paper scenario, first {minutes:g} min ({len(record)} vehicle-steps) flown with the "
          f"defaults, re-solved by each formulation; ms per step (median p95 p99 max mean)")
    time_recorded("mission steps", record, params, formulations)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=20, help="random states per kind")
    ap.add_argument("--formulations", nargs="+", default=["paper", "fast"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-gamma", type=int, default=8)
    ap.add_argument("--warmup", type=int, default=1, metavar="STATES",
                    help="untimed states of every kind solved first by each controller")
    ap.add_argument("--closed-loop", type=int, default=0, metavar="STEPS",
                    help="also time a closed loop of STEPS steps (orbit scenario)")
    ap.add_argument("--mission-minutes", type=float, default=0.0, metavar="MIN",
                    help="also time the formulations on the paper scenario's first MIN minutes of steps")
    args = ap.parse_args(argv)
    # the old controller defaults, as before (faces at d_com, d_col at the steps only)
    base = MPCParams(Control(n_gamma=args.n_gamma, time_limit=10.0, com_polygon="paper",
                             collision_margin="none"))
    if args.mission_minutes > 0:
        mission_replay(args.mission_minutes, args.formulations)
    if args.closed_loop:
        fl = list(reversed(args.formulations)) if len(args.formulations) == 2 else args.formulations
        closed_loop(args.closed_loop, base, fl)
    print(f"3 vehicles, n_gamma = {base.control.n_gamma}, N = {base.control.horizon}, {args.states} states per kind "
          f"after {max(args.warmup, 1)} untimed per kind, HiGHS single-threaded; ms per step (median p95 max)")
    print(f"{'kind':15s} {'form':6s} {'median':>8s} {'p95':>8s} {'max':>8s}  binaries  status")
    for kind in KINDS if args.states > 0 else ():
        rng = np.random.default_rng([args.seed, KINDS.index(kind)])
        states = [random_situation(kind, rng, base) for _ in range(args.states)]
        times: dict[str, list[float]] = {}
        objs: dict[str, list[float]] = {}
        for form in args.formulations:
            ctrl = _controller(_with(base, formulation=form))
            warm = np.random.default_rng(99)  # other states: the lazily made models built
            for kind_w in KINDS * max(args.warmup, 1):
                ctrl.control(*random_situation(kind_w, warm, base))
            times[form], objs[form], nbin, bad = [], [], [], 0
            for st, tg in states:
                t0 = time.perf_counter()
                _, info = ctrl.control(st, tg)
                times[form].append(1e3 * (time.perf_counter() - t0))
                nbin.append(info.n_binaries)
                bad += info.status != "optimal"
            print(f"{kind:15s} {form:6s} {_stats(times[form])}  {np.median(nbin):8.0f}  "
                  f"{'all optimal' if not bad else f'{bad} not optimal'}")
        if {"paper", "fast"} <= set(times):
            a, b = np.asarray(times["paper"]), np.asarray(times["fast"])
            print(f"{kind:15s} ratio  {np.median(a) / np.median(b):8.1f}x median, "
                  f"{np.percentile(a, 95) / np.percentile(b, 95):.1f}x p95, "
                  f"{a.max() / b.max():.1f}x max (paper / fast)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
