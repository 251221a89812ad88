"""Parameters of the distributed model-predictive controller (paper Section IV-C)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import InputError

FORMULATIONS = ("paper", "fast")


@dataclass(frozen=True)
class MPCParams:
    """Controller parameters with the paper's defaults (units in the field comments).

    The work-area bounds (m) bound the predicted positions and give the paper's Big-M
    constants (SPEC decision 8). ``eps`` (m) is the paper's small epsilon of eqs. 6, 10, 12
    and must lie in (0, 1) so eq. 12 works on the integer sum. ``mip_rel_gap`` is the
    relative optimality gap at which HiGHS may stop.
    """

    N: int = 5                      # prediction horizon (steps)
    T_s: float = 1.0                # sampling time (s)
    v_max: float = 10.0             # Euclidean speed limit (m/s)
    a_max: float = 3.0              # Euclidean acceleration limit (m/s^2)
    n_gamma: int = 8                # faces of the polygonal approximations (eq. 3)
    d_com: float = 3000.0           # maximum pairwise distance kept by the MPC (m)
    d_col: float = 20.0             # minimum pairwise distance (m)
    comm_range: float = 4000.0      # physical communication range for subsystems (m)
    q_z: float = 10.0               # weight of the target distances (eq. 13)
    q_delta: float = 6000.0         # weight of each violated condition (eq. 13)
    q_u: float = 0.1                # weight of the control effort (eq. 13)
    n_max: int = 3                  # most vehicles in a subsystem, oneself included
    time_limit_s: float = 1.0       # wall-clock limit of one solve (s)
    formulation: str = "paper"      # "paper" (eqs. 2-13 as printed) or "fast" (exact, pruned)
    xmin: float = 0.0               # work area (m)
    xmax: float = 10000.0
    ymin: float = 0.0
    ymax: float = 10000.0
    eps: float = 0.01               # epsilon of eqs. 6, 10, 12 (m, and count for eq. 12)
    mip_rel_gap: float = 1e-7       # relative MIP gap for HiGHS
    d_com_inner: bool = False       # True: the d_com polygon is inscribed in the circle

    def __post_init__(self) -> None:
        _int_at_least(self, "N", 1)
        _int_at_least(self, "n_gamma", 3)
        _int_at_least(self, "n_max", 1)
        if not isinstance(self.d_com_inner, bool):
            raise InputError("d_com_inner", self.d_com_inner, "true or false")
        for name in ("T_s", "v_max", "a_max", "d_com", "comm_range", "time_limit_s"):
            _positive(self, name)
        for name in ("d_col", "q_z", "q_delta", "q_u", "mip_rel_gap"):
            _non_negative(self, name)
        if not self.d_col < self.d_com:
            raise InputError("d_col", self.d_col, f"< d_com = {self.d_com} m")
        if not 0.0 < self.eps < 1.0:
            raise InputError("eps", self.eps, "0 < eps < 1")
        if self.formulation not in FORMULATIONS:
            raise InputError("formulation", self.formulation, " or ".join(map(repr, FORMULATIONS)))
        if not self.xmax > self.xmin:
            raise InputError("xmax", self.xmax, f"> xmin = {self.xmin} m")
        if not self.ymax > self.ymin:
            raise InputError("ymax", self.ymax, f"> ymin = {self.ymin} m")

    @property
    def d_com_face(self) -> float:
        """Distance (m) of the communication polygon's faces (eqs. 4-6): ``d_com`` as in the
        paper, so the Euclidean distance may reach d_com / cos(pi / n_gamma); with
        ``d_com_inner`` the polygon is inscribed in the d_com circle instead."""
        return self.d_com * math.cos(math.pi / self.n_gamma) if self.d_com_inner else self.d_com

    @property
    def v_face(self) -> float:
        """Distance of the speed polygon's faces from 0 (m/s): inscribed, so |v| <= v_max."""
        return self.v_max * math.cos(math.pi / self.n_gamma)

    @property
    def a_face(self) -> float:
        """Distance of the acceleration polygon's faces from 0 (m/s^2)."""
        return self.a_max * math.cos(math.pi / self.n_gamma)

    @classmethod
    def from_dict(cls, values: dict, source: str | None = None) -> "MPCParams":
        """Build from a mapping of field names; unknown names raise :class:`InputError`."""
        known = {f.name for f in fields(cls)}
        for key in values:
            if key not in known:
                raise InputError(key, values[key], f"one of the MPC parameters {sorted(known)}",
                                 source)
        return cls(**values)


def _value(obj, name):
    return getattr(obj, name)


def _int_at_least(obj, name: str, low: int) -> None:
    v = _value(obj, name)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise InputError(name, v, f"an integer >= {low}")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _positive(obj, name: str) -> None:
    v = _value(obj, name)
    if not _finite(v) or v <= 0:
        raise InputError(name, v, "a finite number > 0")


def _non_negative(obj, name: str) -> None:
    v = _value(obj, name)
    if not _finite(v) or v < 0:
        raise InputError(name, v, "a finite number >= 0")


def between_steps_d_col(d_col: float, v_max: float, a_max: float, T_s: float) -> float:
    """The safety distance (m) to impose at the steps so that no pair comes closer than ``d_col``
    while flying between them.

    The MILP constrains positions at the sample instants only. In one step two vehicles move
    relative to each other by at most ``2 v_max T_s`` along a path that leaves the chord by at most
    ``2 a_max T_s^2 / 8`` (the relative acceleration is at most ``2 a_max``). A chord whose ends are
    at least ``D`` from the other vehicle passes no closer than ``sqrt(D^2 - (v_max T_s)^2)``, so
    ``D = sqrt(d_col^2 + (v_max T_s)^2) + a_max T_s^2 / 4`` keeps ``d_col`` at all times
    (20 m, 10 m/s, 3 m/s^2, 1 s -> 23.1 m).
    """
    return math.hypot(d_col, v_max * T_s) + a_max * T_s**2 / 4.0

