"""The closed loop: deterministic, writes its results folder, works on other fields."""

import json

import numpy as np
import pytest
import xarray as xr

from nbtrack import scenario, sim
from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import Field, write_field


def small_field() -> Field:
    """A 3 km x 2 km field of another shape and origin: a Gaussian hill."""
    g = Grid.from_extent(-1000, 2000, 500, 2500, 10.0)
    xx, yy = np.meshgrid(g.x, g.y)
    c = 1e-4 * np.exp(-(((xx - 500) / 600) ** 2 + ((yy - 1500) / 400) ** 2))
    return Field(g, c, description="test hill")


def short(seconds=120, **kw) -> scenario.Scenario:
    data = {
        "duration": seconds, "seed": 3,
        "vehicles": [{"start": [-800, 700], "level": 1e-6}, {"start": [-700, 700], "level": 1e-5}],
        "output": {"progress": False}, **kw,
    }
    return scenario.from_dict(data)


def test_same_seed_same_csvs(tmp_path):
    fld = small_field()
    a = sim.run(short(), fld, out=tmp_path / "a")
    b = sim.run(short(), fld, out=tmp_path / "b")
    for name in ("samples.csv", "trajectories.csv", "config.toml"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert len(a.record.samples) > 3
    c = sim.run(short(seed=4), fld)
    assert c.record.samples != a.record.samples


def test_results_folder_contents(tmp_path):
    res = sim.run(short(), small_field(), out=tmp_path / "r")
    out = tmp_path / "r"
    m = json.loads((out / "metrics.json").read_text())
    for key in ("connectivity_share", "within_dcom_share", "min_pair_distance_m", "mpc", "steps", "sim_s",
                "wall_s", "realtime_factor", "seed"):
        assert key in m
    assert set(m["levels"][0]) >= {"level", "f1", "iou", "contour_mean_m", "contour_p95_m", "hausdorff_m",
                                   "coverage", "on_level_share"}
    assert m["steps"] == 120 and m["mpc"]["solves"] == 240
    ds = xr.open_dataset(out / "reconstruction.nc")
    assert ds["reconstruction"].attrs["units"] == "kg m-3" and ds["concentration"].shape == (200, 300)
    ds.close()
    traj = np.loadtxt(out / "trajectories.csv", delimiter=",", skiprows=1)
    assert traj.shape == (240, 10)
    assert (out / "figures" / "fig3d_reconstruction.png").stat().st_size > 10_000
    # the loop's own accounting matches the trajectory: double integrator, limits respected
    x, v, a = traj[::2, 2:4], traj[::2, 4:6], traj[::2, 6:8]
    np.testing.assert_allclose(x[1:], x[:-1] + v[:-1] + 0.5 * a[:-1], atol=1e-3)
    assert np.hypot(*v.T).max() <= 10 + 1e-3 and np.hypot(*a.T).max() <= 3 + 1e-3  # CSV keeps 6 digits
    assert res.metrics["min_pair_distance_m"] >= 20  # the MPC's guarantee holds at the steps
    assert 20 <= res.metrics["min_pair_distance_between_steps_m"] <= res.metrics["min_pair_distance_m"]


def test_plume_file_of_another_shape(tmp_path):
    path = tmp_path / "hill.nc"
    write_field(small_field(), path)
    res = sim.run(short(60, plume=str(path)))
    assert res.field.grid.shape == (200, 300) and res.metrics["steps"] == 60


def test_start_outside_the_field_and_levels_out_of_range():
    with pytest.raises(InputError, match=r"vehicles\[0\].start"):
        sim.Mission(short(vehicles=[{"start": [5000, 5000], "level": 1e-6}]), small_field())
    m = sim.Mission(short(vehicles=[{"start": [0, 700], "level": 1e-2}]), small_field())
    assert m.warnings and "above the field's maximum" in m.warnings[0]


def test_team_larger_than_n_max_is_warned():
    four = [{"start": [-800 + 100 * i, 700], "level": 1e-6} for i in range(4)]
    off = short(vehicles=four)
    off = off.replace(control={**off.control.model_dump(), "plans": "off"})
    assert any("control.n_max = 3" in w for w in sim.Mission(off, small_field()).warnings)
    # with communicated plans (the default above n_max) the guarantee holds: no such warning
    assert not any("n_max" in w for w in sim.Mission(short(vehicles=four), small_field()).warnings)
    assert not any("n_max" in w for w in sim.Mission(short(), small_field()).warnings)


def test_a_pair_inside_d_col_is_warned():
    """A record whose pair came within 12 m during step 1 gets a warning naming d_col and t."""
    from nbtrack.sim.loop import _safety_warnings
    from nbtrack.sim.recorder import Recorder

    rec = Recorder(n_vehicles=2, steps=3)
    rec.reserve(3)
    rec.min_pair_between_steps[:3] = [30.0, 12.0, 19.0]
    rec.done = 3
    (w,) = _safety_warnings(rec, short(), 1.0)
    assert "within 12.0 m" in w and "d_col = 20 m" in w and "t = 1 s" in w and "2 steps" in w
    rec.min_pair_between_steps[:3] = [30.0, 20.0, 25.0]
    assert _safety_warnings(rec, short(), 1.0) == []
    assert not any("d_col" in w for w in sim.run(short(5), small_field()).metrics["warnings"])
