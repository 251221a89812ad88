"""Errors cross process boundaries whole: a bad input found in a campaign worker reaches the caller
as the same InputError (field, value, allowed, source), not as a broken pool."""

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest

from nbtrack.errors import InputError, OutputError


def _raise_input_error(value):
    raise InputError("control.horizon", value, "an integer in [1, 50]", "scenario.toml")


@pytest.mark.parametrize("err", [InputError("units", "ppm", "a mass concentration", None),
                                 InputError("cell", 0.0, "a cell size > 0 m", "plume.nc"),
                                 OutputError("/no/such/dir", "not writable")])
def test_errors_pickle_round_trip_with_their_fields(err):
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and str(back) == str(err) and vars(back) == vars(err)


def test_input_error_raised_in_a_worker_process_reaches_the_caller():
    with ProcessPoolExecutor(max_workers=1) as pool:
        with pytest.raises(InputError) as info:
            pool.submit(_raise_input_error, 99).result()
    assert info.value.field == "control.horizon" and info.value.value == 99
    assert "scenario.toml: control.horizon = 99" in str(info.value)
