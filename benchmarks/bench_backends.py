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

The adapters are :func:`nbtrack.control.backend.solve_file` (the optional packages are
imported only there, when asked for). Only the solve call is timed (reading the file is not),
single thread, relative MIP gap ``Control().mip_rel_gap`` for all; the table gives median / p95 / max ms and the ratio of the
medians to HiGHS, and the run fails loudly if a backend's optimum differs from HiGHS's. The
closed-loop controller does not solve these files cold: it keeps persistent models and
(``fast``) its own branch and bound on a warm LP -- ``benchmarks/bench_mpc.py`` times that.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from nbtrack.config import Control
from nbtrack.control import MPCParams, backend
from nbtrack.control.formulation import Models, make_formulation
from nbtrack.control.situations import KINDS, random_situation

NAMES = {"highs": "HiGHS", "scip": "SCIP", "gurobi": "Gurobi"}


def write_steps(kind: str, formulation: str, n: int, seed: int, out: Path) -> list[Path]:
    """MPS files of ``n`` seeded steps of ``kind`` in ``formulation``."""
    # the old controller defaults, as before (faces at d_com, d_col at the steps only)
    params = MPCParams(Control(formulation=formulation, time_limit=60.0, com_polygon="paper",
                               collision_margin="none"))
    form = make_formulation(Models.build(params), 3)
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    paths = []
    for k in range(n):
        st, tg = random_situation(kind, rng, params)
        path = out / f"{kind}-{formulation}-{k}.mps"
        form.write(str(path), st, tg)
        paths.append(path)
    return paths


def available() -> list[str]:
    """The backends whose Python package imports (HiGHS always)."""
    out = backend.available()
    for name in backend.BACKENDS:
        if name not in out:
            print(f"{NAMES[name]}: {backend.MODULES[name]} not installed, skipped")
    return out


def solve(name: str, path: Path, gap: float) -> tuple[float, float]:
    """(solve time in s, objective) of the MPS file ``path`` with backend ``name``."""
    dt, res = backend.solve_file(str(path), name, gap)
    if not res.optimal:
        raise RuntimeError(f"{NAMES[name]} on {path.name}: {res.status}")
    return dt, res.objective


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=20, help="seeded states per kind")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    gap = Control().mip_rel_gap
    backends = available()
    for name in list(backends):  # a licence that refuses the model size drops the backend
        try:
            with tempfile.TemporaryDirectory() as tmp:
                solve(name, write_steps("typical", "paper", 1, args.seed, Path(tmp))[0], gap)
        except Exception as exc:  # noqa: BLE001 -- report and go on without it
            print(f"{NAMES[name]}: unusable here ({type(exc).__name__}: {exc}), skipped")
            backends.remove(name)
    print(f"{args.states} states per kind, 3 vehicles, N = 5, n_gamma = 8; ms per solve "
          "(median / p95 / max), ratio of medians to HiGHS")
    print(f"| step | formulation | {' | '.join(NAMES[b] for b in backends)} |")
    print("|---|---|" + "---|" * len(backends))
    with tempfile.TemporaryDirectory() as tmp:
        for kind in KINDS:
            for formulation in ("paper", "fast"):
                paths = write_steps(kind, formulation, args.states, args.seed, Path(tmp))
                ms, objs = {}, {}
                for name in backends:
                    runs = [solve(name, p, gap) for p in paths]
                    ms[name] = np.array([r[0] for r in runs]) * 1e3
                    objs[name] = np.array([r[1] for r in runs])
                ref = objs["highs"]
                for name, o in objs.items():
                    worst = float(np.max(np.abs(o - ref) / np.maximum(1.0, np.abs(ref))))
                    if worst > 1e-5:
                        raise SystemExit(f"{NAMES[name]} and HiGHS disagree on {kind}/{formulation}: "
                                         f"relative objective gap {worst:.2e}")
                base = np.median(ms["highs"])
                cells = [f"{np.median(a):.2f} / {np.percentile(a, 95):.2f} / {a.max():.2f}"
                         + ("" if name == "highs" else f" ({np.median(a) / base:.2f}×)")
                         for name, a in ms.items()]
                print(f"| {kind} | {formulation} | {' | '.join(cells)} |", flush=True)


if __name__ == "__main__":
    main()
