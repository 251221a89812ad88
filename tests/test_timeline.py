"""Metrics in time (issue 16): the map at t against the truth at t; absent and split levels."""

import csv
import json
import math

import numpy as np
import pytest

from nbtrack import metrics, scenario, sim
from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import Field
from nbtrack.sim.recorder import Recorder
from nbtrack.sim.timeline import Timeline, truth_at
from test_robustness import two
from test_sim import small_field

GRID = Grid(0.0, 0.0, 10.0, 100, 60)


def blob(cx: float, cy: float = 300.0, peak: float = 1e-5, r: float = 150.0) -> np.ndarray:
    xx, yy = np.meshgrid(GRID.x, GRID.y)
    return peak * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / r**2)


class TwoFrames:
    """A dynamic field for tests: a blob at x = 300 m before field time 1000 s, at x = 700 m after."""

    grid = GRID
    is_dynamic = True
    span = (0.0, 2000.0)
    georef = None

    def __init__(self):
        self.frames = (Field(GRID, blob(300.0)), Field(GRID, blob(700.0)))

    def frame(self, t=None):
        return self.frames[0 if t is None or t < 1000.0 else 1]

    def at(self, x, y, t=None):
        return self.frame(t).at(x, y)


def test_absent_level_is_reported_as_absent_not_f1_zero():
    truth = np.log10(np.maximum(blob(300.0, peak=1e-7), 1e-12))  # never reaches 1e-6
    est = np.log10(np.maximum(blob(300.0, peak=1e-5), 1e-12))  # the map still shows it
    row = metrics.scores_at(est, truth, GRID, 1e-6, np.array([[300.0, 300.0], [530.0, 300.0]]), np.array([5.0, 10.0]), 1800.0)
    assert row["region"] == "absent" and row["true_area_m2"] == 0 and row["true_patches"] == 0
    assert math.isnan(row["f1"]) and math.isnan(row["contour_mean_m"]) and math.isnan(row["coverage"])
    assert row["est_area_m2"] > 0  # what is left to notice: a stale region in the map
    assert row["sample_age_median_s"] == 10.0  # the sample placing the stale contour


def test_split_region_counts_its_patches_and_scores_both():
    truth = np.log10(blob(200.0, r=100.0) + blob(800.0, r=100.0))
    row = metrics.scores_at(truth, truth, GRID, 1e-6, np.empty((0, 2)), np.empty(0), 1800.0)
    assert row["region"] == "present" and row["true_patches"] == 2
    assert row["f1"] == 1.0 and row["contour_mean_m"] == 0.0 and row["coverage"] == 0.0


def test_recent_coverage_counts_only_young_samples():
    truth = np.log10(blob(500.0))
    line = metrics.contour_points(truth, GRID, -6.0, 5.0)
    age = np.full(len(line), 3600.0)
    old = metrics.scores_at(truth, truth, GRID, 1e-6, line, age, 1800.0)
    young = metrics.scores_at(truth, truth, GRID, 1e-6, line, age, 7200.0)
    assert old["coverage"] == 0.0 and young["coverage"] == 1.0


def test_reconstruction_forgets_samples_older_than_the_memory():
    xs, ys = np.meshgrid(np.arange(50.0, 1000.0, 100.0), np.arange(50.0, 600.0, 100.0))
    x, y = xs.ravel(), ys.ravel()
    high = np.log10(np.maximum(Field(GRID, blob(300.0)).at(x, y), 1e-12))
    t = np.zeros(x.size)
    sx, sy, sz, st = np.r_[x, x[:20]], np.r_[y, y[:20]], np.r_[high, np.full(20, -12.0)], np.r_[t, np.full(20, 5000.0)]
    static = metrics.reconstruct_at(5000.0, st, sx, sy, sz, GRID, -12.0, 1e-4, 0.0)
    forget = metrics.reconstruct_at(5000.0, st, sx, sy, sz, GRID, -12.0, 1e-4, 1e-4)  # memory 624 s
    assert np.count_nonzero(static >= -6) > 0 and np.count_nonzero(forget >= -6) == 0
    np.testing.assert_array_equal(static, metrics.reconstruct(sx, sy, sz, GRID, -12.0))


def test_timeline_scores_against_the_truth_at_t():
    scn = scenario.from_dict({"vehicles": [{"start": [50.0, 50.0], "level": 1e-6}],
                              "output": {"progress": False, "metrics_interval": 500.0}})
    fld = TwoFrames()
    assert truth_at(scn, fld, 500.0) is fld.frames[0] and truth_at(scn, fld, 1500.0) is fld.frames[1]
    rec = Recorder(1, 10)
    xs, ys = np.meshgrid(np.arange(5.0, 1000.0, 40.0), np.arange(5.0, 600.0, 40.0))
    c = fld.frames[0].at(xs.ravel(), ys.ravel())
    rec.record_samples((0.0, 0, x, y, max(v, 1e-12), v, 1e-6) for x, y, v in zip(xs.ravel(), ys.ravel(), c))
    tl = Timeline(scn, fld)
    assert tl.due(500.0) and tl.due(1500.0) and not tl.due(750.0)
    before, after = tl.rows(rec, 500.0)[0], tl.rows(rec, 1500.0)[0]
    assert before["f1"] > 0.95 and after["f1"] < 0.3  # the map stayed, the truth moved
    assert after["sample_age_median_s"] == 1500.0


def test_run_writes_metrics_over_time_and_settled_figures(tmp_path):
    scn = two(120, output={"progress": False, "metrics_interval": 30.0, "settle_hours": 0.0},
              sampling={"process_noise": 1e-5})
    res = sim.run(scn, small_field(), out=tmp_path / "r")
    with open(tmp_path / "r" / "metrics_over_time.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == metrics.TIME_COLUMNS
    assert [float(r["time_s"]) for r in rows] == [30, 30, 60, 60, 90, 90, 120, 120]
    f1 = np.loadtxt(tmp_path / "r" / "f1_over_time.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(f1[:, 1], [float(r["f1"]) for r in rows if float(r["level_kg_m3"]) == 1e-6], rtol=1e-5)
    lv = json.loads((tmp_path / "r" / "metrics.json").read_text())["levels"][0]
    mine = [float(r["f1"]) for r in rows if float(r["level_kg_m3"]) == lv["level"]]
    assert lv["settled_times"] == 4 and np.isclose(lv["f1_time_mean"], np.mean(mine), rtol=1e-5)
    assert np.isclose(lv["f1_worst"], min(mine), rtol=1e-5) and lv["f1"] == res.levels[0]["f1"]


def test_the_example_sweeps_vary_the_process_noise_and_flatten_the_figures_over_time():
    from pathlib import Path

    from nbtrack import campaign

    specs = campaign.plan(campaign.load_sweep("examples/sweep_veering_q.toml"), Path("unused"), Path("examples"))
    qs = sorted({s.scenario["sampling"]["process_noise"] for s in specs})
    assert qs == [0.0, 1e-6, 1e-5, 1e-4] and {s.scenario["plume"] for s in specs} == {"puff"}
    row = campaign.flatten_metrics({"levels": [{"level": 1e-7, "f1_time_mean": 0.9, "f1_worst": 0.8}]})
    assert row == {"f1_time_mean_1e-07": 0.9, "f1_worst_1e-07": 0.8}


def test_a_level_absent_at_the_end_is_reported_absent_in_metrics_json():
    scn = two(30, output={"progress": False}, vehicles=[{"start": [-800, 700], "level": 1e-6},
                                                        {"start": [-300, 1450], "level": 1e-2}])
    res = sim.run(scn, small_field())
    present, absent = res.levels
    assert present["region"] == "present" and 0 <= present["f1"] <= 1
    assert absent["region"] == "absent" and math.isnan(absent["f1"]) and math.isnan(absent["contour_mean_m"])


def test_each_level_forgets_at_its_own_q_in_the_maps_and_in_the_map_at_t():
    data = {"vehicles": [{"start": [50.0, 50.0], "level": 1e-7}, {"start": [150.0, 50.0], "level": 1e-6}],
            "output": {"progress": False, "metrics_interval": 500.0},
            "sampling": {"process_noise": 1e-5, "level_process_noise": [1e-4, 0.0]}}
    scn = scenario.from_dict(data)
    assert (scn.process_noise_of(1e-7), scn.process_noise_of(1e-6), scn.process_noise_of(None)) == (1e-4, 0.0, 1e-5)
    fld = TwoFrames()
    assert [v.map.process_noise for v in sim.loop.build_vehicles(scn, fld.frames[0])] == [1e-4, 0.0]
    rec = Recorder(2, 10)
    xs, ys = np.meshgrid(np.arange(5.0, 1000.0, 40.0), np.arange(5.0, 600.0, 40.0))
    c = fld.frames[0].at(xs.ravel(), ys.ravel())
    rec.record_samples((0.0, 0, x, y, max(v, 1e-12), v, 1e-6) for x, y, v in zip(xs.ravel(), ys.ravel(), c))
    tl = Timeline(scn, fld)
    rows = {r["level_kg_m3"]: r for r in tl.rows(rec, 1000.0)}  # memory at q = 1e-4: 624 s
    assert rows[1e-6]["est_area_m2"] > 0 and rows[1e-7]["est_area_m2"] == 0  # q = 0 keeps, 1e-4 forgot
    assert scenario.from_dict({**data, "sampling": {"process_noise": 1e-5, "level_process_noise": []}}).process_noise_of(1e-7) == 1e-5
    with pytest.raises(InputError, match="sampling.level_process_noise"):
        scenario.from_dict({**data, "sampling": {"level_process_noise": [0.0]}})
