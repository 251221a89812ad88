"""Missions in a plume that changes in time (issue 16A): the puff model from a scenario, a NetCDF
series made from it by ``nbtrack plume``, resume, sweeps over the wind schedule."""

import numpy as np
import pytest

from nbtrack import campaign, cli, scenario, sim
from nbtrack.plume import FramedField, PuffField

#: A 3 km x 3 km area with a veering, strengthening wind (225 -> 250 deg, 3 -> 4 m/s over 10 min).
SMALL_PUFF = """
name = "small-puff"
duration = 120.0
seed = 5
plume = "puff"
vehicles = [{start = [1300.0, 1200.0], level = 1e-6}, {start = [1500.0, 1000.0], level = 1e-5}]
[control]
time_limit = 30.0
cold_start_steps = 10
[output]
progress = false
[puff]
source_x = 500.0
source_y = 500.0
extent = [0.0, 3000.0, 0.0, 3000.0]
wind = [{t = 0.0, direction = 225.0, speed = 3.0}, {t = 600.0, direction = 250.0, speed = 4.0, stability = "C"}]
"""


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("scn") / "small_puff.toml"
    path.write_text(SMALL_PUFF)
    return path


def test_a_puff_mission_runs_and_evaluates_against_the_truth_at_its_end(small):
    scn = scenario.load(small)
    res = sim.run(scn)
    puff = PuffField(scn.puff)
    assert res.field.is_dynamic is False and "t = 120 s" in res.field.description
    with sim.loop.blas_limited():  # as in the run: the sums over puffs are BLAS products
        np.testing.assert_array_equal(res.field.values, puff.frame(120.0).values)
    rows = np.array(res.record.samples)
    assert len(rows) > 10
    # every sample's true value is the field at its own time
    np.testing.assert_allclose(rows[:, 5], puff.at(rows[:, 2], rows[:, 3], rows[:, 0]), rtol=1e-12)
    start = scn.replace(plume_options={"start_time": 300.0})
    moved = sim.run(start, steps=3)
    assert "t = 303 s" in moved.field.description


def test_a_dynamic_mission_resumes_byte_identically(small, tmp_path):
    scn = scenario.load(small).replace(output={"progress": False, "checkpoint_minutes": 1.0})
    sim.run(scn, out=tmp_path / "straight")
    sim.run(scn, out=tmp_path / "split", steps=60)
    sim.resume(tmp_path / "split")
    for name in ("samples.csv", "trajectories.csv", "config.toml"):
        assert (tmp_path / "straight" / name).read_bytes() == (tmp_path / "split" / name).read_bytes(), name


def test_a_netcdf_series_flies_like_the_embedded_model(small, tmp_path, capsys):
    """``nbtrack plume --scenario`` writes the puff model's frames every 30 s on its own 10 m grid; a
    mission in that file measures what the embedded model gives at the same places and times to within
    the interpolation between frames (log-linear in time over 30 s, bilinear between 10 m cells): at
    the embedded run's samples the file's truth is within 1 % (measured: median 0.06 %, max 0.33 %), far
    below the noise's 2.3 % (sigma^2 = 1e-4 in log10), and the file's mission ends with the same F1 to 0.05
    (the two take the same first 17 of 18 samples)."""
    path = tmp_path / "series.nc"
    assert cli.main(["plume", "--scenario", str(small), "--out", str(path), "--hours", str(150 / 3600),
                     "--every", "30"]) == 0
    assert "6 frames every 30 s" in capsys.readouterr().out
    scn = scenario.load(small)
    embedded = sim.run(scn)
    from_file = sim.run(scn.replace(plume=str(path), puff=None))
    assert isinstance(sim.load_field(scn.replace(plume=str(path), puff=None)), FramedField)
    rows = np.array(embedded.record.samples)
    series = sim.load_field(scn.replace(plume=str(path), puff=None))
    rel = np.abs(series.at(rows[:, 2], rows[:, 3], rows[:, 0]) / rows[:, 5] - 1.0)
    assert np.median(rel) < 0.002 and rel.max() < 0.01
    for a, b in zip(embedded.metrics["levels"], from_file.metrics["levels"]):
        assert abs(a["f1"] - b["f1"]) < 0.05
    assert not any("held at its first/last frame" in w for w in from_file.metrics["warnings"])
    run_args = cli.build_parser().parse_args(["run", str(small), "--plume", str(path)])
    assert cli._resolved_scenario(run_args) == scn.replace(plume=str(path), puff=None)  # --plume replaces [puff]
    late = sim.run(scn.replace(plume=str(path), puff=None, plume_options={"start_time": 100.0}), steps=60)
    assert any("held at its first/last frame" in w for w in late.metrics["warnings"])


def test_a_sweep_varies_the_wind_schedule_by_name(small, tmp_path):
    text = (f'scenarios = ["{small}"]\nstrategies = ["paper"]\nseeds = 1\n'
            '[vary."puff.wind"]\nsteady = [{t = 0.0, direction = 225.0}]\n'
            'veer = [{t = 0.0, direction = 225.0}, {t = 600.0, direction = 280.0}]\n')
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    specs = campaign.plan(campaign.load_sweep(path), tmp_path / "out")
    assert [s.params["puff.wind"] for s in specs] == ["steady", "veer"]
    assert [len(s.scenario["puff"]["wind"]) for s in specs] == [1, 2]
    assert "windveer" in specs[1].run_id
    plain = tmp_path / "unnamed.toml"
    plain.write_text(text.split("[vary")[0] + '[vary]\n"puff.wind" = [[{t = 0.0}], [{t = 0.0}, {t = 60.0}]]\n')
    assert [s.params["puff.wind"] for s in campaign.plan(campaign.load_sweep(plain), tmp_path / "o2")] == ["#1", "#2"]
