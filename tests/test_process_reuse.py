"""A worker process flies run after run (campaigns, issue 19): the controller models built once per
process are shared, and a run's results must not depend on what ran before it in the process."""

from pathlib import Path

import pytest

from nbtrack import campaign, scenario, sim
from nbtrack.control import DistributedMPC
from nbtrack.plume import default_plume


def _scenario(seed: int, strategy: str, minutes: float = 1.0) -> scenario.Scenario:
    base = scenario.paper_scenario()
    return base.replace(duration=minutes * 60, seed=seed, output={"progress": False},
                        sampling={**base.sampling.model_dump(), "strategy": strategy},
                        control={**base.control.model_dump(), "cold_start_steps": 40})


def _csvs(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in ("samples.csv", "trajectories.csv")}


def test_a_run_is_the_same_whatever_ran_before_it_in_the_process(tmp_path):
    field = default_plume()
    first = tmp_path / "first"
    sim.run(_scenario(1, "track-escort"), field, out=first, progress=False)
    # other runs on the same (shared) models: another seed and strategy, a longer flight
    sim.run(_scenario(2, "paper", minutes=1.5), field, out=tmp_path / "other", progress=False)
    again = tmp_path / "again"
    sim.run(_scenario(1, "track-escort"), field, out=again, progress=False)
    assert _csvs(first) == _csvs(again)


def test_controllers_of_equal_parameters_share_their_models():
    scn = _scenario(1, "paper")
    params = sim.loop.mpc_params(scn, default_plume())
    assert DistributedMPC(params).models is DistributedMPC(params).models
    other = sim.loop.mpc_params(scn.replace(control={**scn.control.model_dump(), "horizon": 4}), default_plume())
    assert DistributedMPC(other).models is not DistributedMPC(params).models


def test_the_worker_function_gives_the_same_row_after_other_runs(tmp_path):
    sweep = campaign.SweepFile(strategies=("paper",), seeds=(3,), set={"duration": 60.0})
    spec = campaign.plan(sweep, tmp_path / "out")[0]
    row1, blob1 = campaign.execute(spec)
    sim.run(_scenario(4, "lawnmower"), default_plume(), progress=False)
    row2, blob2 = campaign.execute(spec)
    assert row1["status"] == row2["status"] == "ok"
    a, b = tmp_path / "a", tmp_path / "b"
    campaign.unpack(blob1, a)
    campaign.unpack(blob2, b)
    assert _csvs(a) == _csvs(b)
    varying = {"campaign_wall_s", "wall_s", "realtime_factor"}
    assert {k: v for k, v in row1.items() if k not in varying and "ms" not in k} == \
        {k: v for k, v in row2.items() if k not in varying and "ms" not in k}


def test_runs_share_one_read_only_default_plume():
    scn = _scenario(1, "paper")
    first, second = sim.loop.load_field(scn), sim.loop.load_field(scn)
    assert first is second
    assert not first.values.flags.writeable
    made = default_plume()
    assert made is not first and (made.values == first.values).all() and made.grid == first.grid


def test_a_run_flies_with_one_blas_thread_and_gives_the_process_its_threads_back(monkeypatch):
    import threadpoolctl

    from nbtrack.sim import timeline

    def blas_threads():
        return {i["filepath"]: i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"}

    if not blas_threads():
        pytest.skip("no BLAS library that threadpoolctl can limit")
    during = []
    original = timeline.Timeline.rows

    def rows(self, *args, **kwargs):  # the in-run metrics: a reconstruction's LAPACK calls
        during.append(blas_threads())
        return original(self, *args, **kwargs)

    monkeypatch.setattr(timeline.Timeline, "rows", rows)
    scn = _scenario(1, "paper", minutes=0.5)
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):  # as a 2-core machine has by default
        before = blas_threads()
        sim.run(scn.replace(output={**scn.output.model_dump(), "metrics_interval": 10.0}), default_plume(),
                progress=False)
        after = blas_threads()
    assert before and set(before.values()) == {2} and during
    assert all(d == {k: 1 for k in before} for d in during)
    assert after == before
