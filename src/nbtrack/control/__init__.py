"""control: the MLD model, its MILP, the HiGHS backend and the distributed MPC (paper Sec. II).

Public entry points for the simulation loop::

    from nbtrack.control import MPCParams, DistributedMPC, double_integrator_step
    mpc = DistributedMPC(MPCParams())
    u, info = mpc.control(v, states, targets)      # one vehicle
    inputs, infos = mpc.step(states, targets)      # every vehicle
"""

from .mpc import (DistributedMPC, SolveInfo, VehicleController, brake_input,
                  double_integrator_step, select_subsystem)
from .params import MPCParams
from .tracking import TrackingModel, build_tracking_model, paper_counts, polygonal_norm

__all__ = [
    "DistributedMPC", "MPCParams", "SolveInfo", "TrackingModel", "VehicleController",
    "brake_input", "build_tracking_model", "double_integrator_step", "paper_counts",
    "polygonal_norm", "select_subsystem",
]
