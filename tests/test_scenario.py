"""Scenario validation: clear errors naming the field; TOML round trip."""

import pytest

from nbtrack import scenario
from nbtrack.errors import InputError


def base() -> dict:
    return {"vehicles": [{"start": [100.0, 100.0], "level": 1e-7}, {"start": [160.0, 100.0], "level": 1e-6}]}


def test_defaults_are_the_papers():
    s = scenario.from_dict(base())
    assert s.duration == 23400 and s.steps == 23400
    c, p = s.control, s.sampling
    assert (c.horizon, c.n_gamma, c.d_com, c.d_col, c.q_z, c.q_delta, c.q_u, c.n_max) == (5, 8, 3000, 20, 10, 6000, 0.1, 3)
    assert (c.v_max, c.a_max, c.sample_time) == (10, 3, 1)
    assert (p.action_range, p.impact_range, p.n_candidates, p.lifetime, p.correlation, p.noise_variance, p.dwell) == (
        90, 90, 6, 25, 0.1, 1e-4, 1)
    assert s.comm_range == 4000 and s.levels == (1e-7, 1e-6)


def test_toml_round_trip_is_identical(tmp_path):
    s = scenario.from_dict({**base(), "seed": 7, "control": {"formulation": "fast"}})
    path = tmp_path / "s.toml"
    path.write_text(scenario.dumps(s))
    assert scenario.load(path) == s


@pytest.mark.parametrize(
    "change, field",
    [
        ({"sampling": {"action_rang": 90}}, "sampling.action_rang"),
        ({"control": {"horizon": 0}}, "control.horizon"),
        ({"control": {"horizon": "five"}}, "control.horizon"),
        ({"control": {"d_col": 3000.0}}, "control.d_col"),
        ({"sampling": {"correlation": 1.5}}, "sampling.correlation"),
        ({"vehicles": []}, "vehicles"),
        ({"vehicles": [{"start": [0, 0], "level": -1}]}, "vehicles[0].level"),
        ({"duration": -5}, "duration"),
        ({"comm_range": 1000.0}, "control.d_com"),
        ({"speling": 1}, "speling"),
    ],
)
def test_bad_fields_name_the_field(change, field):
    with pytest.raises(InputError) as info:
        scenario.from_dict({**base(), **change})
    assert info.value.field == field
    assert field in str(info.value)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(InputError, match="readable"):
        scenario.load(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = = 3")
    with pytest.raises(InputError, match="valid TOML"):
        scenario.load(bad)


def test_replace_validates():
    s = scenario.from_dict(base())
    assert s.replace(seed=3).seed == 3
    with pytest.raises(InputError):
        s.replace(seed=-1)
