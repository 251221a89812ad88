"""The controller's floor on a mission's own controller calls (issue 19), in one process.

    python benchmarks/bench_floor.py --hours 1          # fly 1 h of the paper scenario, then replay
    python benchmarks/bench_floor.py --hours 6.5 --levers
    python benchmarks/bench_floor.py --hours 1 --baseline /work/wt-base   # side by side with a checkout

1. Flies the default scenario for ``--hours`` and records the inputs of every controller call
   (vehicle, all states, all targets: what :meth:`DistributedMPC.control` gets), with the loop's
   wall time and the controller's time (the sum of the mission's ``solve_time_s``).
2. Replays the calls in order through a fresh :class:`DistributedMPC` with the mission's cold-start
   schedule (the controller as it is; each call's path, "alone" or coupled, is read from it).
3. The floor: each "alone" call solved the cheapest exact way -- the vehicle's persistent
   one-vehicle LP (the same model as the controller's), only the initial-state bounds changed
   and HiGHS re-run from the previous basis, nothing read back; each coupled call costs what
   the controller's replay took (the coupled steps as today). Cold starts are left out of the
   floor (it is always hot).

Prints the replayed controller time, the floor, their ratio, and the mission loop time over the
floor (all from this one process), split by path. ``--levers`` adds, on the alone calls, the
cost of each part of an alone solve (bare re-run, + reading the status and solution back, the
controller's whole alone path) so each lever can be judged by what it can save at most, and the
condensed formulation (:class:`~nbtrack.control.condensed.CondensedLP`) against the controller's
uncondensed LP on the same calls, HiGHS option sets, and DAQP (a dual active-set solver for
embedded MPC, ``pip install -e '.[daqp]'``; skipped when it is not installed) on the same
one-vehicle LP, warm-started from its previous working set, with its defaults and with tighter
tolerances: time per whole solve against the controller's :class:`HighsSolver`, plans that differ
once quantised, the objective's difference and DAQP's largest bound violation.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np

from nbtrack import scenario, sim
from nbtrack.control import mpc as mpc_mod
from nbtrack.control.condensed import CondensedLP
from nbtrack.control.highs import HighsModel, HighsSolver
from nbtrack.plume import default_plume


#: The bare re-runs' HiGHS time limit (s): none. HiGHS compares its limit with the run time summed
#: over all runs of an instance (:func:`nbtrack.control.highs.run_within`), so a bare ``run()`` under
#: the controller's 1 s would stop at once with "time limit" after ~1 s of runs of one vehicle's
#: model (a few thousand alone calls); the levers and the floor count such runs as not optimal.
NO_LIMIT = float("inf")


def record_mission(hours: float) -> tuple[dict, list[tuple[int, np.ndarray, np.ndarray]], int]:
    """Fly the default scenario; return its metrics, every controller call and cold-start period."""
    calls: list[tuple[int, np.ndarray, np.ndarray]] = []
    original = mpc_mod.DistributedMPC.control

    def recording(self, v, states, targets):
        calls.append((int(v), np.array(states, dtype=float), np.array(targets, dtype=float)))
        return original(self, v, states, targets)

    scn = scenario.paper_scenario()
    scn = scn.replace(duration=hours * 3600, output={"progress": False})
    mpc_mod.DistributedMPC.control = recording
    try:
        res = sim.run(scn, default_plume(), progress=False)
    finally:
        mpc_mod.DistributedMPC.control = original
    m = dict(res.metrics)
    m["controller_s"] = float(np.sum(res.record.solve_seconds))
    return m, calls, int(scn.control.cold_start_steps)


def replay(calls, params, n_vehicles: int, cold_steps: int) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The controller on the recorded calls: time per call (s), the part of it in HiGHS runs
    (s; every persistent model's ``run``), and its path."""
    ctl = mpc_mod.DistributedMPC(params)
    times, in_runs, paths = np.zeros(len(calls)), np.zeros(len(calls)), []
    spent = [0.0]
    original = HighsModel.run

    def timed_run(self, time_limit_s):
        t0 = time.perf_counter()
        original(self, time_limit_s)
        spent[0] += time.perf_counter() - t0

    HighsModel.run = timed_run
    try:
        for i, (v, st, tg) in enumerate(calls):
            if i % n_vehicles == 0 and i and (i // n_vehicles) % cold_steps == 0:
                ctl.cold_start()
            spent[0] = 0.0
            t0 = time.perf_counter()
            _, info = ctl.control(v, st, tg)
            times[i] = time.perf_counter() - t0
            in_runs[i] = spent[0]
            form = ctl.controller(v)._forms[info.subsystem_size]
            paths.append(getattr(form, "last_path", "alone" if info.subsystem_size == 1 else "?"))
    finally:
        HighsModel.run = original
    return times, in_runs, paths


def alone_levers(calls, alone: np.ndarray, params) -> dict[str, np.ndarray]:
    """Per alone call, the time (s) of: the bare re-run (the floor), + status and objective,
    + the solution read back; each on the vehicle's own persistent one-vehicle LP."""
    models = mpc_mod.Models.build(params, sizes=(1,), fast=False)
    milp, p = models.model(1).milp, params.control
    x0c = np.ascontiguousarray(milp.x_cols[0], dtype=np.int32)
    out = {k: np.zeros(int(alone.sum())) for k in ("bare re-run", "+ status, objective", "+ solution")}
    for name in out:
        lps: dict[int, HighsModel] = {}
        j = 0
        for (v, st, tg), is_alone in zip(calls, alone):
            if not is_alone:
                continue
            lp = lps.setdefault(v, HighsModel(milp, time_limit_s=NO_LIMIT, mip_rel_gap=p.mip_rel_gap))
            x0 = np.concatenate([st[v], tg[v]])
            h = lp._h
            t0 = time.perf_counter()
            h.changeColsBounds(len(x0c), x0c, x0, x0)
            h.run()
            if name != "bare re-run":
                h.getModelStatus()
                h.getInfo()
            if name == "+ solution":
                np.array(h.getSolution().col_value)
            out[name][j] = time.perf_counter() - t0
            j += 1
            if lp.status() != "optimal":
                raise RuntimeError(f"{name}: an alone LP re-run ended {lp.status()}")
    return out


def condensed_lever(calls, alone: np.ndarray, params) -> tuple[np.ndarray, np.ndarray, int]:
    """Per alone call, the time (s) of a whole solve (bounds, run, status, solution) on the
    vehicle's persistent LP, uncondensed (:class:`HighsSolver`, as the controller) and condensed
    (:class:`CondensedLP`); and how many first-input plans differ once quantised."""
    models = mpc_mod.Models.build(params, sizes=(1,), fast=False)
    mod, p = models.model(1), params.control
    times, plans = {}, {}
    for name, make in (("uncondensed", HighsSolver), ("condensed", CondensedLP)):
        lps, t, us = {}, [], []
        for (v, st, tg), is_alone in zip(calls, alone):
            if not is_alone:
                continue
            lp = lps.setdefault(v, make(mod.milp, p.time_limit, p.mip_rel_gap))
            x0 = mod.initial_state(st[v][None], tg[v][None])
            t0 = time.perf_counter()
            res = lp.solve(x0)
            t.append(time.perf_counter() - t0)
            us.append(mpc_mod.quantise(res.x[mod.milp.u_cols[:, :2]]))
        times[name], plans[name] = np.array(t), us
    differ = sum(not np.array_equal(a, b) for a, b in zip(plans["uncondensed"], plans["condensed"]))
    return times["uncondensed"], times["condensed"], differ


#: HiGHS option sets tried on the alone LP (``--levers``): none may change a plan
OPTION_LEVERS = {"presolve off": {"presolve": "off"}, "no scaling": {"simplex_scale_strategy": 0},
                 "no cost perturbation": {"dual_simplex_cost_perturbation_multiplier": 0.0},
                 "devex pricing": {"simplex_dual_edge_weight_strategy": 1},
                 "Dantzig pricing": {"simplex_dual_edge_weight_strategy": 0},
                 "steepest edge always": {"simplex_dual_edge_weight_strategy": 2},
                 "primal simplex": {"simplex_strategy": 4}}


def option_levers(calls, alone: np.ndarray, params) -> dict[str, tuple[np.ndarray, int]]:
    """Per HiGHS option set (and the defaults), the bare hot re-run time (s) of every alone call and
    how many first-input plans differ from the defaults' once quantised."""
    models = mpc_mod.Models.build(params, sizes=(1,), fast=False)
    mod, p = models.model(1), params.control
    x0c = np.ascontiguousarray(mod.milp.x_cols[0], dtype=np.int32)
    u0 = mod.milp.u_cols[:, :2]
    out, ref = {}, None
    for name, opts in {"defaults": {}, **OPTION_LEVERS}.items():
        lps, t, us = {}, [], []
        for (v, st, tg), is_alone in zip(calls, alone):
            if not is_alone:
                continue
            if v not in lps:
                lps[v] = HighsModel(mod.milp, time_limit_s=NO_LIMIT, mip_rel_gap=p.mip_rel_gap)
                for key, value in opts.items():
                    lps[v]._h.setOptionValue(key, value)
            h = lps[v]._h
            x0 = np.concatenate([st[v], tg[v]])
            t0 = time.perf_counter()
            h.changeColsBounds(len(x0c), x0c, x0, x0)
            h.run()
            t.append(time.perf_counter() - t0)
            if lps[v].status() != "optimal":
                raise RuntimeError(f"{name}: an alone LP re-run ended {lps[v].status()}")
            us.append(mpc_mod.quantise(np.array(h.getSolution().col_value)[u0]))
        ref = us if ref is None else ref
        out[name] = (np.array(t), sum(not np.array_equal(a, b) for a, b in zip(ref, us)))
    return out


#: DAQP settings tried on the alone LP (``--levers``): its defaults, and tolerances tightened towards
#: HiGHS's vertex (the tightest of a few tried on 474 calls that kept most solves successful)
DAQP_LEVERS = {"DAQP defaults": {}, "DAQP tight": {"primal_tol": 1e-9, "eps_prox": 1e-6, "eta_prox": 1e-12}}


def _daqp_lp(milp, x0: np.ndarray, settings: dict):
    """DAQP's model of the one-vehicle LP ``milp`` with the initial state ``x0`` (H = 0: an LP,
    DAQP's proximal regularisation; the first n bounds are the columns', then the rows'; equality
    rows and the fixed x^0 columns as equality constraints), and its bounds (lower, upper)."""
    import daqp

    n, inf = milp.n_cols, 1e30  # DAQP's infinity
    lower = np.clip(np.concatenate([milp.col_lb, milp.row_lb]), -inf, inf)
    upper = np.clip(np.concatenate([milp.col_ub, milp.row_ub]), -inf, inf)
    sense = np.zeros(n + milp.n_rows, dtype=np.int32)
    sense[n:][milp.row_lb == milp.row_ub] = 5  # equality
    sense[milp.x_cols[0]] = 5
    lower[milp.x_cols[0]] = upper[milp.x_cols[0]] = x0
    model = daqp.Model()
    model.setup(np.zeros((n, n)), np.ascontiguousarray(milp.c, dtype=float), milp.A.toarray(), upper, lower, sense)
    if settings:
        model.settings = {**model.settings, **settings}
    return model, lower, upper


def daqp_lever(calls, alone: np.ndarray, params, settings: dict) -> dict:
    """Per alone call, a whole solve (bounds, solve, solution) of the vehicle's persistent one-vehicle
    LP by HiGHS (:class:`HighsSolver`, as the controller) and by DAQP warm-started from its previous
    working set (``settings`` over its defaults), alternating which goes first; the plans that
    differ once quantised, DAQP's objective minus HiGHS's, its largest bound violation and its
    failed solves."""
    models = mpc_mod.Models.build(params, sizes=(1,), fast=False)
    mod, p = models.model(1), params.control
    milp, u0, x0c = mod.milp, mod.milp.u_cols[:, :2], mod.milp.x_cols[0]
    highs, dq, out = {}, {}, {"highs": [], "daqp": [], "differ": 0, "dobj": [], "violation": [], "failed": 0}
    for i, ((v, st, tg), is_alone) in enumerate(zip(calls, alone)):
        if not is_alone:
            continue
        x0 = mod.initial_state(st[v][None], tg[v][None])
        if v not in dq:
            dq[v] = _daqp_lp(milp, x0, settings)
            highs[v] = HighsSolver(milp, p.time_limit, p.mip_rel_gap)
        model, lower, upper = dq[v]
        lower[x0c] = upper[x0c] = x0
        solves = {}
        for name in ("highs", "daqp") if i % 2 else ("daqp", "highs"):
            t0 = time.perf_counter()
            if name == "highs":
                res = highs[v].solve(x0)
                solves[name] = res.x if res.has_solution else None, res.objective
            else:
                model.update(bupper=upper, blower=lower)
                x, _, flag, _ = model.solve()
                solves[name] = (np.array(x) if flag >= 1 else None), None
            out[name].append(time.perf_counter() - t0)
        (xh, obj), (xd, _) = solves["highs"], solves["daqp"]
        if xd is None or xh is None:
            out["failed"] += 1
            continue
        out["differ"] += not np.array_equal(mpc_mod.quantise(xh[u0]), mpc_mod.quantise(xd[u0]))
        out["dobj"].append(float(milp.c @ xd + milp.offset) - obj)
        ax = milp.A @ xd
        out["violation"].append(max(np.max(lower - np.concatenate([xd, ax]), initial=0.0),
                                    np.max(np.concatenate([xd, ax]) - upper, initial=0.0)))
    return {k: np.array(v) if isinstance(v, list) else v for k, v in out.items()}


def floor_of(calls, alone: np.ndarray, coupled_times: np.ndarray, params) -> np.ndarray:
    """Per call the floor (s): bare hot re-run for alone calls, the controller's time for coupled."""
    models = mpc_mod.Models.build(params, sizes=(1,), fast=False)
    milp, p = models.model(1).milp, params.control
    x0c = np.ascontiguousarray(milp.x_cols[0], dtype=np.int32)
    lps: dict[int, HighsModel] = {}
    out = np.where(alone, 0.0, coupled_times)
    for i, (v, st, tg) in enumerate(calls):
        if not alone[i]:
            continue
        lp = lps.setdefault(v, HighsModel(milp, time_limit_s=NO_LIMIT, mip_rel_gap=p.mip_rel_gap))
        x0 = np.concatenate([st[v], tg[v]])
        t0 = time.perf_counter()
        lp._h.changeColsBounds(len(x0c), x0c, x0, x0)
        lp._h.run()
        out[i] = time.perf_counter() - t0
        if lp.status() != "optimal":
            raise RuntimeError(f"the floor's re-run of call {i} ended {lp.status()}")
    return out


def load_baseline(checkout: Path):
    """Another checkout's package, imported beside this one as ``nbtrack_baseline`` (the package
    imports itself relatively only, so both live in one process)."""
    src = checkout / "src" / "nbtrack"
    spec = importlib.util.spec_from_file_location("nbtrack_baseline", src / "__init__.py",
                                                  submodule_search_locations=[str(src)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["nbtrack_baseline"] = module
    spec.loader.exec_module(module)
    return module


def side_by_side(calls, checkout: Path, n_vehicles: int, cold_steps: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The recorded calls through the baseline's controller and this one's, alternating call by
    call (which goes first alternates too), so both see the same machine load. Returns the time per
    call (s) of each and the number of calls whose inputs differ."""
    base = load_baseline(checkout)
    bsc = importlib.import_module("nbtrack_baseline.scenario")
    bloop = importlib.import_module("nbtrack_baseline.sim.loop")
    bmpc = importlib.import_module("nbtrack_baseline.control.mpc")
    bplume = importlib.import_module("nbtrack_baseline.plume")
    del base
    scn = scenario.paper_scenario()
    ctls = {"baseline": bmpc.DistributedMPC(bloop.mpc_params(bsc.paper_scenario(), bplume.default_plume())),
            "this": mpc_mod.DistributedMPC(sim.loop.mpc_params(scn, default_plume()))}
    times = {k: np.zeros(len(calls)) for k in ctls}
    differ = 0
    for i, (v, st, tg) in enumerate(calls):
        if i % n_vehicles == 0 and i and (i // n_vehicles) % cold_steps == 0:
            for c in ctls.values():
                c.cold_start()
        order = ("baseline", "this") if i % 2 else ("this", "baseline")
        u = {}
        for name in order:
            t0 = time.perf_counter()
            u[name], _ = ctls[name].control(v, st, tg)
            times[name][i] = time.perf_counter() - t0
        differ += not np.array_equal(u["baseline"], u["this"])
    return times["baseline"], times["this"], differ


def ms(a: np.ndarray) -> str:
    if len(a) == 0:
        return "-"
    return (f"{a.sum():7.2f} s in all, median {np.median(a) * 1e3:.3f} ms, p99 {np.percentile(a, 99) * 1e3:.3f} ms"
            f" ({len(a)} calls)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="simulated hours of the paper scenario")
    ap.add_argument("--levers", action="store_true", help="also time the parts of an alone solve")
    ap.add_argument("--baseline", type=Path, help="another nbtrack checkout: replay the calls through its "
                    "controller and this one's, alternating call by call, in this process")
    args = ap.parse_args()
    print(f"load before {os.getloadavg()[0]:.2f}")
    m, calls, cold = record_mission(args.hours)
    scn = scenario.paper_scenario()
    params = sim.loop.mpc_params(scn, default_plume())
    n = len(scn.vehicles)
    times, in_runs, paths = replay(calls, params, n, cold)
    alone = np.array([p == "alone" for p in paths])
    floor = floor_of(calls, alone, times, params)
    print(f"paper scenario {args.hours:g} h: {len(calls)} controller calls, {alone.sum()} alone, "
          f"{(~alone).sum()} coupled")
    print(f"  mission: loop {m['wall_s']:.2f} s, controller {m['controller_s']:.2f} s (its solve_time_s)")
    print(f"  replay, controller: {ms(times)}")
    print(f"      alone:   {ms(times[alone])}")
    print(f"      coupled: {ms(times[~alone])}")
    print(f"    of which in HiGHS runs: alone {in_runs[alone].sum():.2f} s, coupled {in_runs[~alone].sum():.2f} s"
          f" (the rest is Python: alone {times[alone].sum() - in_runs[alone].sum():.2f} s, coupled "
          f"{times[~alone].sum() - in_runs[~alone].sum():.2f} s)")
    print(f"  floor:              {ms(floor)}")
    print(f"      alone (bare hot re-run): {ms(floor[alone])}")
    print(f"  controller replay / floor {times.sum() / floor.sum():.2f}; "
          f"mission loop / floor {m['wall_s'] / floor.sum():.2f}; alone controller / alone floor "
          f"{times[alone].sum() / max(floor[alone].sum(), 1e-12):.2f}")
    if args.levers:
        lev = alone_levers(calls, alone, params)
        print("  alone calls, parts (same calls, same process):")
        for name, t in lev.items():
            print(f"    {name:22}: {ms(t)}")
        print(f"    {'controller alone path':22}: {ms(times[alone])}")
        unc, con, differ = condensed_lever(calls, alone, params)
        print("  alone calls, condensed formulation (states eliminated; same calls, same process):")
        print(f"    {'uncondensed LP solve':22}: {ms(unc)}")
        print(f"    {'condensed LP solve':22}: {ms(con)}")
        print(f"    first-input plans that differ once quantised: {differ} of {len(unc)}")
        print("  alone calls, HiGHS options (bare hot re-run; plans differing from the defaults'):")
        for name, (t, changed) in option_levers(calls, alone, params).items():
            print(f"    {name:22}: {ms(t)}; {changed} plans differ")
        if importlib.util.find_spec("daqp") is None:
            print("  DAQP: not installed (pip install -e '.[daqp]'), skipped")
        for name, settings in DAQP_LEVERS.items() if importlib.util.find_spec("daqp") else ():
            r = daqp_lever(calls, alone, params, settings)
            solved = len(r["dobj"])
            print(f"  alone calls, {name} {settings or ''} (whole solves, alternating with HiGHS, same process):")
            print(f"    {'HiGHS (controller LP)':22}: {ms(r['highs'])}")
            print(f"    {'DAQP':22}: {ms(r['daqp'])}; ratio of medians {np.median(r['daqp']) / np.median(r['highs']):.3f}")
            print(f"    plans that differ once quantised: {r['differ']} of {solved} solved ({r['failed']} DAQP failures); "
                  f"objective DAQP - HiGHS: min {r['dobj'].min():.2e}, median |.| {np.median(np.abs(r['dobj'])):.2e}, "
                  f"max {r['dobj'].max():.2e}; largest bound violation {r['violation'].max():.2e}")
    if args.baseline:
        tb, tt, differ = side_by_side(calls, args.baseline, n, cold)
        print(f"  side by side with {args.baseline} (alternating call by call, this process):")
        print(f"    baseline: {ms(tb)}")
        print(f"    this:     {ms(tt)}")
        print(f"    ratio this / baseline: total {tt.sum() / tb.sum():.3f}, median {np.median(tt) / np.median(tb):.3f};"
              f" alone calls {tt[alone].sum() / tb[alone].sum():.3f}, coupled {tt[~alone].sum() / tb[~alone].sum():.3f};"
              f" calls whose input differs: {differ}")
    print(f"load after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
