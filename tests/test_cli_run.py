"""The mission commands end to end on a tiny field: run, scenario --dump, animate."""

import json

import numpy as np

from nbtrack import cli, scenario
from nbtrack.grid import Grid
from nbtrack.plume import Field, write_field


def test_run_scenario_dump_and_animate(tmp_path, capsys):
    g = Grid.from_extent(0, 2000, 0, 2000, 20.0)
    xx, yy = np.meshgrid(g.x, g.y)
    write_field(Field(g, 1e-5 * np.exp(-((xx - 1000) ** 2 + (yy - 1000) ** 2) / 400**2)), tmp_path / "f.nc")
    scn = scenario.from_dict({"vehicles": [{"start": [100, 100], "level": 1e-6}], "seed": 5})
    (tmp_path / "s.toml").write_text(scenario.dumps(scn))
    out = tmp_path / "run"
    assert cli.main(["run", str(tmp_path / "s.toml"), "--plume", str(tmp_path / "f.nc"), "--hours", "0.02",
                     "--seed", "9", "--out", str(out), "--quiet"]) == 0
    assert "F1" in capsys.readouterr().out
    resolved = scenario.load(out / "config.toml")
    assert resolved.seed == 9 and resolved.duration == 72 and resolved.plume == str(tmp_path / "f.nc")
    assert json.loads((out / "metrics.json").read_text())["steps"] == 72
    assert cli.main(["animate", str(out), "--frames", "3"]) == 0
    assert (out / "animation.gif").read_bytes()[:3] == b"GIF"
    capsys.readouterr()
    assert cli.main(["scenario", "--dump"]) == 0
    dumped = capsys.readouterr().out
    assert scenario.from_dict(__import__("tomllib").loads(dumped)) == scenario.paper_scenario()


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    (tmp_path / "bad.toml").write_text('[[vehicles]]\nstart = [0, 0]\nlevel = 1e-6\n[control]\nhorizon = 0\n')
    assert cli.main(["run", str(tmp_path / "bad.toml"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "control.horizon" in err and "Traceback" not in err
    assert cli.main(["animate", str(tmp_path)]) == 2


def test_help_of_every_command(capsys):
    import pytest

    for argv in ([], ["plume"], ["run"], ["scenario"], ["animate"], ["milp-export"], ["ablate"], ["sweep"],
                 ["report"]):
        with pytest.raises(SystemExit) as info:
            cli.main([*argv, "--help"])
        assert info.value.code == 0
        assert "usage: nbtrack" in capsys.readouterr().out
