"""Studies on a Dask cluster: a LocalCluster of 2 worker processes gives the same folders as this
process, a killed worker or client loses nothing, and every bad --cluster is refused (exit 2)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import hover_plugin, wait_for_chunks
from typer.testing import CliRunner

from quadrobust.analysis.study_config import Study
from quadrobust.analysis.tuning import Objective
from quadrobust.cli import app
from quadrobust.cluster.connect import open_executor
from quadrobust.cluster.spec import parse_cluster
from quadrobust.config import validate
from quadrobust.experiments.montecarlo import run_montecarlo
from quadrobust.experiments.sweep import run_sweep
from quadrobust.experiments.tune import run_tune
from quadrobust.io.resumable import partial_folder
from quadrobust.scenario.config import load_scenario

runner = CliRunner()
STUDY = validate(Study, {"vehicle": {"mass": {"relative": 0.2}},
                         "initial_state": {"x": {"absolute": 0.3}}}, "test")


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    """A study file that varies the mass: a Monte Carlo study must vary something."""
    path = tmp_path_factory.mktemp("study") / "mass.toml"
    path.write_text("[vehicle]\nmass = { relative = 0.2 }\n")
    return str(path)


@pytest.fixture(scope="module")
def cluster():
    """One LocalCluster of 2 worker processes for the module (each test its own jobs)."""
    with open_executor(parse_cluster("local:2")) as ex:
        yield ex


def files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def same_folders(a: Path, b: Path) -> None:
    fa, fb = files(a), files(b)
    assert sorted(fa) == sorted(fb)
    differ = [name for name in fa if fa[name] != fb[name]]
    assert not differ, f"files that differ: {differ}"
    assert len(fa) > 5


def test_montecarlo_on_the_cluster_is_the_in_process_folder(tmp_path, cluster):
    loaded = load_scenario("scenario2", duration=3.0)
    args = (["bsc", "lqr", "stsmc"], 23, 11, STUDY, "study")
    run_montecarlo(loaded, *args, tmp_path / "here", chunk=8)
    run_montecarlo(loaded, *args, tmp_path / "there", chunk=3, executor=cluster)
    same_folders(tmp_path / "here", tmp_path / "there")
    rows = (tmp_path / "there" / "runs.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 * 23
    res = runner.invoke(app, ["rerun", str(tmp_path / "there"), "--runs", "6"])
    assert res.exit_code == 0, res.output  # rerun accepts the cluster's folder


def test_sweep_on_the_cluster_is_the_in_process_folder(tmp_path, cluster):
    loaded = load_scenario("scenario1", duration=2.0)
    axes = [("mass", np.linspace(0.3, 0.7, 5)), ("gains.c1", np.linspace(1.0, 3.0, 3))]
    run_sweep(loaded, ["bsc"], axes, "rmse_pos", tmp_path / "here")
    run_sweep(loaded, ["bsc"], axes, "rmse_pos", tmp_path / "there", executor=cluster)
    same_folders(tmp_path / "here", tmp_path / "there")


def test_tune_on_the_cluster_gives_the_same_gains_and_history(tmp_path, cluster):
    scenarios = [load_scenario("scenario2", duration=1.5), load_scenario("scenario1",
                                                                          duration=1.5)]
    args = ("smc", scenarios, Objective(), 12, 3, STUDY, 3)
    run_tune(*args, tmp_path / "here")
    run_tune(*args, tmp_path / "there", executor=cluster)
    same_folders(tmp_path / "here", tmp_path / "there")


def test_float32_studies_on_the_cluster_are_the_in_process_folders(tmp_path, cluster):
    """The workers fly a float32 Monte Carlo study's chunks and a float32 tuning's batches in
    float32 (the setup carries its precision): the same bytes as in this process."""
    loaded = load_scenario("scenario2", duration=1.5)
    args = (["bsc", "smc"], 12, 4, STUDY, "study")
    run_montecarlo(loaded, *args, tmp_path / "mc_here", chunk=5, precision="float32")
    run_montecarlo(loaded, *args, tmp_path / "mc_there", chunk=3, executor=cluster,
                   precision="float32")
    same_folders(tmp_path / "mc_here", tmp_path / "mc_there")
    assert 'precision = "float32"' in (tmp_path / "mc_there" / "run.toml").read_text()
    targs = ("pidsmc", [loaded], Objective(), 12, 3, STUDY, 3)
    run_tune(*targs, tmp_path / "tune_here", precision="float32")
    run_tune(*targs, tmp_path / "tune_there", executor=cluster, precision="float32")
    same_folders(tmp_path / "tune_here", tmp_path / "tune_there")
    assert 'precision = "float32"' in (tmp_path / "tune_there" / "run.toml").read_text()


LEAGUE = """
[suite]
name = "tiny"
version = 1
seed = 5

[scoring]
log_every = 20
weight_draws = 100

[[entry]]
name = "helix"
scenario = "scenario2"
overrides = { simulation = { duration = 2.0 } }

[[entry]]
name = "mc"
scenario = "scenario1"
overrides = { simulation = { duration = 2.0 } }
runs = 5
[entry.study.vehicle]
mass = { relative = 0.2 }

[tuning]
scenarios = ["scenario2"]
duration = 1.0
budget = 6
seed = 1
"""


def test_tuned_league_on_the_cluster_is_the_in_process_league(tmp_path, cluster):
    from quadrobust.league.job import run_league

    suite = tmp_path / "suite.toml"
    suite.write_text(LEAGUE, encoding="utf-8")
    suite = str(suite)
    here = run_league(tmp_path / "here", ["bsc", "pid"], tuned=True, suite_path=suite)
    there = run_league(tmp_path / "there", ["bsc", "pid"], tuned=True, suite_path=suite,
                       executor=cluster)
    assert here == there
    same_folders(tmp_path / "here", tmp_path / "there")
    assert not there["tuned_info"]["pid"]["cached"]


def _worker_pids(cluster) -> dict[str, int]:
    return cluster.client.run(os.getpid)


def test_a_worker_killed_mid_study_changes_nothing(tmp_path, cluster):
    loaded = load_scenario("scenario1", duration=20.0)
    args = (["pidsmc"], 64, 5, STUDY, "study")
    run_montecarlo(loaded, *args, tmp_path / "here", chunk=64)
    before = _worker_pids(cluster)
    killed = []

    def kill_a_busy_worker(done, total, what):
        if killed:
            return
        busy = [w for w, keys in cluster.client.processing().items() if keys]
        assert busy, "no worker was flying a chunk"
        os.kill(before[busy[0]], signal.SIGKILL)
        killed.append(busy[0])

    run_montecarlo(loaded, *args, tmp_path / "there", chunk=4, executor=cluster,
                   progress=kill_a_busy_worker)
    assert killed
    same_folders(tmp_path / "here", tmp_path / "there")
    deadline = time.monotonic() + 60  # the nanny starts a new worker process in its place
    while time.monotonic() < deadline and len(_worker_pids(cluster)) < 2:
        time.sleep(0.2)
    after = _worker_pids(cluster)
    assert len(after) == 2 and before[killed[0]] not in after.values()


def test_a_study_interrupted_on_the_cluster_resumes_in_process(tmp_path, cluster):
    loaded = load_scenario("scenario2", duration=2.0)
    args = (["bsc", "se3"], 12, 2, STUDY, "study")
    run_montecarlo(loaded, *args, tmp_path / "full", chunk=3)
    calls = [0]

    def stop_after_two(done, total, what):
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(loaded, *args, tmp_path / "cut", chunk=3, executor=cluster,
                       progress=stop_after_two)
    assert len(list((partial_folder(tmp_path / "cut") / "chunks").glob("*.json"))) == 2
    run_montecarlo(None, [], 0, 0, None, "", tmp_path / "cut", resume=True)
    same_folders(tmp_path / "full", tmp_path / "cut")


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "quadrobust.cli", *args]


def test_the_client_killed_then_resumed_on_the_cluster(tmp_path, study_file):
    """The command line with --cluster local:2, killed with its workers (SIGKILL to the process
    group), then `--resume --cluster local:2`: the folder of an uninterrupted in-process run."""
    study = ["montecarlo", "scenario1", "--controllers", "smc", "--runs", "48", "--duration",
             "20", "--seed", "4", "--study", study_file]
    out = tmp_path / "mc"
    proc = subprocess.Popen(_cli(*study, "--chunk", "2", "--cluster", "local:2", "--out",
                                 str(out)), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    chunks = wait_for_chunks(proc, out, 3)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list(chunks.glob("*.json")))
    assert 3 <= kept < 24 and not out.exists()
    res = subprocess.run(_cli("montecarlo", "--resume", str(out), "--cluster", "local:2"),
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    res = subprocess.run(_cli(*study, "--out", str(tmp_path / "ref")), capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    same_folders(out, tmp_path / "ref")  # run.toml's command included (docs/cluster.md)


def test_a_plugin_controller_flies_on_the_workers(tmp_path, study_file, isolated_registry):
    """The workers load the plugin file and compile its step (conftest.py: the hover plugin)."""
    plugin = str(hover_plugin(tmp_path / "hover.py"))
    base = ["montecarlo", "scenario2", "--controllers", "hover,bsc", "--runs", "6", "--duration",
            "2", "--plugin", plugin, "--study", study_file]
    res = runner.invoke(app, [*base, "--cluster", "local:2", "--out", str(tmp_path / "there")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, [*base, "--out", str(tmp_path / "here")])
    assert res.exit_code == 0, res.output
    same_folders(tmp_path / "here", tmp_path / "there")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_refused_quickly(tmp_path, study_file):
    import quadrobust.engine.simulate  # noqa: F401 - the kernels compiled (cold cache) outside the clock

    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t0 = time.monotonic()
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "4", "--cluster", address,
                              "--study", study_file, "--out", str(tmp_path / "mc")])
    elapsed = time.monotonic() - t0
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert f"--cluster: cannot reach a Dask scheduler at {address}" in flat
    assert elapsed < 5  # a refused port is refused at once (an address that does not answer: 10 s)
    assert list(tmp_path.iterdir()) == []


def test_an_address_that_is_not_a_scheduler_is_refused(tmp_path, study_file):
    """Something listens there, but speaks HTTP: refused with exit 2, nothing written."""
    import socketserver
    import threading

    import quadrobust.engine.simulate  # noqa: F401 - the kernels compiled outside the clock

    class Http(socketserver.BaseRequestHandler):
        def handle(self):
            self.request.sendall(b"HTTP/1.0 200 OK\r\nContent-Length: 5\r\n\r\nhello" * 50)

    with socketserver.TCPServer(("127.0.0.1", 0), Http) as server:
        threading.Thread(target=server.serve_forever, daemon=True).start()
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        t0 = time.monotonic()
        res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "4", "--cluster",
                                  address, "--study", study_file, "--out", str(tmp_path / "mc")])
        server.shutdown()
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "--cluster" in flat and address in flat and "scheduler" in flat, flat
    assert time.monotonic() - t0 < 20
    assert list(tmp_path.iterdir()) == []
    import dask

    assert dask.config.get("scheduler", None) is None  # no client left as dask's default
    res = runner.invoke(app, ["run", "scenario2", "-c", "bsc", "--duration", "0.5", "--format",
                              "netcdf", "--out", str(tmp_path / "nc")])
    assert res.exit_code == 0, res.output  # xarray's NetCDF writer asks dask for a scheduler


@pytest.mark.parametrize("value, fragment", [
    ("local:0", "local:N needs a whole number of worker processes from 1 to 256"),
    ("local:two", "local:N needs a whole number"),
    ("local:\u00b2", "local:N needs a whole number"),  # str.isdigit() says yes to a superscript 2
    ("tcp://[::1:8786", "a scheduler address is tcp://HOST:PORT"),
    ("tcp://::1:8786", "a scheduler address is tcp://HOST:PORT"),
    ("tcp://nohost", "a scheduler address is tcp://HOST:PORT"),
    ("tcp://host:99999", "a scheduler address is tcp://HOST:PORT (port 1-65535)"),
    ("slurm", "expected local:N"),
    ("missing.toml", "missing.toml: file not found"),
])
def test_bad_cluster_values_are_refused(tmp_path, value, fragment):
    for cmd in (["montecarlo", "scenario2"], ["sweep", "scenario2", "--param", "mass=0.4:0.5:2"],
                ["tune", "bsc", "--scenario", "scenario2"], ["league"]):
        res = runner.invoke(app, [*cmd, "--cluster", value, "--out", str(tmp_path / "o")])
        flat = " ".join(res.output.split())
        assert res.exit_code == 2, (cmd, res.output)
        assert fragment in flat, (cmd, flat)
        assert "--cluster" in flat or value in flat
        assert list(tmp_path.iterdir()) == []


def test_more_local_workers_than_memory_is_refused(tmp_path, study_file):
    res = runner.invoke(app, ["montecarlo", "scenario2", "--cluster", "local:256", "--study",
                              study_file, "--out", str(tmp_path / "o")])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2 and "--cluster: local:256: 256 worker processes" in flat, flat
    assert "more than half the memory available" in flat
    assert list(tmp_path.iterdir()) == []


def test_a_server_that_waits_for_a_request_is_refused(tmp_path, study_file):
    """An HTTP server waits for the client to speak; a Dask scheduler sends its handshake at
    once. Dask's own connect waited on such a server for ever."""
    import socketserver
    import threading

    import quadrobust.engine.simulate  # noqa: F401 - the kernels compiled outside the clock

    class Waits(socketserver.BaseRequestHandler):
        def handle(self):
            self.request.recv(65536)
            time.sleep(30)

    with socketserver.ThreadingTCPServer(("127.0.0.1", 0), Waits) as server:
        server.daemon_threads = True
        threading.Thread(target=server.serve_forever, daemon=True).start()
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        t0 = time.monotonic()
        res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "2", "--cluster",
                                  address, "--study", study_file, "--out", str(tmp_path / "mc")])
        elapsed = time.monotonic() - t0
        server.shutdown()
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert f"--cluster: {address} accepted the connection but sent no Dask handshake" in flat
    assert elapsed < 25 and list(tmp_path.iterdir()) == []


def test_a_cluster_file_where_its_submit_command_is_missing_is_refused(tmp_path, monkeypatch,
                                                                       study_file):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))  # no sbatch here, whatever the machine
    path = tmp_path / "slurm.toml"
    path.write_text(SLURM, encoding="utf-8")
    t0 = time.monotonic()
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "2", "--cluster", str(path),
                              "--study", study_file, "--out", str(tmp_path / "o")])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "slurm.toml: 'sbatch' is not found on this machine" in flat, flat
    assert time.monotonic() - t0 < 30 and not (tmp_path / "o").exists()


def test_threads_with_a_cluster_is_refused(tmp_path):
    res = runner.invoke(app, ["montecarlo", "scenario2", "--threads", "1", "--cluster",
                              "local:1", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--threads" in res.output
    assert list(tmp_path.iterdir()) == []


SLURM = """
[cluster]
system = "slurm"
jobs = 4
cores = 32
memory = "64GB"
walltime = "02:00:00"
processes = 4
queue = "compute"
account = "uav-lab"
job_script_prologue = ["source ~/venvs/quadrobust/bin/activate"]
"""


def test_a_slurm_file_becomes_the_job_script_dask_jobqueue_submits(tmp_path):
    from quadrobust.cluster.connect import jobqueue_cluster

    path = tmp_path / "slurm.toml"
    path.write_text(SLURM, encoding="utf-8")
    spec = parse_cluster(str(path))
    assert spec.kind == "jobqueue" and spec.jobqueue.jobs == 4
    with jobqueue_cluster(spec) as cluster:
        script = cluster.job_script()
    for line in ("#SBATCH -p compute", "#SBATCH -A uav-lab", "#SBATCH -n 1",
                 "#SBATCH --cpus-per-task=32", "#SBATCH -t 02:00:00",
                 "source ~/venvs/quadrobust/bin/activate", "--nworkers 4", "--nthreads 8"):
        assert line in script, (line, script)


@pytest.mark.parametrize("edit, fragment", [
    (("slurm", "condor"), "key 'cluster.system'"),
    (('"64GB"', '"lots"'), "expected an amount such as '64GB'"),
    (("processes = 4", "processes = 40"), "40 worker processes cannot share 32 cores"),
    (("jobs = 4", "jobs = 0"), "key 'cluster.jobs'"),
    (("walltime = \"02:00:00\"", "walltime = \"two hours\""), "key 'cluster.walltime'"),
    (("queue", "partition"), "partition"),
])
def test_a_bad_cluster_file_is_refused_naming_the_key(tmp_path, study_file, edit, fragment):
    path = tmp_path / "slurm.toml"
    path.write_text(SLURM.replace(*edit), encoding="utf-8")
    res = runner.invoke(app, ["montecarlo", "scenario2", "--cluster", str(path), "--study",
                              study_file, "--out", str(tmp_path / "o")])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "slurm.toml" in flat and fragment in flat, flat
    assert not (tmp_path / "o").exists()


def test_a_worker_running_other_code_is_refused(monkeypatch):
    """The client says it is 0.0.1; the workers import the installed quadrobust: refused."""
    import quadrobust
    from quadrobust.errors import ConfigError

    monkeypatch.setattr(quadrobust, "__version__", "0.0.1")
    with pytest.raises(ConfigError) as err:
        with open_executor(parse_cluster("local:1")):
            pass
    text = str(err.value)
    assert text.startswith("--cluster: worker tcp://") and "runs other code than the client" in text
    assert "quadrobust: client 0.0.1, worker" in text


def test_without_distributed_the_option_says_what_to_install(monkeypatch):
    import builtins

    from quadrobust.errors import ConfigError

    real = builtins.__import__

    def no_dask(name, *a, **k):
        if name == "distributed" or name.startswith("distributed."):
            raise ImportError("No module named 'distributed'")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(ConfigError, match=r"quadrobust\[cluster\]"):
        with open_executor(parse_cluster("local:1")):
            pass
