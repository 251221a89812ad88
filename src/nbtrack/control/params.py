"""The controller's parameters: the scenario's :class:`~nbtrack.config.Control` section, the work
area (the Big-M bounds of SPEC decision 8) and the physical communication range (SPEC decision 5).

Every control value has its one name, default and validation in :mod:`nbtrack.config`; this
module only composes them. The control code reads the section's own names
(``p.control.horizon``, ``p.control.sample_time``, ``p.control.d_col_at_steps`` ...) and the
area's (``p.area.xmin`` ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pydantic import ValidationError

from ..config import Control
from ..errors import InputError
from ..grid import Bounds


@dataclass(frozen=True)
class MPCParams:
    """``control``: the MPC section (defaults: the scenario's); ``area``: the work area, m;
    ``comm_range``: the physical communication range that bounds a subsystem, m."""

    control: Control = field(default_factory=Control)
    area: Bounds = field(default_factory=Bounds)
    comm_range: float = 4000.0

    def __post_init__(self) -> None:
        if not isinstance(self.control, Control):
            raise InputError("control", type(self.control).__name__, "an nbtrack.config.Control section")
        if not isinstance(self.area, Bounds):
            raise InputError("area", type(self.area).__name__, "an nbtrack.grid.Bounds")
        r = self.comm_range
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
            raise InputError("comm_range", r, "a finite range > 0 m")
        if self.control.d_com > r:
            raise InputError("control.d_com", self.control.d_com, f"<= comm_range = {r} m")

    @classmethod
    def from_overrides(cls, values: dict, area: Bounds | None = None,
                       source: str | None = None) -> "MPCParams":
        """From a mapping of :class:`~nbtrack.config.Control` field names plus an optional
        ``comm_range`` (``nbtrack milp-export``'s STATE.json); problems raise :class:`InputError`
        naming the field."""
        values = dict(values)
        comm = values.pop("comm_range", 4000.0)
        try:
            control = Control(**values)
        except ValidationError as exc:
            first = exc.errors()[0]
            own = first.get("ctx", {}).get("error")
            if isinstance(own, InputError):
                raise InputError(own.field, own.value, own.allowed, source) from None
            name = ".".join(str(p) for p in first["loc"]) or "control"
            allowed = first["msg"].removeprefix("Value error, ")
            if first["type"] == "extra_forbidden":
                allowed = f"comm_range or one of the control fields {sorted(Control.model_fields)}"
            raise InputError(name, first.get("input"), allowed, source) from None
        try:
            return cls(control, Bounds() if area is None else area, comm)
        except InputError as exc:
            raise InputError(exc.field, exc.value, exc.allowed, source) from None
