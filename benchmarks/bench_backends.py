"""The same controller-step MILPs on several solvers (issue 7): where HiGHS stands.

    python benchmarks/bench_backends.py [--states 20] [--seed 0]

For each kind of step (typical, near-collision, connectivity limit; 3 vehicles, n_gamma = 8,
N = 5, :mod:`nbtrack.control.situations`) and each formulation ("paper": eqs. 2-13 as printed;
"fast": the exact reduced MILP of the whole subsystem, binaries fixed by reachability and
tight Big-M, as ``nbtrack milp-export`` writes it) it writes each seeded state's MILP to MPS
once, then solves that same file with every backend installed, in this one process:

- HiGHS (highspy, the project's solver): ``readModel`` then ``run``;
- SCIP (PySCIPOpt, ``pip install -e '.[scip]'``): ``readProblem`` then ``optimize``;
- Gurobi (gurobipy, where its size-limited licence allows): ``read`` then ``optimize``.

Only the solve call is timed (reading the file is not), single thread, relative MIP gap
``MPCParams().mip_rel_gap`` for all; the table gives median / p95 / max ms and the ratio of the
medians to HiGHS, and the run fails loudly if a backend's optimum differs from HiGHS's. The
closed-loop controller does not solve these files cold: it keeps persistent models and
(``fast``) its own branch and bound on a warm LP -- ``benchmarks/bench_mpc.py`` times that.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from nbtrack.control import MPCParams
from nbtrack.control.formulation import make_formulation
from nbtrack.control.situations import KINDS, random_situation
from nbtrack.control.tracking import build_tracking_model


def write_steps(kind: str, formulation: str, n: int, seed: int, out: Path) -> list[Path]:
    """MPS files of ``n`` seeded steps of ``kind`` in ``formulation``."""
    params = MPCParams(formulation=formulation, time_limit_s=60.0)
    form = make_formulation(build_tracking_model(3, params), params)
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    paths = []
    for k in range(n):
        st, tg = random_situation(kind, rng, params)
        path = out / f"{kind}-{formulation}-{k}.mps"
        form.write(str(path), st, tg)
        paths.append(path)
    return paths


def highs_solve(path: Path, gap: float) -> tuple[float, float]:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)
    h.setOptionValue("mip_rel_gap", gap)
    h.readModel(str(path))
    t0 = time.perf_counter()
    h.run()
    dt = time.perf_counter() - t0
    return dt, float(h.getInfo().objective_function_value)


def scip_solve(path: Path, gap: float) -> tuple[float, float]:
    import pyscipopt

    m = pyscipopt.Model()
    m.hideOutput()
    m.setParam("limits/gap", gap)
    m.setParam("parallel/maxnthreads", 1)
    m.readProblem(str(path))
    t0 = time.perf_counter()
    m.optimize()
    dt = time.perf_counter() - t0
    if m.getStatus() not in ("optimal", "gaplimit"):  # gaplimit: optimal within limits/gap
        raise RuntimeError(f"SCIP on {path.name}: {m.getStatus()}")
    return dt, float(m.getObjVal())


def gurobi_solve(path: Path, gap: float) -> tuple[float, float]:
    import gurobipy

    env = gurobipy.Env(params={"OutputFlag": 0})
    m = gurobipy.read(str(path), env)
    m.Params.MIPGap, m.Params.Threads = gap, 1
    t0 = time.perf_counter()
    m.optimize()
    dt = time.perf_counter() - t0
    if m.Status != gurobipy.GRB.OPTIMAL:
        raise RuntimeError(f"Gurobi on {path.name}: status {m.Status}")
    return dt, float(m.ObjVal)


BACKENDS = {"HiGHS": highs_solve, "SCIP": scip_solve, "Gurobi": gurobi_solve}


def available() -> dict:
    """The backends whose Python package imports (HiGHS always)."""
    out = {}
    for name, fn in BACKENDS.items():
        module = {"HiGHS": "highspy", "SCIP": "pyscipopt", "Gurobi": "gurobipy"}[name]
        try:
            __import__(module)
        except ImportError:
            print(f"{name}: {module} not installed, skipped")
            continue
        out[name] = fn
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=20, help="seeded states per kind")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    gap = MPCParams().mip_rel_gap
    backends = available()
    for name in list(backends):  # a licence that refuses the model size drops the backend
        try:
            with tempfile.TemporaryDirectory() as tmp:
                backends[name](write_steps("typical", "paper", 1, args.seed, Path(tmp))[0], gap)
        except Exception as exc:  # noqa: BLE001 -- report and go on without it
            print(f"{name}: unusable here ({type(exc).__name__}: {exc}), skipped")
            del backends[name]
    print(f"{args.states} states per kind, 3 vehicles, N = 5, n_gamma = 8; ms per solve "
          "(median / p95 / max), ratio of medians to HiGHS")
    print(f"| step | formulation | {' | '.join(backends)} |")
    print("|---|---|" + "---|" * len(backends))
    with tempfile.TemporaryDirectory() as tmp:
        for kind in KINDS:
            for formulation in ("paper", "fast"):
                paths = write_steps(kind, formulation, args.states, args.seed, Path(tmp))
                ms, objs = {}, {}
                for name, fn in backends.items():
                    runs = [fn(p, gap) for p in paths]
                    ms[name] = np.array([r[0] for r in runs]) * 1e3
                    objs[name] = np.array([r[1] for r in runs])
                ref = objs["HiGHS"]
                for name, o in objs.items():
                    worst = float(np.max(np.abs(o - ref) / np.maximum(1.0, np.abs(ref))))
                    if worst > 1e-5:
                        raise SystemExit(f"{name} and HiGHS disagree on {kind}/{formulation}: "
                                         f"relative objective gap {worst:.2e}")
                base = np.median(ms["HiGHS"])
                cells = [f"{np.median(a):.2f} / {np.percentile(a, 95):.2f} / {a.max():.2f}"
                         + ("" if name == "HiGHS" else f" ({np.median(a) / base:.2f}×)")
                         for name, a in ms.items()]
                print(f"| {kind} | {formulation} | {' | '.join(cells)} |", flush=True)


if __name__ == "__main__":
    main()
