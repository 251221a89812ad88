"""Hostile but realistic input to every command (issue 18): each gets one line on stderr and a
clear exit status, never a traceback, and nothing the user asked for is lost silently.

Each row of CASES is (command line, files to create, expected exit status, text the error line
must contain). ``{tmp}`` in arguments and file names is the test's temporary folder.
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from nbtrack import cli
from nbtrack.plume import write_field
from test_sim import small_field

TWO = ('duration = 20.0\n[output]\nprogress = false\n[[vehicles]]\nstart = [-800.0, 700.0]\nlevel = 1e-6\n'
       '[[vehicles]]\nstart = [-300.0, 1450.0]\nlevel = 1e-5\n')
STATE = {"vehicles": [{"x": 500.0, "y": 500.0, "vx": 0.0, "vy": 0.0, "target": [600.0, 500.0]}]}
NOT_UTF8 = b"name = \"caf\xe9\"\n"

CASES = [
    # --- run: the scenario ---------------------------------------------------------------
    (["run", "{tmp}/s.toml"], {"s.toml": NOT_UTF8}, 2, "UTF-8"),
    (["run", "{tmp}/s.toml"], {"s.toml": TWO + "[control]\nhorizon = true\n"}, 2, "control.horizon"),
    (["run", "{tmp}/s.toml"], {"s.toml": TWO + "[control]\nv_max = \"10\"\n"}, 2, "control.v_max"),
    (["run", "{tmp}/s.toml"], {"s.toml": TWO + "[control]\nv_max = 5000.0\n"}, 2, "control.v_max = 5000.0"),
    (["run", "{tmp}/s.toml"], {"s.toml": TWO + "[sampling]\nnoise_variance = 0.0\n"}, 2, "sampling.noise_variance"),
    (["run", "{tmp}/s.toml"], {"s.toml": 'name = "../escape"\n' + TWO}, 2, "name"),
    (["run", "{tmp}/s.toml"], {"s.toml": TWO.replace("20.0", "1e9")}, 2, "duration"),
    (["run", "{tmp}/s.toml"], {"s.toml": TWO + "[plume_options]\nheight = -1.0\n"}, 2, "plume_options.height"),
    (["run", "{tmp}/s.toml"], {"s.toml": "x" * 20_000_001}, 2, "at most 10 MB"),
    (["run", "{tmp}/missing.toml"], {}, 2, "scenario file"),
    # --- run: where the results go --------------------------------------------------------
    (["run", "{tmp}/s.toml", "--plume", "{tmp}/hill.nc", "--out", "{tmp}/file"], {"s.toml": TWO, "file": "x"}, 2,
     "--out"),
    (["run", "{tmp}/s.toml", "--plume", "{tmp}/hill.nc", "--out", "{tmp}/full"], {"s.toml": TWO, "full/old": "x"},
     2, "--force"),
    (["run", "{tmp}/s.toml", "--plume", "{tmp}/hill.nc", "--out", "/proc/nbtrack-results"], {"s.toml": TWO}, 2,
     "cannot write"),
    (["run", "--resume", "{tmp}/nothing"], {}, 2, "--resume"),
    (["run", "--resume", "{tmp}/r", "--seed", "3"], {}, 2, "--seed"),
    # --- plume --------------------------------------------------------------------------------
    (["plume", "--png", "{tmp}/adir"], {"adir/x": "x"}, 2, "--png"),
    (["plume", "--png", "{tmp}/picture.txt"], {}, 2, ".png"),
    (["plume", "--out", "{tmp}/nowhere/f.nc"], {}, 2, "existing folder"),
    (["plume", "{tmp}/bytes.nc"], {"bytes.nc": b"\x00\x01garbage"}, 2, "NetCDF"),
    # --- milp-export ---------------------------------------------------------------------------
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/nowhere/step.mps"], {"state.json": json.dumps(STATE)}, 2,
     "existing folder"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/adir"], {"state.json": json.dumps(STATE), "adir/x": "x"}, 2,
     "--out"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/step.txt"], {"state.json": json.dumps(STATE)}, 2, ".mps"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/s.mps"],
     {"state.json": json.dumps({"vehicles": [{**STATE["vehicles"][0], "x": "500"}]})}, 2, "vehicles[0].x"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/s.mps"],
     {"state.json": json.dumps({"vehicles": [{"x": {"y": 1}}]})}, 2, "vehicles[0]"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/s.mps"],
     {"state.json": json.dumps({**STATE, "params": {"horizon": 1000000}})}, 2, "horizon"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/s.mps"],
     {"state.json": json.dumps({**STATE, "params": [1, 2]})}, 2, "params"),
    (["milp-export", "{tmp}/state.json", "--out", "{tmp}/s.mps"], {"state.json": NOT_UTF8}, 2, "UTF-8"),
    # --- sweep -----------------------------------------------------------------------------------
    (["sweep", "{tmp}/w.toml", "--dry-run"], {"w.toml": 'name = "../../x"\n'}, 2, "name"),
    (["sweep", "{tmp}/w.toml", "--dry-run"], {"w.toml": 'name = ""\n'}, 2, "name"),
    (["sweep", "{tmp}/w.toml", "--dry-run"], {"w.toml": "seeds = 100000000\n"}, 2, "at most 10000 seeds"),
    (["sweep", "{tmp}/w.toml", "--dry-run"], {"w.toml": "[set]\ncontrol = { horizon = 3 }\n"}, 2, "set"),
    (["sweep", "{tmp}/w.toml", "--dry-run"], {"w.toml": '[vary]\n"control.horizon" = 3\n'}, 2, "vary"),
    (["sweep", "{tmp}/w.toml", "--dry-run"], {"w.toml": NOT_UTF8}, 2, "UTF-8"),
    # --- report ----------------------------------------------------------------------------------
    (["report", "{tmp}/results.csv"], {"results.csv": ""}, 2, "table"),
    (["report", "{tmp}/results.csv"], {"results.csv": NOT_UTF8}, 2, "table"),
    (["report", "{tmp}/results.csv"], {"results.csv": "status,strategy,scenario,run_id,seed\nok,paper,p,a,1\n"}, 2,
     "order"),
    (["report", "{tmp}/results.csv"], {"results.csv": 'run_id,scenario,strategy,seed,status\nx1,paper,"pap'}, 2, "table"),
    # --- animate ---------------------------------------------------------------------------------
    (["animate", "{tmp}/empty"], {"empty/x": "x"}, 2, "results folder"),
]


def _materialise(tmp: Path, files: dict) -> None:
    write_field(small_field(), tmp / "hill.nc")
    for name, content in files.items():
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())


@pytest.mark.parametrize("argv, files, status, text", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_hostile_input_gets_one_line_and_a_clear_status(tmp_path, capsys, argv, files, status, text):
    _materialise(tmp_path, files)
    args = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    t0 = time.perf_counter()
    assert cli.main(args) == status
    assert time.perf_counter() - t0 < 30  # limits are checked before anything costly
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0] and text in err[0], err
    assert len(err[0]) < 1000  # a huge value is never echoed whole


def test_animate_refuses_a_damaged_results_folder(tmp_path, capsys):
    scn = tmp_path / "s.toml"
    _materialise(tmp_path, {"s.toml": TWO})
    assert cli.main(["run", str(scn), "--plume", str(tmp_path / "hill.nc"), "--out", str(tmp_path / "r"),
                     "--quiet"]) == 0
    capsys.readouterr()
    for name, damage in (("trajectories.csv", "time_s,vehicle\n1,2,three\n"), ("reconstruction.nc", "not netcdf")):
        bad = tmp_path / f"bad-{name}"
        bad.mkdir()
        for f in ("config.toml", "samples.csv", "trajectories.csv", "reconstruction.nc"):
            (bad / f).write_bytes((tmp_path / "r" / f).read_bytes())
        (bad / name).write_text(damage)
        assert cli.main(["animate", str(bad)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and name in err[0]


def test_a_reused_out_is_refused_and_force_replaces_it_whole(tmp_path, capsys):
    _materialise(tmp_path, {"s.toml": TWO, "t.toml": TWO.replace("duration = 20.0", "duration = 20.0\nseed = 7")})
    base = ["--plume", str(tmp_path / "hill.nc"), "--out", str(tmp_path / "x"), "--quiet"]
    scn = ["s.toml", "t.toml"]
    toml = [str(tmp_path / s) for s in scn]
    assert cli.main(["run", toml[0], *base]) == 0
    first = (tmp_path / "x" / "samples.csv").read_bytes()
    assert cli.main(["run", toml[1], *base]) == 2  # refused: nothing overwritten or mixed
    assert (tmp_path / "x" / "samples.csv").read_bytes() == first
    assert cli.main(["run", toml[1], *base, "--force"]) == 0
    assert "seed = 7" in (tmp_path / "x" / "config.toml").read_text()
    assert not (tmp_path / "x.partial").exists()


def test_a_closed_pipe_is_quiet(tmp_path):
    code = "from nbtrack.cli import main; import sys; sys.exit(main(['plume']))"
    proc = subprocess.run(f"{sys.executable} -c \"{code}\" | head -c 10", shell=True, capture_output=True,
                          text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


def test_strict_types_reject_coercions():
    from nbtrack import scenario
    from nbtrack.errors import InputError

    base = {"vehicles": [{"start": [0.0, 0.0], "level": 1e-7}]}
    for change in ({"seed": True}, {"seed": "1"}, {"duration": "60"}, {"vehicles": [{"start": ["0", 0], "level": 1e-7}]},
                   {"output": {"progress": 1}}):
        with pytest.raises(InputError):
            scenario.from_dict({**base, **change})
    assert scenario.from_dict({**base, "duration": 60}).duration == 60.0  # an integer is a valid number


def test_a_thousand_vehicles_validate_fast_and_more_are_refused_at_once():
    from nbtrack import scenario
    from nbtrack.errors import InputError

    xs = np.arange(1000) * 30.0
    team = [{"start": [float(x), 0.0], "level": 1e-7} for x in xs]
    t0 = time.perf_counter()
    assert len(scenario.from_dict({"vehicles": team}).vehicles) == 1000
    with pytest.raises(InputError, match="at most 1000"):
        scenario.from_dict({"vehicles": team * 1000})
    assert time.perf_counter() - t0 < 10
