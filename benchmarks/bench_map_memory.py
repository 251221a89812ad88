"""Memory and speed of a map over a large area (issue 3: memory grows with samples, not area).

A 100 km x 100 km work area at 10 m (1e8 cells) receives 10,000 samples along a random-walk track
(clustered as in a mission); prints the traced memory (tracemalloc) of the map, the time per
window query and per ``paper`` proposal there, and the per-step sharing cost of a 3- and a 24-vehicle team.

    python benchmarks/bench_map_memory.py [--samples 10000] [--km 100]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from nbtrack.grid import Grid
from nbtrack.mapping import Exchange, Window
from nbtrack.config import Sampling
from nbtrack.sampling import make_sampler, new_map


def track(n: int, km: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` sample points of a random walk (steps <= 90 m) that stays inside the area."""
    steps = rng.uniform(-90.0, 90.0, size=(n, 2))
    xy = np.empty((n, 2))
    p = np.array([km * 500.0, km * 500.0])
    for k in range(n):
        p = np.clip(p + steps[k], 10.0, km * 1000.0 - 10.0)
        xy[k] = p
    return xy


def share_cost(n: int, grid: Grid, params: Sampling, steps: int = 3000) -> float:
    """Mean cost of :meth:`Exchange.share` per step, us, each vehicle sampling every 7 steps."""
    team = [new_map(params, grid, v) for v in range(n)]
    ex = Exchange(team)
    pos = grid.xmin + 1000.0 + np.random.default_rng(1).uniform(0.0, 2000.0, (n, 2))
    spent = 0.0
    for k in range(steps):
        for v, mv in enumerate(team):
            if (k + v) % 7 == 0:
                mv.record(float(k), float(pos[v, 0]), float(pos[v, 1]), -6.0)
        t0 = time.perf_counter()
        ex.share(pos)
        spent += time.perf_counter() - t0
    assert all(m.ids == team[0].ids for m in team)
    return 1e6 * spent / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--km", type=float, default=100.0)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    xy = track(args.samples, args.km, rng)
    params = Sampling()

    tracemalloc.start()
    grid = Grid.from_extent(0.0, args.km * 1000.0, 0.0, args.km * 1000.0, 10.0)
    m = new_map(params, grid, 0)
    for k, (x, y) in enumerate(xy):
        m.record(float(k), float(x), float(y), float(rng.normal(-6.0, 1.0)))
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"area {args.km:g} km x {args.km:g} km at 10 m = {grid.nx * grid.ny:.3g} cells, {len(m)} samples")
    print(f"map memory: {current / 2**20:.2f} MiB held, {peak / 2**20:.2f} MiB peak (tracemalloc)")

    where = xy[-1]
    win = Window.around(grid, *where, params.action_range)
    n_near = len(m.samples_in(win.grown(m.estimator.reach)))
    print(f"samples reaching the last action area: {n_near}")
    paper, rand = make_sampler("paper", params), make_sampler("random", params)
    for label, fn in (("stats(action area)", lambda: m.stats(win)),
                      ("paper proposal", lambda: paper.propose(m, where, 1e-6, rng)),
                      ("random proposal", lambda: rand.propose(m, where, 1e-6, rng))):
        n = 300
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        print(f"{label}: {1e3 * (time.perf_counter() - t0) / n:.3f} ms")

    dense = new_map(params, grid, 1)
    for k, (dx, dy) in enumerate(rng.uniform(-185.0, 185.0, size=(300, 2))):
        dense.record(float(k), float(where[0] + dx), float(where[1] + dy), float(rng.normal(-6.0, 1.0)))
    n = 300
    t0 = time.perf_counter()
    for _ in range(n):
        paper.propose(dense, where, 1e-6, rng)
    print(f"paper proposal with 300 samples reaching the action area: {1e3 * (time.perf_counter() - t0) / n:.3f} ms")
    for n in (3, 24):
        print(f"sharing, {n} vehicles in one component: {share_cost(n, grid, params):.1f} us per step")


if __name__ == "__main__":
    main()
