"""Checkpoint size and write/load/restore time (docs/robustness.md).

Flies 10 simulated minutes of the paper scenario (fast MILP) and measures one checkpoint; then pads
the same mission to a whole 6.5 h record (23,400 steps, 3 x 4,000 extra samples in every map) and
measures again. Run: ``python benchmarks/bench_checkpoint.py``.
"""

import tempfile
import time
from pathlib import Path

import numpy as np

from nbtrack import scenario, sim
from nbtrack.mapping import Sample
from nbtrack.sim import checkpoint


def bench(m: sim.Mission, label: str, out: Path) -> None:
    t0 = time.perf_counter()
    meta, arrays = checkpoint.capture(m)
    t1 = time.perf_counter()
    size = checkpoint.write(out / checkpoint.FILENAME, meta, arrays)
    t2 = time.perf_counter()
    meta2, state = checkpoint.load(out / checkpoint.FILENAME)
    t3 = time.perf_counter()
    fresh = sim.Mission(m.scenario, m.field)
    t4 = time.perf_counter()
    checkpoint.restore(fresh, meta2, state)
    t5 = time.perf_counter()
    ms = lambda a, b: f"{1e3 * (b - a):.0f} ms"  # noqa: E731
    print(f"{label}: {size / 1e6:.2f} MB; capture {ms(t0, t1)}, save {ms(t1, t2)}, load+check {ms(t2, t3)}, "
          f"restore {ms(t4, t5)} (+ Mission build {ms(t3, t4)})")


def pad_to_whole_mission(m: sim.Mission, steps: int = 23400, per_vehicle: int = 4000) -> None:
    """Fill the record to ``steps`` and give every map ``per_vehicle`` more samples of each vehicle."""
    rng = np.random.default_rng(0)
    rec = m.record
    rec.reserve(steps)
    rec.done = m.k = steps
    rec.samples = [(float(i), i % m.n, 5000.0, 5000.0, 1e-6, 1e-6, 1e-6) for i in range(m.n * per_vehicle)]
    rec.solve_seconds = list(rng.uniform(0, 0.01, m.n * steps))
    for v in range(m.n):
        for i in range(per_vehicle):
            x, y = rng.uniform(1000, 9000, 2)
            s = Sample(((v + 10) << 40) | i, v, float(i), float(x), float(y), -6.0)
            for mp in (veh.map for veh in m.vehicles):
                mp.add(s)


def main() -> None:
    paper = scenario.paper_scenario()
    scn = paper.replace(control={**paper.control.model_dump(), "formulation": "fast"}, output={"progress": False})
    m = sim.Mission(scn, sim.load_field(scn))
    t = time.perf_counter()
    for _ in range(600):
        m.step()
    print(f"600 steps in {time.perf_counter() - t:.1f} s, {len(m.record.samples)} samples")
    with tempfile.TemporaryDirectory() as tmp:
        bench(m, "paper scenario at 10 min", Path(tmp))
        bench(m, "again (field hash cached)", Path(tmp))
        pad_to_whole_mission(m)
        bench(m, "padded to 6.5 h", Path(tmp))


if __name__ == "__main__":
    main()
