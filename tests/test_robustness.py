"""Issue 9: validation, solver faults, vehicle loss, lost messages, checkpoints and resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from nbtrack import cli, scenario, sim
from nbtrack.control import formulation
from nbtrack.control.highs import SolveResult
from nbtrack.errors import InputError
from nbtrack.plume import Field, write_field
from nbtrack.sim import checkpoint, faults, folder
from test_sim import small_field

#: metrics that measure wall time, not the run: allowed to differ between two identical runs
WALL_FIELDS = {"wall_s", "realtime_factor"}
TIMING_FIELDS = {"median_ms", "p95_ms", "p99_ms", "max_ms"}


def two(seconds=120, formulation_="fast", **kw) -> scenario.Scenario:
    """Two vehicles ~900 m apart in the small field, the fast MILP (cheap, mostly uncoupled steps).

    A solve that hits its wall-clock time limit depends on the machine's load, so runs compared
    for identity get a generous limit (30 s) and uncoupled, cheap steps.
    """
    data = {
        "duration": seconds, "seed": 5,
        "vehicles": [{"start": [-800, 700], "level": 1e-6}, {"start": [-300, 1450], "level": 1e-5}],
        "control": {"formulation": formulation_, "time_limit": 30.0, "cold_start_steps": 10},
        "output": {"progress": False}, **kw,
    }
    return scenario.from_dict(data)


def ckpt(out: Path) -> Path:
    """The checkpoint of an unfinished run into ``out`` (it lives in ``OUT.partial``)."""
    return folder.work_folder(out) / checkpoint.FILENAME


def same_metrics(a: dict, b: dict) -> None:
    """Equal metrics except wall-time figures."""
    a, b = dict(a), dict(b)
    for key in WALL_FIELDS:
        a.pop(key), b.pop(key)
    ma, mb = a.pop("mpc"), b.pop("mpc")
    assert {k: v for k, v in ma.items() if k not in TIMING_FIELDS} == {k: v for k, v in mb.items() if k not in TIMING_FIELDS}
    np.testing.assert_equal(a, b)  # NaN (e.g. no time after output.settle_hours yet) equals NaN


def same_folders(x: Path, y: Path) -> None:
    for name in ("samples.csv", "trajectories.csv", "faults.json", "config.toml", "metrics_over_time.csv",
                 "f1_over_time.csv"):
        assert (x / name).read_bytes() == (y / name).read_bytes(), name
    same_metrics(json.loads((x / "metrics.json").read_text()), json.loads((y / "metrics.json").read_text()))


# --- 1. validation -------------------------------------------------------------------
def base() -> dict:
    return {"vehicles": [{"start": [100.0, 100.0], "level": 1e-7}, {"start": [160.0, 100.0], "level": 1e-6}]}


@pytest.mark.parametrize("change, field", [
    ({"duration": float("inf")}, "duration"),
    ({"seed": 1.5}, "seed"),
    ({"comm_range": float("nan")}, "comm_range"),
    ({"name": "../escape"}, "name"),
    ({"sampling": {"strategy": "nope"}}, "sampling.strategy"),
    ({"sampling": {"dwell": 25.0}}, "sampling.dwell"),
    ({"control": {"formulation": "gurobi"}}, "control.formulation"),
    ({"control": {"d_col": 3500.0}}, "control.d_col"),
    ({"vehicles": [{"start": [0, 0], "level": 1e-13}]}, "vehicles[0].level"),
    ({"vehicles": [{"start": [0, 0], "level": 1e-6}, {"start": [5, 0], "level": 1e-6}]}, "vehicles[1].start"),
    ({"vehicles": [{"start": [0, 0, 0], "level": 1e-6}]}, "vehicles[0].start"),
    ({"output": {"snapshot_hours": [-1.0]}}, "output.snapshot_hours[0]"),
    ({"output": {"metrics_interval": 0.5}}, "output.metrics_interval"),
    ({"output": {"checkpoint_minutes": -1}}, "output.checkpoint_minutes"),
    ({"faults": {"message_drop": 1.0}}, "faults.message_drop"),
    ({"faults": {"vehicle_loss": [{"vehicle": 2, "at": 10}]}}, "faults.vehicle_loss[0].vehicle"),
    ({"faults": {"vehicle_loss": [{"vehicle": 0, "at": 10}, {"vehicle": 0, "at": 20}]}},
     "faults.vehicle_loss[1].vehicle"),
    ({"faults": {"vehicle_loss": [{"vehicle": 0, "when": 10}]}}, "faults.vehicle_loss[0].at"),
    ({"faults": {"outages": [{"start": 50, "end": 10}]}}, "faults.outages[0].end"),
    ({"faults": {"outages": [{"start": 0, "end": 10, "vehicles": [7]}]}}, "faults.outages[0].vehicles"),
])
def test_bad_scenarios_name_field_value_and_allowed(change, field):
    with pytest.raises(InputError) as info:
        scenario.from_dict({**base(), **change})
    assert info.value.field == field
    assert field in str(info.value) and "expected" in str(info.value)


def test_cli_bad_input_exit_2_one_line_and_debug_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[vehicles]]\nstart = [0.0, 0.0]\nlevel = 1e-6\n[control]\nd_col = 5000.0\n')
    assert cli.main(["run", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "control.d_col" in err[0] and "Traceback" not in err[0]
    with pytest.raises(InputError):
        cli.main(["--debug", "run", str(bad)])
    # a start outside the plume's area (sim.loop.check_fits), from the CLI
    hill = tmp_path / "hill.nc"
    write_field(small_field(), hill)
    far = tmp_path / "far.toml"
    far.write_text('duration = 5.0\n[[vehicles]]\nstart = [9000.0, 9000.0]\nlevel = 1e-6\n')
    assert cli.main(["run", str(far), "--plume", str(hill), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "vehicles[0].start" in capsys.readouterr().err


# --- 2. solver faults ---------------------------------------------------------------------
def test_time_limit_too_small_brakes_every_step_and_is_logged(tmp_path):
    res = sim.run(two(6, control={"time_limit": 1e-9, "formulation": "paper"}), small_field(),
                  out=tmp_path / "r")
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    # HiGHS may still return an incumbent found before its first time check: not a fallback
    assert m["steps"] == 6 and m["mpc"]["solves"] == 12 and 1 <= m["mpc"]["fallbacks"] <= 12
    log = json.loads((tmp_path / "r" / "faults.json").read_text())
    assert log["fallbacks"] == m["mpc"]["fallbacks"] == len(log["fallback_log"])
    assert all(e["reason"] in ("brake (time_limit)", "shifted plan (time_limit)") for e in log["fallback_log"])
    first = log["fallback_log"][0]
    assert np.shape(first["state"]) == (2, 4) and np.shape(first["targets"]) == (2, 2)
    assert res.metrics["min_pair_distance_m"] >= 20


def test_impossible_state_falls_back_and_the_run_goes_on():
    m = sim.Mission(two(30), small_field())
    m.vehicles[0].state[2:] = [45.0, 0.0]  # 4.5 v_max: no admissible plan exists
    for _ in range(5):
        m.step()
    reasons = [e["reason"] for e in m.record.fallback_log if e["vehicle"] == 0]
    assert reasons and reasons[0].startswith("brake")
    assert np.hypot(*m.state[0, 2:]) < 45.0 - 4 * 2.9  # braked within the limits, step after step
    assert m.record.done == 5


def test_failed_solve_uses_the_shifted_plan_then_brakes(monkeypatch):
    m = sim.Mission(two(60, formulation_="paper"), small_field())
    for _ in range(3):
        m.step()
    original = formulation.PaperFormulation.solve

    def failing(self, states, targets, own=0):
        return SolveResult("error: injected", False, float("nan"), None, 0.0), None

    monkeypatch.setattr(formulation.PaperFormulation, "solve", failing)
    for _ in range(6):
        m.step()
    monkeypatch.setattr(formulation.PaperFormulation, "solve", original)
    m.step()
    reasons = [e["reason"] for e in m.record.fallback_log if e["vehicle"] == 0]
    n = m.scenario.control.horizon
    assert reasons[: n - 1] == ["shifted plan (error: injected)"] * (n - 1)
    assert reasons[n - 1:] == ["brake (error: injected)"] * (6 - n + 1)
    assert m.record.fallbacks == 12 and m.record.done == 10


# --- 3. vehicle loss and communication faults ----------------------------------------------
def test_vehicle_loss_without_reassignment(tmp_path):
    scn = two(90, faults={"vehicle_loss": [{"vehicle": 1, "at": 30}]})
    res = sim.run(scn, small_field(), out=tmp_path / "r")
    rec = res.record
    assert np.isnan(rec.trajectory[30:90, 1]).all() and np.isfinite(rec.trajectory[:30, 1, :6]).all()
    assert all(r[0] < 30 for r in rec.samples if r[1] == 1)
    assert any(r[0] > 30 for r in rec.samples if r[1] == 0)
    assert all(r[6] == 1e-6 for r in rec.samples if r[1] == 0)
    assert len(rec.solve_seconds) == 2 * 30 + 60  # the lost vehicle solves nothing
    ev = json.loads((tmp_path / "r" / "faults.json").read_text())["events"]
    assert ev == [{"t": 30.0, "event": "vehicle_lost", "vehicle": 1, "position": ev[0]["position"],
                   "level": 1e-5, "reassigned_to": None}]
    assert res.metrics["faults"]["vehicles_lost"] == 1
    assert rec.connected[:90].all()  # one vehicle left: trivially connected


def test_vehicle_loss_with_reassignment_hands_the_level_over():
    scn = two(90, faults={"vehicle_loss": [{"vehicle": 1, "at": 30, "reassign": True}]})
    rec = sim.run(scn, small_field()).record
    levels = {r[6] for r in rec.samples if r[1] == 0 and r[0] > 30}
    assert levels == {1e-5}
    assert rec.events[0]["reassigned_to"] == 0 and rec.events[0]["taker_previous_level"] == 1e-6


def test_taker_is_the_nearest_spare():
    pos = np.array([[0.0, 0.0], [100.0, 0.0], [300.0, 0.0], [50.0, 0.0]])
    alive = np.array([True, True, False, True])
    levels = np.array([1e-6, 1e-6, 1e-5, 1e-7])
    assert faults.pick_taker(2, pos, alive, levels) == 1  # 3 is nearer, but the only 1e-7 tracker
    assert faults.pick_taker(2, pos, alive, np.array([1e-6, 1e-7, 1e-5, 1e-6])) == 3  # nearest spare
    assert faults.pick_taker(2, pos, alive, np.array([1e-6, 1e-7, 1e-5, 1e-8])) == 1  # no spare: nearest
    assert faults.pick_taker(0, pos, np.array([True, False, False, False]), levels) is None


def test_inactive_fault_machinery_changes_nothing():
    """Outages that never happen take the fault path of phase 2, yet give the same run."""
    fld = small_field()
    plain = sim.run(two(60), fld).record
    later = sim.run(two(60, faults={"outages": [{"start": 500, "end": 600}]}), fld).record
    assert plain.samples == later.samples
    np.testing.assert_array_equal(plain.trajectory[:60], later.trajectory[:60])


def test_drops_and_outage_resynchronise_every_sample():
    scn = two(150, faults={"message_drop": 0.5, "outages": [{"start": 20, "end": 90}]})
    m = sim.Mission(scn, small_field())
    apart = False
    while m.k < scn.steps:
        m.step()
        apart |= m.vehicles[0].map.ids != m.vehicles[1].map.ids
    assert apart and m.record.comm["links_in_outage"] == 70 and m.record.comm["links_dropped"] > 10
    m.exchange.share_components([[0, 1]])  # contact (re)established
    taken = {(int(r[1]), r[0]) for r in m.record.samples}
    for mp in (v.map for v in m.vehicles):
        held = {(int(v), t) for v, t in zip(mp.column("vehicle"), mp.column("t"))}
        assert held == taken and len(mp) == len(taken)  # nothing lost, nothing twice


# --- 4. checkpoints and resume -------------------------------------------------------------
FAULTY = {"message_drop": 0.3, "outages": [{"start": 100, "end": 160}],
          "vehicle_loss": [{"vehicle": 1, "at": 420, "reassign": True}]}


def test_resume_is_identical_to_an_uninterrupted_run(tmp_path):
    """10 simulated minutes straight vs 5 + stop + resume 5, faults included."""
    fld = small_field()
    scn = two(600, output={"progress": False, "checkpoint_minutes": 5, "metrics_interval": 120.0}, faults=FAULTY,
              sampling={"process_noise": 1e-5})  # metrics over time and maps that forget resume too (issue 16)
    sim.run(scn, fld, out=tmp_path / "straight")
    part = sim.run(scn, fld, out=tmp_path / "split", steps=300)
    assert part.metrics["stopped_at_step"] == 300
    _, state = checkpoint.load(ckpt(tmp_path / "split"))
    assert state["k"] == 300 and len(state["record"]["over_time"]) == 4  # 120 s, 240 s x 2 levels
    res = sim.resume(tmp_path / "split", fld)
    assert res.metrics["steps"] == 600 and "stopped_at_step" not in res.metrics
    same_folders(tmp_path / "straight", tmp_path / "split")


def test_resume_paper_formulation(tmp_path):
    fld = small_field()
    scn = two(30, formulation_="paper", output={"progress": False, "checkpoint_minutes": 0.25})
    a = sim.run(scn, fld)
    sim.run(scn, fld, out=tmp_path / "b", steps=15)
    b = sim.resume(tmp_path / "b", fld)
    assert a.record.samples == b.record.samples and a.record.fallback_log == b.record.fallback_log
    np.testing.assert_array_equal(a.record.trajectory[:30], b.record.trajectory[:30])
    same_metrics(a.metrics, b.metrics)


def test_ctrl_c_writes_checkpoint_and_partial_results(tmp_path, monkeypatch):
    fld = small_field()
    scn = two(200, formulation_="paper", output={"progress": False})
    step = sim.Mission.step

    def step_then_ctrl_c(self):
        step(self)
        if self.k == 13:
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(sim.Mission, "step", step_then_ctrl_c)
    with pytest.raises(sim.RunInterrupted) as info:
        sim.run(scn, fld, out=tmp_path / "r")
    assert info.value.result.metrics["stopped_at_step"] == 13
    assert json.loads((folder.work_folder(tmp_path / "r") / "metrics.json").read_text())["steps"] == 13
    assert not (tmp_path / "r").exists()  # incomplete: only the work folder
    assert checkpoint.load(ckpt(tmp_path / "r"))[1]["k"] == 10  # the last cold start: resumes bit for bit
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    monkeypatch.setattr(sim.Mission, "step", step)
    res = sim.resume(tmp_path / "r", fld, steps=20)
    whole = sim.run(scn, fld, steps=20)
    # the paper formulation does not depend on solver warm starts: identical after resume
    assert res.record.samples == whole.record.samples
    np.testing.assert_array_equal(res.record.trajectory[:20], whole.record.trajectory[:20])


def test_cli_ctrl_c_exit_130_and_resume(tmp_path, monkeypatch, capsys):
    step = sim.Mission.step

    def step_then_ctrl_c(self):
        step(self)
        if self.k == 10:
            signal.raise_signal(signal.SIGINT)

    path = tmp_path / "s.toml"
    path.write_text(scenario.dumps(two(20)))
    hill = tmp_path / "hill.nc"
    write_field(small_field(), hill)
    monkeypatch.setattr(sim.Mission, "step", step_then_ctrl_c)
    out = tmp_path / "r"
    assert cli.main(["run", str(path), "--plume", str(hill), "--out", str(out), "--quiet"]) == 130
    assert f"--resume {out}" in capsys.readouterr().err
    monkeypatch.setattr(sim.Mission, "step", step)
    assert cli.main(["run", "--resume", str(out), "--quiet"]) == 0
    assert json.loads((out / "metrics.json").read_text())["steps"] == 20
    assert cli.main(["run", str(path), "--resume", str(out)]) == 2


KILLED_RUN = """
import sys, time
sys.path.insert(0, {tests!r})
from test_sim import small_field
from nbtrack import scenario, sim
step = sim.Mission.step
def slow(self):
    step(self)
    time.sleep(0.02)
sim.Mission.step = slow
sim.run(scenario.load({scn!r}), small_field(), out={out!r})
"""


def test_sigkill_then_resume_is_identical(tmp_path):
    fld = small_field()
    scn = two(90, output={"progress": False, "checkpoint_minutes": 0.25})
    (tmp_path / "s.toml").write_text(scenario.dumps(scn))
    out = tmp_path / "killed"
    code = KILLED_RUN.format(tests=str(Path(__file__).parent), scn=str(tmp_path / "s.toml"), out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.monotonic() + 60
        while not ckpt(out).exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists() and not (folder.work_folder(out) / "metrics.json").exists()  # killed mid-run
    assert checkpoint.load(ckpt(out))[1]["k"] < 90
    sim.resume(out, fld)
    sim.run(scn, fld, out=tmp_path / "straight")
    same_folders(tmp_path / "straight", out)


def test_corrupted_foreign_and_mismatched_checkpoints(tmp_path):
    fld = small_field()
    sim.run(two(20, output={"progress": False, "checkpoint_minutes": 0.25}), fld, out=tmp_path / "r", steps=10)
    good = ckpt(tmp_path / "r").read_bytes()
    cases = {
        "truncated": good[: len(good) // 2],
        "text": b"not a checkpoint at all",
        "flipped": good[:2000] + bytes([good[2000] ^ 0xFF]) + good[2001:],
    }
    for name, blob in cases.items():
        d = tmp_path / name
        ckpt(d).parent.mkdir()
        ckpt(d).write_bytes(blob)
        with pytest.raises(InputError, match="checkpoint"):
            sim.resume(d, fld)
    foreign = tmp_path / "foreign"
    ckpt(foreign).parent.mkdir()
    np.savez(ckpt(foreign), x=np.arange(3))
    with pytest.raises(InputError, match="checkpoint"):
        sim.resume(foreign, fld)
    hill = small_field()
    values = hill.values.copy()
    values[0, 0] *= 2
    other = Field(hill.grid, values)
    with pytest.raises(InputError, match="plume"):
        sim.resume(tmp_path / "r", other)
    with pytest.raises(InputError, match="checkpoint"):
        sim.resume(tmp_path / "nowhere", fld)
    assert cli.main(["run", "--resume", str(tmp_path / "text"), "--quiet"]) == 2


def test_checkpoint_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / checkpoint.FILENAME
    m = sim.Mission(two(20), small_field())
    m.step()
    checkpoint.save(path, m)
    before = path.read_bytes()

    def torn(fh, **arrays):
        fh.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    m.step()
    monkeypatch.setattr(np, "savez", torn)
    with pytest.raises(OSError):
        checkpoint.save(path, m)
    assert path.read_bytes() == before
    _, state = checkpoint.load(path)
    assert state["k"] == 1 and state["record"]["trajectory"].shape[0] == 1


def _rewrite_meta(src: Path, dst: Path, edit) -> None:
    """Copy checkpoint ``src`` to ``dst`` with its metadata JSON changed by ``edit(meta)`` (hashes kept)."""
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data.pop("__meta__")))
    edit(meta)
    blob = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    ckpt(dst).parent.mkdir()
    np.savez(ckpt(dst), __meta__=blob, **data)


@pytest.mark.parametrize("what", ["step index", "level", "alive flag", "wall time", "fallback count",
                                  "stored scenario"])
def test_edited_checkpoint_metadata_is_refused(tmp_path, capsys, what):
    fld_file = tmp_path / "hill.nc"
    from nbtrack.plume import write_field

    write_field(small_field(), fld_file)
    scn = two(20, output={"progress": False, "checkpoint_minutes": 0.25}).replace(plume=str(fld_file))
    sim.run(scn, out=tmp_path / "r", steps=10)
    edits = {
        "step index": lambda m: m["state"].update(k=5),
        "level": lambda m: m["state"]["vehicles"][0].update(level=1e-5),
        "alive flag": lambda m: m["state"]["vehicles"][1].update(alive=False),
        "wall time": lambda m: m["state"].update(wall_s=0.0),
        "fallback count": lambda m: m["state"]["record"].update(fallbacks=3),
        "stored scenario": lambda m: m.update(scenario=m["scenario"].replace("seed = 5", "seed = 6")),
    }
    _rewrite_meta(ckpt(tmp_path / "r"), tmp_path / "edited", edits[what])
    assert cli.main(["run", "--resume", str(tmp_path / "edited"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "checkpoint metadata" in err[0] and "hash mismatch" in err[0]


def test_checkpoint_holds_no_pickle(tmp_path):
    sim.run(two(20, output={"progress": False, "checkpoint_minutes": 0.25}), small_field(), out=tmp_path / "r")
    with np.load(tmp_path / "r" / checkpoint.FILENAME, allow_pickle=False) as z:
        assert all(z[k].dtype != object for k in z.files)
        meta = json.loads(bytes(z["__meta__"]))
    assert meta["format"] == "nbtrack-checkpoint" and meta["version"] == 2 and meta["state"]["k"] == 20
    assert not any(p.name.endswith(".tmp") for p in (tmp_path / "r").iterdir())
