"""control: the MLD model, its MILP, the solver backend and the distributed MPC (paper Sec. II).

Public entry points for the simulation loop::

    from nbtrack.control import MPCParams, DistributedMPC
    from nbtrack.config import Control
    from nbtrack.plant import step
    mpc = DistributedMPC(MPCParams(Control(), area, comm_range))
    u, info = mpc.control(v, states, targets)      # one vehicle
    inputs, infos = mpc.step(states, targets)      # every vehicle
    states = step(states, inputs, mpc.params.control.sample_time)
"""

from .formulation import Models, SolverState
from .mpc import DistributedMPC, SolveInfo, VehicleController, brake_input, select_subsystem
from .params import MPCParams
from .subsystem import SubsystemModel, build_subsystem_model, paper_counts, polygonal_norm

__all__ = [
    "DistributedMPC", "MPCParams", "Models", "SolveInfo", "SolverState", "SubsystemModel",
    "VehicleController", "brake_input", "build_subsystem_model", "paper_counts", "polygonal_norm",
    "select_subsystem",
]
