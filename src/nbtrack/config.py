"""The configuration model: every value a part of nbtrack takes, with one name, one default and
one validation each (paper Section IV; SPEC decisions where the paper is open).

The sections here are what the parts use directly: the sampler takes :class:`Sampling`, the
controller :class:`Control`, the simulation :class:`Output` and :class:`Faults`. A scenario
(:mod:`nbtrack.scenario`) is these sections plus the team, the seed and the plume; it adds the
checks that need more than one section or the sampler registry.

Defaults that differ from the paper's literal choice are stated once, here (each is one setting
away from the paper's: docs/mission.md, "Decisions beyond the paper"):

- ``Sampling.strategy = "track-escort"`` (paper: ``"paper"``),
- ``Control.formulation = "fast"`` (paper: ``"paper"``; exact, same optimum),
- ``Control.com_polygon = "inscribed"`` (paper: ``"paper"``),
- ``Control.collision_margin = "between-steps"`` (paper: ``"none"``).

This module imports nothing of nbtrack but its errors, so every part can use it.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from .errors import InputError


class Section(BaseModel):
    """A validated, immutable configuration section: unknown keys, NaN and infinity are refused, and
    types are strict (no ``"10"`` for a number, no ``true`` for an integer; an integer is a valid
    float). Sequences are tuples: :func:`as_tuples` turns a parsed file's lists into tuples first."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False, strict=True)


def as_tuples(value):
    """``value`` with every list (at any depth, e.g. TOML arrays) turned into a tuple, for strict validation."""
    if isinstance(value, dict):
        return {k: as_tuples(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return tuple(as_tuples(v) for v in value)
    return value


#: Impact-area weightings of the paper's sampler (SPEC decision 3); ``literal`` is the paper as printed.
WEIGHTING_NAMES = ("literal", "decay", "gaussian")


class Sampling(Section):
    """The adaptive sampler (Section III; paper values of IV-B, IV-D)."""

    strategy: str = Field(default="track-escort", description="sampling strategy name (\"paper\": the sampler "
                          "as printed; see docs/tracking.md)")
    action_range: float = Field(default=90.0, gt=0, description="d_act, half-width of the action area (eq. 15), m")
    impact_range: float = Field(default=90.0, ge=0, description="d_imp, half-width of the impact area (eq. 14), m")
    n_candidates: int = Field(default=6, ge=1, description="n_c, candidates of stage 1")
    lifetime: float = Field(default=25.0, gt=0, description="T_life of a sampling point, s")
    correlation: float = Field(default=0.1, ge=0, le=1, description="r_I, correlation within the impact area")
    noise_variance: float = Field(default=1e-4, gt=0, description="sigma^2 of the measurement noise, "
                                  "(log10 units)^2 (SPEC decision 1)")
    dwell: float = Field(default=1.0, gt=0, description="N_m, time to process a sample, s")
    floor: float = Field(default=1e-12, gt=0, description="concentration floor before the log, kg/m^3")
    weighting: Literal["literal", "decay", "gaussian"] = Field(
        default="literal", description="impact-area weighting of the paper's sampler (SPEC decision 3)")
    process_noise: float = Field(default=0.0, ge=0, description="q, random-walk process noise of each cell's "
                                 "log10 concentration, (log10 units)^2/s: a sample of age a counts with variance "
                                 "sigma^2 + q a (0: the paper's static map; docs/dynamic.md)")
    level_process_noise: tuple[float, ...] | None = Field(
        default=None, description="q per level, in the order of the scenario's levels (ascending, kg/m^3): each "
        "vehicle's map and each level's map at t forget at their level's q (None or []: process_noise for all)")
    map_frame: Literal["ground", "plume"] = Field(
        default="ground", description="ground: samples stay where they were taken (the paper); plume: the maps "
        "re-project every sample about the source by the change of the measured wind since it was taken "
        "(needs a field with a wind schedule; docs/dynamic.md, 'A map in the plume's frame')")
    frame_source: tuple[float, float] | None = Field(
        default=None, description="the source position [x, y] m the plume frame turns about (an assumption of "
        "the frame; None: the field's own source)")
    frame_dilution: bool = Field(default=True, description="plume frame: shift each sample's log10 value by "
                                 "log10(u_sample / u_now), the 1/u dilution of the Gaussian plume")
    frame_stability: bool = Field(default=False, description="plume frame: map a sample taken under another "
                                  "stability class (at its release time) to the current one, scaling its crosswind "
                                  "offset by sigma_y now/then and its value by the centreline's dilution change "
                                  "(false: the class is only forgotten)")
    outer_reach: bool = Field(default=False, description="track-escort in the plume frame: the vehicle on the "
                              "outermost level, its level well sampled, steps down the plume's axis while the map's "
                              "farthest sample near the axis is still above its level and short of the border "
                              "(docs/dynamic.md)")

    @model_validator(mode="after")
    def _consistent(self) -> "Sampling":
        if self.dwell >= self.lifetime:
            raise InputError("sampling.dwell", self.dwell,
                             f"< sampling.lifetime = {self.lifetime} s (a point must be processable before it expires)")
        if self.level_process_noise is not None and not all(math.isfinite(q) and q >= 0 for q in self.level_process_noise):
            raise InputError("sampling.level_process_noise", list(self.level_process_noise),
                             "finite variance rates >= 0 (log10 units)^2/s, one per level")
        if self.weighting == "gaussian" and not 0 < self.correlation < 1:
            raise InputError("sampling.correlation", self.correlation, "0 < r_I < 1 for the gaussian weighting")
        return self

    @property
    def floor_log10(self) -> float:
        """The floor in log10 kg m-3."""
        return math.log10(self.floor)


def between_steps_d_col(d_col: float, v_max: float, a_max: float, sample_time: float) -> float:
    """The safety distance (m) to impose at the steps so that no pair comes closer than ``d_col``
    while flying between them.

    The MILP constrains positions at the sample instants only. In one step two vehicles move
    relative to each other by at most ``2 v_max T_s`` along a path that leaves the chord by at most
    ``2 a_max T_s^2 / 8`` (the relative acceleration is at most ``2 a_max``). A chord whose ends are
    at least ``D`` from the other vehicle passes no closer than ``sqrt(D^2 - (v_max T_s)^2)``, so
    ``D = sqrt(d_col^2 + (v_max T_s)^2) + a_max T_s^2 / 4`` keeps ``d_col`` at all times
    (20 m, 10 m/s, 3 m/s^2, 1 s -> 23.1 m).
    """
    return math.hypot(d_col, v_max * sample_time) + a_max * sample_time**2 / 4.0


class Control(Section):
    """The distributed MPC (Section II; paper values of IV-B, IV-C)."""

    horizon: int = Field(default=5, ge=1, le=50, description="N, prediction horizon, steps")
    sample_time: float = Field(default=1.0, gt=0, description="T_s, s")
    v_max: float = Field(default=10.0, gt=0, description="maximum speed, m/s")
    a_max: float = Field(default=3.0, gt=0, description="maximum acceleration, m/s^2")
    n_gamma: int = Field(default=8, ge=3, le=64, description="faces of the polygonal distance/limit approximations")
    d_com: float = Field(default=3000.0, gt=0, description="maximum pair distance kept by the MPC, m")
    d_col: float = Field(default=20.0, gt=0, description="safety distance, m")
    q_z: float = Field(default=10.0, ge=0, description="weight of the target distances (eq. 13)")
    q_delta: float = Field(default=6000.0, ge=0, description="penalty of a violated condition (eq. 13)")
    q_u: float = Field(default=0.1, ge=0, description="weight of the control effort (eq. 13)")
    n_max: int = Field(default=3, ge=1, le=8, description="most vehicles in a local subsystem, oneself included")
    time_limit: float = Field(default=1.0, gt=0, description="per-solve wall-clock time limit, s")
    formulation: Literal["paper", "fast"] = Field(default="fast", description="MILP formulation "
                                                  "(fast: exact, same optimum as paper, see docs/control.md)")
    com_polygon: Literal["inscribed", "paper"] = Field(
        default="inscribed", description="inscribed: the d_com polygon lies inside the d_com circle, so the "
        "Euclidean pair distance never exceeds d_com; paper: faces at d_com as in eq. 4 (up to d_com/cos(pi/n_gamma))")
    collision_margin: Literal["between-steps", "none"] = Field(
        default="between-steps", description="between-steps: the MPC keeps a larger distance at the steps so "
        "that no pair comes closer than d_col between them either; none: d_col at the steps only, as in the paper")
    eps: float = Field(default=0.01, gt=0, lt=1, description="the paper's small epsilon of eqs. 6, 10, 12 "
                       "(m, and a count for eq. 12)")
    mip_rel_gap: float = Field(default=1e-7, ge=0, lt=1, description="relative MIP gap at which a solve may stop")
    plans: Literal["auto", "on", "off"] = Field(
        default="auto", description="communicated plans (docs/control.md, 'Safety by construction'): each "
        "vehicle broadcasts its plan and keeps clear of the others' (collision-free and connected by "
        "construction); auto: only for teams larger than n_max (the paper's team of 3 flies the paper's scheme)")
    plan_delta: float = Field(default=5.0, gt=0, le=100, description="delta, m: how far a vehicle's new plan may "
                              "move from its last communicated one at each instant (the margin others add)")
    plan_max_age: int = Field(default=3, ge=1, le=50, description="A, steps: a received plan older than this is "
                              "replaced by the sender's whole reachable set")
    plan_retree: int = Field(default=60, ge=0, le=1_000_000, description="steps between the agreed spanning "
                             "tree's hand-overs (docs/control.md, 'Link hand-over'); a loss re-trees at once; "
                             "0: the start positions' tree for the whole mission, links to a lost vehicle dropped")
    cold_start_steps: int = Field(default=300, ge=1, le=1_000_000, description=(
        "the solvers restart cold every this many steps, so their warm state depends on the step index "
        "alone and a checkpoint at such a step resumes bit for bit (checkpoints are taken there)"))

    @model_validator(mode="after")
    def _distances(self) -> "Control":
        if self.d_col >= self.d_com:
            raise InputError("control.d_col", self.d_col, f"< control.d_com = {self.d_com} m")
        if self.d_col_at_steps >= self.d_com:
            # name what the user most likely set: the speed when a step's flight dominates the margin
            big_v = self.v_max * self.sample_time >= self.d_col
            raise InputError("control.v_max" if big_v else "control.d_col", self.v_max if big_v else self.d_col,
                             f"a value whose between-steps margin sqrt(d_col^2 + (v_max T_s)^2) + "
                             f"a_max T_s^2 / 4 = {self.d_col_at_steps:.6g} m stays < control.d_com = "
                             f"{self.d_com} m (or collision_margin = \"none\")")
        return self

    @property
    def d_col_at_steps(self) -> float:
        """The pair distance the MILP keeps at the steps, m: ``d_col``, or with the between-steps
        margin :func:`between_steps_d_col` so that no pair comes closer than ``d_col`` in flight."""
        if self.collision_margin == "between-steps":
            return between_steps_d_col(self.d_col, self.v_max, self.a_max, self.sample_time)
        return self.d_col

    @property
    def d_com_face(self) -> float:
        """Distance (m) of the communication polygon's faces (eqs. 4-6): ``d_com`` as in the paper
        (the Euclidean distance may then reach d_com / cos(pi / n_gamma)); inscribed in the d_com
        circle with ``com_polygon = "inscribed"``."""
        return self.d_com * math.cos(math.pi / self.n_gamma) if self.com_polygon == "inscribed" else self.d_com

    @property
    def v_face(self) -> float:
        """Distance of the speed polygon's faces from 0 (m/s): inscribed, so |v| <= v_max (SPEC 7)."""
        return self.v_max * math.cos(math.pi / self.n_gamma)

    @property
    def a_face(self) -> float:
        """Distance of the acceleration polygon's faces from 0 (m/s^2): inscribed, |a| <= a_max."""
        return self.a_max * math.cos(math.pi / self.n_gamma)


class PlumeOptions(Section):
    """How a plume file is read (:func:`nbtrack.plume.read_field`; docs/plume.md). Ignored for the
    embedded default plume."""

    variable: str | None = Field(default=None, max_length=256, description="the data variable to read "
                                 "(default: the one concentration variable)")
    height: float | None = Field(default=None, ge=0, description="flight height, m, picked or interpolated "
                                 "(log-linear) from a vertical dimension")
    cell: float | None = Field(default=None, gt=0, description="cell size, m, of a resampled lat/lon grid or "
                               "gridded point table (default: the native size)")
    crs: str | None = Field(default=None, max_length=4096, description="CRS of the coordinates, e.g. "
                            "\"EPSG:32632\" (default: the file's)")
    units: str | None = Field(default=None, max_length=64, description="concentration units "
                              "(default: the file's)")
    molar_mass: float | None = Field(default=None, gt=0, description="g/mol, to convert ppm/ppb/ppt by volume")
    temperature: float | None = Field(default=None, gt=100, description="air temperature for ppm, K "
                                      "(default 298.15)")
    pressure: float | None = Field(default=None, gt=0, description="air pressure for ppm, Pa (default 101325)")
    start_time: float | None = Field(default=None, description="field time at the mission's start, s (a field "
                                     "that changes in time: mission time t flies in field time start_time + t; "
                                     "default 0 = the first frame of a file, or the puff model's time 0; "
                                     "ignored by a static field)")

    def read_options(self) -> dict:
        """The options given, as keyword arguments of :func:`nbtrack.plume.read_field`."""
        return {k: v for k, v in self.model_dump().items() if v is not None and k != "start_time"}

    @property
    def field_start(self) -> float:
        """Field time at the mission's start, s (``start_time``, default 0)."""
        return 0.0 if self.start_time is None else float(self.start_time)


#: Pasquill-Gifford stability classes, A (very unstable) .. F (stable).
StabilityClass = Literal["A", "B", "C", "D", "E", "F"]


class WindPoint(Section):
    """The wind from field time ``t`` on (a point of :attr:`Puff.wind`)."""

    t: float = Field(description="field time of this point, s")
    direction: float = Field(default=245.0, ge=-720.0, le=720.0, description="meteorological direction the "
                             "wind blows from, degrees clockwise from north (+y); interpolated as given, so "
                             "350 -> 370 veers 20 deg through north")
    speed: float = Field(default=3.0, ge=0.5, le=30.0, description="wind speed, m/s (a Gaussian model needs "
                         "a wind: at least 0.5 m/s)")
    stability: StabilityClass = Field(default="B", description="Pasquill-Gifford class from t on (a step)")


class SourcePoint(Section):
    """The source strength from field time ``t`` on (a point of :attr:`Puff.source`; a step)."""

    t: float = Field(description="field time of this point, s")
    strength: float = Field(ge=0, le=1e6, description="source strength Q from t on, kg/s (0: the release stops)")


def _increasing(points, name: str) -> None:
    for i in range(1, len(points)):
        if not points[i].t > points[i - 1].t:
            raise InputError(f"{name}[{i}].t", points[i].t, f"> {name}[{i - 1}].t = {points[i - 1].t} s "
                             "(schedule points in increasing time)")


class Puff(Section):
    """The embedded dynamic plume: a Gaussian puff model (:class:`nbtrack.plume.puff.PuffField`,
    docs/plume.md "Plumes in time"), used when ``plume = "puff"``. Schedules are in field time
    (s) and hold their first/last point outside their times. The defaults are the steady default
    plume's source and wind (without its centreline turn)."""

    source_x: float = Field(default=1000.0, ge=-1e6, le=1e6, description="source x, m")
    source_y: float = Field(default=1000.0, ge=-1e6, le=1e6, description="source y, m")
    source_height: float = Field(default=10.0, ge=0, le=1000.0, description="effective release height H, m")
    receptor_height: float = Field(default=0.0, ge=0, le=1000.0, description="height the field is "
                                   "evaluated at, m")
    release_interval: float = Field(default=5.0, gt=0, le=600.0, description="time between puffs, s (keep "
                                    "speed x interval below the plume's sigma_y where it matters)")
    wind: tuple[WindPoint, ...] = Field(default=(WindPoint(t=0.0),), min_length=1, max_length=10_000,
                                        description="the wind schedule, increasing t")
    wind_interpolation: Literal["linear", "step"] = Field(
        default="linear", description="direction and speed between wind points: linear in time, or a step "
        "(held until the next point); stability is always a step")
    source: tuple[SourcePoint, ...] = Field(default=(SourcePoint(t=0.0, strength=1.5),), min_length=1,
                                            max_length=10_000, description="the source schedule (a step), "
                                            "increasing t")
    extent: tuple[float, float, float, float] = Field(default=(0.0, 10_000.0, 0.0, 10_000.0), description=(
        "work area (xmin, xmax, ymin, ymax), m"))
    cell: float = Field(default=10.0, gt=0, le=10_000.0, description="cell size of the frames, m")

    @model_validator(mode="after")
    def _consistent(self) -> "Puff":
        _increasing(self.wind, "puff.wind")
        _increasing(self.source, "puff.source")
        xmin, xmax, ymin, ymax = self.extent
        if not (xmax - xmin >= 2 * self.cell and ymax - ymin >= 2 * self.cell):
            raise InputError("puff.extent", list(self.extent), f"xmin < xmax, ymin < ymax, each side at "
                             f"least 2 cells of puff.cell = {self.cell} m")
        if (xmax - xmin) * (ymax - ymin) / self.cell**2 > 25e6:
            raise InputError("puff.cell", self.cell, "a cell giving at most 25 million cells over puff.extent")
        return self


class Output(Section):
    """What the run records besides the always-written results."""

    snapshot_hours: tuple[Annotated[float, Field(ge=0)], ...] = Field(
        default=(1.5, 4.0), description="times of the Fig. 3(a)-(b) snapshots, h (the end is always drawn)"
    )
    metrics_interval: float = Field(default=900.0, gt=0, description="time between metric evaluations "
                                    "(metrics_over_time.csv, f1_over_time.csv), s")
    settle_hours: float = Field(default=1.5, ge=0, description="metrics.json's time-mean and worst figures "
                                "are taken over t >= this, h")
    coverage_window: float = Field(default=1800.0, gt=0, description="coverage over time counts the samples "
                                   "of age <= this, s (recent coverage)")
    progress: bool = Field(default=True, description="show a progress bar")
    checkpoint_minutes: float | None = Field(
        default=None, gt=0, description="write a checkpoint every this many simulated minutes (None: never)")


class VehicleLoss(Section):
    """A vehicle that stops for good at time ``at``: no flying, sampling or communicating after it."""

    vehicle: int = Field(ge=0, description="index of the lost vehicle in ``vehicles``")
    at: float = Field(ge=0, description="time of the loss, s (effective from the first step at or after it)")
    reassign: bool = Field(default=False, description="its level is taken over by the nearest vehicle")


class Outage(Section):
    """A communication outage over ``[start, end)`` s for ``vehicles`` (empty: the whole team)."""

    start: float = Field(ge=0, description="first second of the outage, s")
    end: float = Field(gt=0, description="end of the outage (exclusive), s")
    vehicles: tuple[Annotated[int, Field(ge=0)], ...] = Field(
        default=(), description="vehicles whose links are down; empty: every link")


class Faults(Section):
    """Faults injected into a run (docs/robustness.md); the defaults inject none."""

    vehicle_loss: tuple[VehicleLoss, ...] = Field(default=(), description="vehicles lost during the run")
    message_drop: float = Field(default=0.0, ge=0, lt=1, description=(
        "probability that a link's sample exchange is lost in a step (each link and step independently)"))
    outages: tuple[Outage, ...] = Field(default=(), description="intervals without communication")

    @property
    def comm(self) -> bool:
        """True when communication faults (drops or outages) are configured."""
        return self.message_drop > 0 or bool(self.outages)
