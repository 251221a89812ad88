"""Fuzz (issue 9): random scenario dictionaries and malformed plume files either run a few steps or
raise InputError -- never another exception."""

import math

import numpy as np
import xarray as xr
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from nbtrack import scenario, sim
from nbtrack.errors import InputError
from nbtrack.plume import read_field
from test_sim import small_field

FIELD = small_field()


def base() -> dict:
    return {"duration": 4.0, "seed": 1, "output": {"progress": False},
            "control": {"formulation": "fast", "time_limit": 5.0},
            "vehicles": [{"start": [-800.0, 700.0], "level": 1e-6}, {"start": [-300.0, 1400.0], "level": 1e-5}]}


WILD = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-3000, 3000), st.text(max_size=6), st.lists(st.floats(-2000, 3000), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(-3, 3), max_size=2),
)
#: values of fields that make the controller expensive to build: small valid ones or anything wild
#: that is not a large valid one
SMALL = {"horizon": st.integers(1, 6), "n_gamma": st.integers(3, 10), "n_max": st.integers(1, 3)}
SECTIONS = {
    "sampling": ["strategy", "action_range", "impact_range", "n_candidates", "lifetime", "correlation",
                 "noise_variance", "dwell", "floor"],
    "control": ["horizon", "sample_time", "v_max", "a_max", "n_gamma", "d_com", "d_col", "q_z", "q_delta", "q_u",
                "n_max", "time_limit", "formulation"],
    "output": ["snapshot_hours", "metrics_interval", "checkpoint_minutes"],
    "faults": ["message_drop", "vehicle_loss", "outages"],
}
TOP = ["duration", "seed", "name", "plume", "comm_range", "vehicles", "unknown_key"]
VEHICLE = ["start", "level", "strategy", "extra"]
FAULT_ENTRIES = {
    "vehicle_loss": st.lists(st.fixed_dictionaries({"vehicle": st.integers(-1, 2), "at": st.floats(-1, 5),
                                                    "reassign": st.booleans()}), max_size=2),
    "outages": st.lists(st.fixed_dictionaries({"start": st.floats(-1, 4), "end": st.floats(-1, 6),
                                               "vehicles": st.lists(st.integers(-1, 2), max_size=2)}), max_size=2),
}


@st.composite
def mutation(draw):
    """One change: (path, value)."""
    kind = draw(st.sampled_from(["top", "section", "vehicle", "fault"]))
    if kind == "top":
        return (draw(st.sampled_from(TOP)),), draw(WILD)
    if kind == "vehicle":
        return ("vehicles", draw(st.integers(0, 1)), draw(st.sampled_from(VEHICLE))), draw(WILD)
    if kind == "fault":
        key = draw(st.sampled_from(sorted(FAULT_ENTRIES)))
        return ("faults", key), draw(FAULT_ENTRIES[key])
    section = draw(st.sampled_from(sorted(SECTIONS)))
    key = draw(st.sampled_from(SECTIONS[section]))
    value = draw(SMALL[key] | WILD.filter(lambda v: not isinstance(v, int) or v < 1)) if key in SMALL else draw(WILD)
    return (section, key), value


def apply(data: dict, path: tuple, value) -> None:
    node = data
    for part in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(part, {})
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            return
        if not isinstance(node, (dict, list)):
            return
    if isinstance(node, dict):
        node[path[-1]] = value
    elif isinstance(node, list) and isinstance(path[-1], int) and path[-1] < len(node):
        node[path[-1]] = value


def runs_or_input_error(make) -> str:
    """'ran' or 'input error'; any other exception fails the test."""
    try:
        make()
    except InputError as exc:
        assert str(exc)  # a message that names the problem
        return "input error"
    return "ran"


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(mutation(), min_size=1, max_size=3))
def test_random_scenarios_run_or_raise_input_error(changes):
    data = base()
    for path, value in changes:
        apply(data, path, value)

    def make():
        scn = scenario.from_dict(data)
        sim.run(scn, FIELD, steps=3, progress=False)

    event(runs_or_input_error(make))


# --- plume files ---------------------------------------------------------------------------
@st.composite
def netcdf_dataset(draw):
    """A small NetCDF dataset, more or less broken."""
    nx, ny = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    dx = draw(st.sampled_from([10.0, 10.0, 10.0, 7.5, -10.0, 0.0, float("nan")]))
    dy = draw(st.sampled_from([dx, dx, dx, 12.0]))
    x = draw(st.floats(-1e4, 1e4)) + dx * np.arange(nx)
    y = draw(st.floats(-1e4, 1e4)) + dy * np.arange(ny)
    if draw(st.booleans()) and nx > 2:
        x[1] += draw(st.floats(-20, 20))
    values = np.abs(draw(st.lists(st.floats(1e-9, 1e-3), min_size=nx * ny, max_size=nx * ny)))
    values = np.asarray(values, dtype=float).reshape(ny, nx)
    spoil = draw(st.sampled_from(["none"] * 5 + ["nan", "negative", "inf"]))
    if spoil != "none":
        values[0, 0] = {"nan": np.nan, "negative": -1e-6, "inf": np.inf}[spoil]
    dims = draw(st.sampled_from([("y", "x"), ("y", "x"), ("x", "y"), ("lat", "lon")]))
    data = values if dims != ("x", "y") else values.T
    units = draw(st.sampled_from(["kg m-3", "kg m-3", "g m-3", "ug m-3", "ppm", "", "furlongs", None]))
    coord_units = draw(st.sampled_from(["m", "m", "degrees_east", None]))
    name = draw(st.sampled_from(["concentration", "c", "other"]))
    attrs = {} if units is None else {"units": units}
    cattrs = {} if coord_units is None else {"units": coord_units}
    coords = {dims[0]: (dims[0], y if dims[0] in ("y", "lat") else x, cattrs),
              dims[1]: (dims[1], x if dims[1] in ("x", "lon") else y, cattrs)}
    ds = xr.Dataset({name: (dims, data, attrs)}, coords=coords)
    if draw(st.booleans()):
        ds["extra"] = (dims, data.copy(), {"units": "kg m-3"})
    return ds


def fly_in(path) -> None:
    fld = read_field(path)
    g = fld.grid
    scn = scenario.from_dict({"duration": 3.0, "output": {"progress": False},
                              "control": {"formulation": "fast", "time_limit": 5.0},
                              "vehicles": [{"start": [(g.xmin + g.xmax) / 2, (g.ymin + g.ymax) / 2],
                                            "level": 1e-6}]})
    sim.run(scn, fld, steps=2, progress=False)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(netcdf_dataset())
def test_random_netcdf_plumes_run_or_raise_input_error(tmp_path, ds):
    path = tmp_path / "p.nc"
    path.unlink(missing_ok=True)
    ds.to_netcdf(path)
    event(runs_or_input_error(lambda: fly_in(path)))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400), st.sampled_from([".nc", ".tif", ".cdf", ".txt"]), st.integers(0, 4000))
def test_random_bytes_and_truncated_plumes_raise_input_error(tmp_path, blob, suffix, cut):
    good = tmp_path / "good.nc"
    if not good.exists():
        from nbtrack.plume import write_field

        write_field(small_field(), good)
    bad = tmp_path / f"bad{suffix}"
    bad.write_bytes(blob if cut % 2 else good.read_bytes()[: cut])
    assert runs_or_input_error(lambda: fly_in(bad)) == "input error"


def test_fuzz_examples_do_run_sometimes():
    """The scenario base itself runs (so the fuzz explores runs, not only errors)."""
    assert runs_or_input_error(lambda: sim.run(scenario.from_dict(base()), FIELD, steps=3)) == "ran"
    assert math.isfinite(scenario.from_dict(base()).duration)
