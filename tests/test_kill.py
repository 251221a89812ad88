"""Killing ``nbtrack run`` at random moments (issue 18): afterwards there is no results folder, a
complete one, or a resumable checkpoint -- never a folder that looks complete and is not -- and
resuming gives the results of a run that was never stopped.

The default suite kills 4 times; ``-m slow`` runs the 24 kills of the issue (SIGKILL and SIGINT).
"""

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from nbtrack import cli
from nbtrack.plume import write_field
from nbtrack.sim import checkpoint, folder
from test_sim import small_field

SCENARIO = ('duration = 300.0\nseed = 5\n[control]\ntime_limit = 30.0\n[output]\nprogress = false\n'
            'checkpoint_minutes = 0.25\n[[vehicles]]\nstart = [-800.0, 700.0]\nlevel = 1e-6\n'
            '[[vehicles]]\nstart = [-300.0, 1450.0]\nlevel = 1e-5\n')
#: ``nbtrack run`` with each step slowed by 10 ms, so that kills land while it flies too.
RUN = ("import sys, time\nfrom nbtrack import sim\nstep = sim.Mission.step\n"
       "sim.Mission.step = lambda self: (step(self), time.sleep(0.01))\n"
       "from nbtrack.cli import main\nsys.exit(main(sys.argv[1:]))")


def kill_and_check(tmp: Path, n: int, seed: int) -> dict:
    (tmp / "s.toml").write_text(SCENARIO)
    write_field(small_field(), tmp / "hill.nc")
    assert cli.main(["run", str(tmp / "s.toml"), "--plume", str(tmp / "hill.nc"), "--out", str(tmp / "whole"),
                     "--quiet"]) == 0
    rng, seen = random.Random(seed), {"none": 0, "complete": 0, "resumable": 0}
    for i in range(n):
        out = tmp / f"k{i}"
        proc = subprocess.Popen([sys.executable, "-c", RUN, "run", str(tmp / "s.toml"), "--plume",
                                 str(tmp / "hill.nc"), "--out", str(out), "--quiet"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.5, 7.0))
        proc.send_signal(signal.SIGKILL if i % 2 == 0 else signal.SIGINT)
        proc.wait(timeout=120)
        work = folder.work_folder(out)
        if out.exists():
            assert folder.is_complete(out), f"kill {i}: {out} looks complete but is not"
            seen["complete"] += 1
        elif (work / checkpoint.FILENAME).is_file():
            checkpoint.load(work / checkpoint.FILENAME)  # a whole, valid checkpoint
            assert cli.main(["run", "--resume", str(out), "--quiet"]) == 0
            assert folder.is_complete(out)
            seen["resumable"] += 1
        else:
            seen["none"] += 1
            continue
        for name in ("samples.csv", "trajectories.csv"):
            assert (out / name).read_bytes() == (tmp / "whole" / name).read_bytes(), (i, name)
    return seen


def test_a_few_random_kills_leave_nothing_a_complete_folder_or_a_resumable_checkpoint(tmp_path):
    seen = kill_and_check(tmp_path, 4, seed=1)
    assert sum(seen.values()) == 4


@pytest.mark.slow
def test_twenty_four_random_kills(tmp_path):
    seen = kill_and_check(tmp_path, 24, seed=2)
    assert sum(seen.values()) == 24 and seen["resumable"] >= 1
    print(seen)
