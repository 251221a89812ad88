"""nbtrack: cooperative N-boundary tracking of airborne plumes by a team of UAVs.

Implements Euler et al., "Cooperative N-Boundary Tracking in Large Scale Environments":
a two-stage adaptive sampler on a shared probabilistic grid map, coupled to a distributed
model-predictive controller whose Mixed Logical Dynamical (MLD) model is solved as a MILP
(HiGHS) every time step.

Parts (each importable alone; only :mod:`nbtrack.sim` knows them all):

- :mod:`nbtrack.plume` -- concentration fields, the embedded Gaussian plume, NetCDF/GeoTIFF I/O
- :mod:`nbtrack.mapping` -- the per-vehicle probabilistic map and sample sharing
- :mod:`nbtrack.sampling` -- sampling strategies (the paper's two-stage sampler and others)
- :mod:`nbtrack.control` -- MLD model, CFTOC -> MILP, the tracking model, HiGHS, distributed MPC
- :mod:`nbtrack.scenario` -- validated TOML scenarios with the paper's defaults
- :mod:`nbtrack.sim` -- the closed-loop simulation and its recorder
- :mod:`nbtrack.metrics`, :mod:`nbtrack.plots`, :mod:`nbtrack.cli`
"""

from .version import __version__  # noqa: F401


def __getattr__(name):
    """``nbtrack.run`` and ``nbtrack.Result`` without importing the whole package up front."""
    if name in ("run", "Result"):
        from . import sim

        return getattr(sim, name)
    raise AttributeError(f"module 'nbtrack' has no attribute {name!r}")
