"""SHA-256 of ``samples.csv`` and ``trajectories.csv`` of a few seeded short runs.

A refactoring that must not change behaviour is checked by running this before and after it::

    python benchmarks/run_hashes.py > before.txt     # on the old code
    python benchmarks/run_hashes.py > after.txt      # on the new code
    diff before.txt after.txt

Each line: the run (formulation, strategy, seed, minutes) and the two hashes. ``--minutes``
changes the length of every run (default 10 simulated minutes).
"""

from __future__ import annotations

import argparse
import hashlib
import tempfile
from pathlib import Path

from nbtrack import scenario, sim
from nbtrack.plume import default_plume

#: (formulation, strategy, seed) of the runs; paper and fast formulation, two strategies.
RUNS = (
    ("fast", "track-escort", 1),
    ("fast", "track-escort", 2),
    ("fast", "paper", 1),
    ("fast", "lawnmower", 3),
    ("paper", "track-escort", 1),
    ("paper", "paper", 2),
)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="simulated minutes per run")
    args = ap.parse_args()
    field = default_plume()
    base = scenario.paper_scenario()
    for formulation, strategy, seed in RUNS:
        scn = base.replace(duration=args.minutes * 60, seed=seed,
                           control={**base.control.model_dump(), "formulation": formulation},
                           sampling={**base.sampling.model_dump(), "strategy": strategy},
                           output={"progress": False})
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            sim.run(scn, field, out=out, progress=False)
            print(f"{formulation:5} {strategy:13} seed {seed} {args.minutes:g} min  "
                  f"samples {digest(out / 'samples.csv')}  trajectories {digest(out / 'trajectories.csv')}",
                  flush=True)


if __name__ == "__main__":
    main()
