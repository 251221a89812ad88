"""Validated scenarios (TOML) with the paper's defaults (Section IV).

A scenario is everything a run depends on besides the plume field: the team, the levels,
the sampler, the controller, the seed and the duration. A run is a function of its
scenario (and field): same scenario, same results.

>>> s = paper_scenario()
>>> s.duration, len(s.vehicles)
(23400.0, 3)

Loading a file validates every field; a wrong key, type or range raises
:class:`~nbtrack.errors.InputError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import tomli_w
from scipy.spatial import cKDTree
from pydantic import Field, ValidationError, field_validator, model_validator

from .config import (Control, Faults, Outage, Output, PlumeOptions, Puff, Sampling, Section,  # noqa: F401
                     SourcePoint, VehicleLoss, WindPoint, as_tuples)
from .errors import InputError
from .files import MAX_FILE_BYTES, read_text  # noqa: F401 (read_text is used by the other readers too)
from .plume.family import parse_source as family_seed

#: Limits of a scenario (docs/robustness.md): checked before anything costly.
MAX_VEHICLES = 1000
MAX_DURATION_S = 7 * 24 * 3600.0


def _known_strategy(name: str | None) -> str | None:
    """``name`` if it is a registered sampling strategy (or None), else an error naming the choices."""
    from .sampling import SAMPLERS

    if name is not None and name not in SAMPLERS:
        raise ValueError(f"one of {sorted(SAMPLERS)}")
    return name


class Vehicle(Section):
    """One UAV: where it starts and which level it tracks."""

    start: tuple[float, float] = Field(description="start position (x, y), m")
    level: float = Field(gt=0, description="assigned concentration level l_c, kg/m^3")
    strategy: str | None = Field(default=None, description="sampling strategy; None: the scenario's")

    _strategy = field_validator("strategy")(_known_strategy)


class Scenario(Section):
    """A whole mission."""

    name: str = Field(default="paper", pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$",
                      description="run name (used in folder names): letters, digits, '.', '_', '-'")
    seed: int = Field(default=1, ge=0, description="seed of every random choice")
    duration: float = Field(default=6.5 * 3600, gt=0, le=MAX_DURATION_S, description="T_sim, s (at most 7 days)")
    plume: str = Field(default="default", min_length=1, max_length=4096,
                       description='"default" (the steady Gaussian plume), "puff" (the Gaussian puff model '
                       'of section [puff], changing in time), "family:SEED" (nbtrack.plume.family) or a '
                       'NetCDF/GeoTIFF/table file')
    plume_options: PlumeOptions = PlumeOptions()
    puff: Puff | None = Field(default=None, description='the puff model of plume = "puff" (default: Puff())')
    comm_range: float = Field(default=4000.0, gt=0, description="physical communication range, m")
    vehicles: tuple[Vehicle, ...] = Field(min_length=1, max_length=MAX_VEHICLES)
    sampling: Sampling = Sampling()
    control: Control = Control()
    output: Output = Output()
    faults: Faults = Faults()

    @model_validator(mode="after")
    def _consistent(self) -> "Scenario":
        if self.control.d_com > self.comm_range:
            raise InputError("control.d_com", self.control.d_com, f"<= comm_range = {self.comm_range} m")
        if self.puff is not None and self.plume != "puff":
            raise InputError("puff", "a [puff] section", f'plume = "puff" (plume is {self.plume!r}, which '
                             "does not use it)")
        if self.duration < self.control.sample_time:
            raise InputError("duration", self.duration, f">= control.sample_time = {self.control.sample_time} s")
        if self.output.metrics_interval < self.control.sample_time:
            raise InputError("output.metrics_interval", self.output.metrics_interval,
                             f">= control.sample_time = {self.control.sample_time} s")
        try:
            _known_strategy(self.sampling.strategy)
        except ValueError as exc:
            raise InputError("sampling.strategy", self.sampling.strategy, str(exc)) from None
        self._check_vehicles()
        self._check_faults()
        q = self.sampling.level_process_noise
        if q and len(q) != len(self.levels):
            raise InputError("sampling.level_process_noise", list(q), f"one q per level ({len(self.levels)}: "
                             f"{', '.join(f'{lv:g}' for lv in self.levels)} kg/m^3, ascending)")
        family_seed(self.plume)  # "family:SEED" names a seed, or InputError
        return self

    def _check_vehicles(self) -> None:
        """Levels above the floor; starts at least d_col apart (the MPC cannot separate them otherwise)."""
        for i, v in enumerate(self.vehicles):
            if v.level <= self.sampling.floor:
                raise InputError(f"vehicles[{i}].level", v.level, f"> sampling.floor = {self.sampling.floor:g} kg/m^3")
        starts = [v.start for v in self.vehicles]
        close = sorted(cKDTree(starts).query_pairs(self.control.d_col)) if len(starts) > 1 else []
        for j, i in close[:1]:  # O(n log n): a 1000-vehicle team validates in milliseconds
            d = math.dist(starts[i], starts[j])
            raise InputError(f"vehicles[{i}].start", list(starts[i]),
                             f"a start at least control.d_col = {self.control.d_col} m from "
                             f"vehicles[{j}].start (it is {d:.3g} m)")

    def _check_faults(self) -> None:
        """Fault entries name existing vehicles, each vehicle is lost at most once."""
        n = len(self.vehicles)
        lost = set()
        for i, loss in enumerate(self.faults.vehicle_loss):
            if loss.vehicle >= n:
                raise InputError(f"faults.vehicle_loss[{i}].vehicle", loss.vehicle, f"a vehicle index 0..{n - 1}")
            if loss.vehicle in lost:
                raise InputError(f"faults.vehicle_loss[{i}].vehicle", loss.vehicle, "a vehicle not already lost")
            lost.add(loss.vehicle)
        for i, out in enumerate(self.faults.outages):
            if out.end <= out.start:
                raise InputError(f"faults.outages[{i}].end", out.end, f"> faults.outages[{i}].start = {out.start} s")
            bad = [v for v in out.vehicles if v >= n]
            if bad:
                raise InputError(f"faults.outages[{i}].vehicles", list(out.vehicles), f"vehicle indices 0..{n - 1}")

    @property
    def levels(self) -> tuple[float, ...]:
        """The distinct assigned levels, ascending, kg/m^3."""
        return tuple(sorted({v.level for v in self.vehicles}))

    def process_noise_of(self, level: float | None) -> float:
        """q of ``level`` kg/m^3: its entry of ``sampling.level_process_noise``, else (and for
        ``None`` or a level no vehicle was assigned) ``sampling.process_noise``."""
        q = self.sampling.level_process_noise
        if not q or level is None or float(level) not in self.levels:
            return self.sampling.process_noise
        return float(q[self.levels.index(float(level))])

    @property
    def steps(self) -> int:
        """Number of time steps of the run."""
        return int(math.floor(self.duration / self.control.sample_time + 1e-9))

    @property
    def checkpoint_steps(self) -> int | None:
        """Steps between checkpoints, or None without checkpoints: ``output.checkpoint_minutes``
        rounded up to a multiple of ``control.cold_start_steps`` (a checkpoint must fall where the
        solvers restart cold, docs/robustness.md)."""
        m = self.output.checkpoint_minutes
        if m is None:
            return None
        every, cold = max(1, int(round(m * 60.0 / self.control.sample_time))), self.control.cold_start_steps
        return -(-every // cold) * cold

    def replace(self, **changes) -> "Scenario":
        """A validated copy with top-level fields changed (nested: pass whole sections or dicts)."""
        data = self.model_dump()
        data.update(changes)
        return from_dict(data)


def paper_scenario() -> Scenario:
    """The paper's scenario (Section IV): 3 UAVs, levels 1e-7, 1e-6, 1e-5 kg/m^3, 6.5 h.

    The UAVs start in the embedded plume's documented low-concentration area
    (:data:`nbtrack.plume.DEFAULT_START`).
    """
    from .plume import DEFAULT_START, PAPER_LEVELS

    vehicles = [Vehicle(start=tuple(p), level=lv) for p, lv in zip(DEFAULT_START, PAPER_LEVELS)]
    return Scenario(vehicles=tuple(vehicles))


# --- loading and dumping ------------------------------------------------------------
def from_dict(data: dict, source: str | None = None) -> Scenario:
    """Validate a dictionary into a :class:`Scenario`; errors name the field."""
    if not isinstance(data, dict):
        raise InputError("scenario", type(data).__name__, "a table of scenario fields", source)
    vehicles = data.get("vehicles")
    if isinstance(vehicles, (list, tuple)) and len(vehicles) > MAX_VEHICLES:  # cheap checks first
        raise InputError("vehicles", f"{len(vehicles)} vehicles", f"at most {MAX_VEHICLES} vehicles", source)
    try:
        return Scenario.model_validate(as_tuples(data))
    except ValidationError as exc:
        raise _input_error(exc, source) from None


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file."""
    return from_toml(read_text(path, "scenario file", "a TOML file"), source=str(path))


def from_toml(text: str, source: str | None = None) -> Scenario:
    """Parse and validate a scenario from TOML text (``source`` names it in errors)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("scenario file", source, f"valid TOML ({exc})") from None
    return from_dict(data, source=source)


def dumps(scenario: Scenario) -> str:
    """The scenario as TOML, complete (every default written out) and re-loadable."""
    data = scenario.model_dump(mode="json", exclude_none=True)
    return tomli_w.dumps(data)


def _input_error(exc: ValidationError, source: str | None) -> InputError:
    errors = exc.errors()
    first = errors[0]
    own = first.get("ctx", {}).get("error")
    if isinstance(own, InputError):  # raised by a cross-field check: already names its field
        return InputError(own.field, own.value, own.allowed, source)
    field = ".".join(_loc_part(p) for p in first["loc"]) or "scenario"
    field = field.replace(".[", "[")
    allowed = first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        allowed = "a known field (this key is not one; check its spelling and section)"
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    err = InputError(field, first.get("input"), allowed + more, source)
    err.all_errors = errors
    return err


def _loc_part(part) -> str:
    return f"[{part}]" if isinstance(part, int) else str(part)
