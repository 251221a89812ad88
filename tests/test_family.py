"""The plume family (issue 20): seeded, every member closed, the classes occur, bad input refused."""

import math

import numpy as np
import pytest

from nbtrack.errors import InputError
from nbtrack.plume import family
from nbtrack.plume.family import CLASSES, LEVELS, FamilyRanges, parse_source


@pytest.fixture(scope="module")
def members():
    return [family(s) for s in range(len(CLASSES))]


def test_same_seed_same_plume_and_record():
    a, b = family(2), family(2)
    assert a.record == b.record
    assert np.array_equal(a.field.values, b.field.values)
    assert family(6).record != a.record


def test_every_member_closed_with_its_start_in_the_faint_tail(members):
    for m in members:
        assert all(m.field.level_region(lv).closed for lv in LEVELS)
        c = float(m.field.at(*m.record["start"]))
        assert 2.0 - 0.05 <= math.log10(LEVELS[0]) - math.log10(c) <= 4.0 + 0.05
        assert f"family seed {m.seed}" in m.field.description and m.record["rejections"] >= 0


def test_every_start_is_a_bounded_distance_from_every_level_and_the_mission_start_is_outside(members):
    from nbtrack.plume.family import MISSION_START_AREA, START_MARGIN_M

    lo, hi = FamilyRanges().start_distance_m
    for m in members:
        x, y = m.record["start"]
        d = [lv["start_distance_m"] for lv in m.record["levels"]]
        assert lo <= d[-1] <= hi and all(a <= d[-1] for a in d)  # the highest level's region is the farthest
        assert all(dist > 0 for dist in d)  # outside the plume
        g = m.field.grid
        assert min(x - g.xmin, g.xmax - x, y - g.ymin, g.ymax - y) >= START_MARGIN_M
        x0, x1, y0, y1 = MISSION_START_AREA
        assert float(m.field.at(x0, y0)) < LEVELS[0] and float(m.field.at(x1, y1)) < LEVELS[0]
        assert m.record["start_distance_range_m"] == [lo, hi]


def test_a_tighter_start_distance_is_kept():
    m = family(0, FamilyRanges(start_distance_m=(1500.0, 1800.0)))
    assert 1500.0 <= m.record["levels"][-1]["start_distance_m"] <= 1800.0


def test_the_classes_occur_and_meet_their_conditions(members):
    assert [m.klass for m in members] == list(CLASSES)
    by = {m.klass: m.record for m in members}
    assert 60.0 <= by["narrow"]["levels"][-1]["width_m"] <= 150.0
    assert by["long"]["levels"][0]["contour_m"] >= 15_000.0
    assert by["cliff"]["source_height"] <= 2.0 and by["cliff"]["cliff_decades"] >= 4.0
    assert by["broad"]["levels"][-1]["width_m"] > 150.0


def test_the_record_rebuilds_the_plume(members):
    from nbtrack.plume import GaussianPlume

    m = members[0]
    keys = ("source_x", "source_y", "source_height", "strength", "wind_speed", "wind_direction", "turn_rate",
            "stability")
    again = GaussianPlume(**{k: m.record[k] for k in keys}).field(m.field.grid)
    assert np.array_equal(again.values, m.field.values)


@pytest.mark.parametrize("seed", [-1, 1.5, "3", True])
def test_bad_seed(seed):
    with pytest.raises(InputError, match="seed"):
        family(seed)


@pytest.mark.parametrize("kw, name", [({"strength": (5.0, 1.0)}, "strength"),
                                      ({"stabilities": "G"}, "stabilities"),
                                      ({"start_decades": (2.0, float("nan"))}, "start_decades"),
                                      ({"start_distance_m": (-1.0, 2500.0)}, "start_distance_m"),
                                      ({"wind_direction": (0.0, 400.0)}, "wind_direction"),
                                      ({"wind_speed": {"A": (1.0, 2.0)}}, "wind_speed")])
def test_bad_ranges(kw, name):
    with pytest.raises(InputError, match=name):
        FamilyRanges(**kw)


def test_ranges_that_give_nothing_are_an_error():
    with pytest.raises(InputError, match="within 5 draws"):
        family(0, FamilyRanges(strength=(1e-5, 1e-5)), max_draws=5)  # never reaches 1e-5 kg m-3


def test_scenario_names_a_member():
    from nbtrack.scenario import from_dict, paper_scenario
    from nbtrack.sim.loop import load_field

    assert parse_source("family:12") == 12 and parse_source("default") is None
    with pytest.raises(InputError, match="family:SEED"):
        parse_source("family:-3")
    scn = paper_scenario().model_copy(update={"plume": "family:2"})
    assert np.array_equal(load_field(scn).values, family(2).field.values)
    with pytest.raises(InputError, match="family:SEED"):
        from_dict({**paper_scenario().model_dump(mode="json"), "plume": "family:x"})


def test_cli_plume_family(capsys):
    from nbtrack.cli import main

    assert main(["plume", "--family", "2"]) == 0
    out = capsys.readouterr().out
    assert "class cliff" in out and out.count(": closed") == 3


def test_a_sweep_varies_family_plumes_generated_on_the_workers(tmp_path):
    from nbtrack.campaign import load_sweep, plan, plume_bytes

    f = tmp_path / "s.toml"
    f.write_text('name = "f"\nstrategies = ["track"]\nseeds = [1]\n[vary]\nplume = ["family:1", "family:2"]\n')
    specs = plan(load_sweep(f), tmp_path / "out")
    assert [s.scenario["plume"] for s in specs] == ["family:1", "family:2"]
    assert all(plume_bytes(s) is None for s in specs)


def test_the_benchmark_refuses_held_out_seeds_without_final():
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_family.py"
    out = subprocess.run([sys.executable, str(bench), "--seeds", "1550"], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "--final" in out.stderr and "1500-1599" in out.stderr
    spec = importlib.util.spec_from_file_location("bench_family", bench)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.check_protocol([1550, 1599], final=True)
    mod.check_protocol([3, 1050, 1150, 1250, 1350, 1450], final=False)  # the spent held-out sets are tuning cases
    with pytest.raises(InputError, match="1500-1599"):
        mod.check_protocol([1500], final=False)
