"""Campaigns: sweep files, planning, a real (tiny) sweep on a local Dask cluster, and the report."""

import json
import math
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
pd = pytest.importorskip("pandas")

from nbtrack import campaign  # noqa: E402
from nbtrack.cli import main  # noqa: E402
from nbtrack.errors import InputError  # noqa: E402
from nbtrack.report import report, t_interval  # noqa: E402


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, field", [
    ('strategies = ["paper", "nope"]', "strategies"),
    ("seeds = 0", "seeds"),
    ("colour = 1", "colour"),
    ('[vary]\n"sampling.action_range" = []', "vary"),
    ("seeds = [1, 1]", "seeds"),
])
def test_bad_sweep_files_name_the_field(tmp_path, text, field):
    with pytest.raises(InputError) as err:
        campaign.load_sweep(write(tmp_path, text))
    assert err.value.field == field


def test_a_bad_scenario_field_is_caught_before_anything_runs(tmp_path):
    sweep = campaign.load_sweep(write(tmp_path, '[vary]\n"sampling.action_rnge" = [60.0]'))
    with pytest.raises(InputError) as err:
        campaign.plan(sweep, tmp_path / "out")
    assert err.value.field == "sampling.action_rnge"
    sweep = campaign.load_sweep(write(tmp_path, '[set]\n"control.horizon" = -1'))
    with pytest.raises(InputError, match="control.horizon"):
        campaign.plan(sweep, tmp_path / "out")


def test_plan_is_the_cross_product_with_stable_distinct_ids(tmp_path):
    text = 'strategies = ["paper", "random"]\nseeds = 3\n[set]\nduration = 60.0\n[vary]\n"sampling.action_range" = [60.0, 90.0]\n'
    specs = campaign.plan(campaign.load_sweep(write(tmp_path, text)), tmp_path)
    assert len(specs) == 2 * 3 * 2 and len({s.run_id for s in specs}) == 12
    s = specs[0]
    assert s.scenario["sampling"]["action_range"] == 60.0 and s.scenario["duration"] == 60.0
    assert s.params == {"scenario": "paper", "strategy": "paper", "seed": 1, "sampling.action_range": 60.0}
    assert [x.run_id for x in campaign.plan(campaign.load_sweep(write(tmp_path, text)), tmp_path)] == \
        [x.run_id for x in specs]  # same sweep, same ids
    changed = campaign.plan(campaign.load_sweep(write(tmp_path, text.replace("60.0\n[vary]", "61.0\n[vary]"))),
                            tmp_path)
    assert not {x.run_id for x in changed} & {x.run_id for x in specs}  # another setting, other runs


def test_flatten_metrics_names_levels_and_nested_tables():
    row = campaign.flatten_metrics({"levels": [{"level": 1e-7, "f1": 0.5}, {"level": 2.5e-7, "f1": None}],
                                    "mpc": {"median_ms": 1.0}, "warnings": ["a", "b"], "samples": 3})
    assert row == {"f1_1e-07": 0.5, "f1_2.5e-07": None, "mpc_median_ms": 1.0, "warnings": "a; b", "samples": 3}


def test_t_interval():
    iv = t_interval([1.0, 2.0, 3.0, float("nan")])
    assert iv.n == 3 and iv.mean == pytest.approx(2.0)
    assert iv.half == pytest.approx(4.302653 / math.sqrt(3), rel=1e-5)  # t(0.975, 2) * s / sqrt(n)
    assert t_interval([]).n == 0 and math.isnan(t_interval([5.0]).half)


def test_tiny_sweep_on_dask_records_failures_and_skips_existing_runs(tmp_path, capsys):
    text = ('name = "tiny"\nstrategies = ["paper"]\nseeds = [1]\n[set]\nduration = 60.0\n'
            '"control.formulation" = "fast"\n[vary]\nplume = ["default", "missing.nc"]\n')
    path, out = write(tmp_path, text), tmp_path / "camp"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 2
    good, bad = table.iloc[0], table.iloc[1]
    assert good["status"] == "ok" and good["steps"] == 60 and "f1_1e-07" in table.columns
    assert bad["status"] == "failed" and "missing.nc" in bad["error"]
    folder = Path(good["folder"])
    assert (folder / "metrics.json").is_file() and (folder / "f1_over_time.csv").is_file()
    assert json.loads((folder / "row.json").read_text())["status"] == "ok"
    assert (Path(bad["folder"]) / "error.txt").is_file()

    capsys.readouterr()
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    assert "1 already done, 1 to run" in capsys.readouterr().out  # the failed run is retried

    text_out, written = report(out / "results.csv")
    assert "| paper | default | 1e-07 | 1 |" in text_out  # grouped by the varied plume
    assert "1 failed run(s)" in text_out
    assert all(p.is_file() for p in written) and len(written) == 3
