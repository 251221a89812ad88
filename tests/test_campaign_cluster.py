"""A campaign on a real Dask cluster whose workers share no paths with the client (issue 18).

The test starts ``dask scheduler`` and two ``dask worker`` processes on localhost, each worker in
its own empty working directory. The sweep's plume is a file the client names by a path relative
to its own working directory, so a worker that tried to open it would fail: the plume must travel
with the task, and every run's results come back to the client. The table must match a local run.
"""

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("dask.distributed")
pd = pytest.importorskip("pandas")

from nbtrack.cli import main  # noqa: E402
from nbtrack.plume import write_field  # noqa: E402
from test_sim import small_field  # noqa: E402

#: Columns that measure the machine, not the run.
WALL = ("campaign_wall_s", "wall_s", "realtime_factor", "mpc_median_ms", "mpc_p95_ms", "mpc_p99_ms", "mpc_max_ms",
        "folder")
SWEEP = """name = "cluster"
scenarios = ["two.toml"]
strategies = ["track", "lawnmower"]
seeds = [1]
[set]
duration = 60.0
"""
SCENARIO = """plume = "hill.nc"
[[vehicles]]
start = [-800.0, 700.0]
level = 1e-6
[[vehicles]]
start = [-300.0, 1450.0]
level = 1e-5
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(port: int, seconds: float = 60.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"nothing listens on port {port}")


@pytest.fixture
def cluster(tmp_path):
    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or "dask"
    port = free_port()
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        wait_for(port)
        homes = []
        for i in range(2):
            home = tmp_path / f"worker{i}"
            home.mkdir()
            homes.append(home)
            procs.append(subprocess.Popen(
                [dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                 "--local-directory", str(home)], cwd=home, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client

        with Client(f"tcp://127.0.0.1:{port}", timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        yield f"tcp://127.0.0.1:{port}", homes
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_sweep_on_a_cluster_without_shared_paths_matches_a_local_run(tmp_path, cluster, monkeypatch):
    address, homes = cluster
    client_dir = tmp_path / "client"
    client_dir.mkdir()
    write_field(small_field(), client_dir / "hill.nc")
    (client_dir / "two.toml").write_text(SCENARIO)
    (client_dir / "sweep.toml").write_text(SWEEP)
    monkeypatch.chdir(client_dir)  # "hill.nc" exists only relative to the client's directory
    assert main(["sweep", "sweep.toml", "--out", "remote", "--scheduler", address]) == 0
    assert main(["sweep", "sweep.toml", "--out", "local", "--workers", "1"]) == 0
    remote, local = pd.read_csv("remote/results.csv"), pd.read_csv("local/results.csv")
    assert list(remote["status"]) == ["ok", "ok"]
    keep = [c for c in remote.columns if c not in WALL]
    pd.testing.assert_frame_equal(remote[keep], local[keep])
    for rid in remote["run_id"]:
        assert (Path("remote/runs") / rid / "run.json").is_file()
        assert (Path("remote/runs") / rid / "samples.csv").read_bytes() == \
            (Path("local/runs") / rid / "samples.csv").read_bytes()
    for home in homes:  # nothing of the runs stayed on the workers
        assert not list(home.rglob("metrics.json")) and not list(home.rglob("*.partial"))
