"""Interrupted studies: a study killed mid-way and resumed equals the uninterrupted one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from conftest import wait_for_chunks
from typer.testing import CliRunner

from quadrobust.analysis.study_config import Study
from quadrobust.cli import app
from quadrobust.config import validate
from quadrobust.experiments.montecarlo import run_montecarlo
from quadrobust.experiments.sweep import run_sweep
from quadrobust.io.resumable import partial_folder
from quadrobust.scenario.config import load_scenario

runner = CliRunner()
STUDY = validate(Study, {"vehicle": {"mass": {"relative": 0.2}}}, "test")


def _study_file(folder):
    """A study that varies the mass (a Monte Carlo study must vary something)."""
    path = folder / "study.toml"
    path.write_text("[vehicle]\nmass = { relative = 0.2 }\n")
    return str(path)


class Stop(Exception):
    pass


def _stop_after(n_calls):
    calls = [0]

    def progress(done, total, what):
        calls[0] += 1
        if calls[0] == n_calls:
            raise KeyboardInterrupt

    return progress


def test_montecarlo_interrupted_then_resumed_equals_uninterrupted(tmp_path):
    loaded = load_scenario("scenario2", duration=2.0)
    args = (["bsc", "pidsmc"], 10, 7, STUDY, "study")
    run_montecarlo(loaded, *args, tmp_path / "full", chunk=3)
    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(loaded, *args, tmp_path / "cut", chunk=3, progress=_stop_after(3))
    part = partial_folder(tmp_path / "cut")
    assert len(list((part / "chunks").glob("*.json"))) == 3 and not (tmp_path / "cut").exists()
    res = runner.invoke(app, ["montecarlo", "scenario2", "--study", _study_file(tmp_path),
                              "--out", str(tmp_path / "cut")])
    assert res.exit_code == 2 and "--resume" in res.output  # the partial job is not lost
    run_montecarlo(None, [], 0, 0, None, "", tmp_path / "cut", resume=True)
    for name in ("runs.csv", "summary.csv"):
        assert (tmp_path / "cut" / name).read_text() == (tmp_path / "full" / name).read_text()
    assert not part.exists() and (tmp_path / "cut" / "COMPLETE").is_file()


def test_sweep_interrupted_then_resumed(tmp_path):
    import numpy as np

    loaded = load_scenario("scenario2", duration=1.0)
    axes = [("mass", np.linspace(0.3, 0.7, 300))]  # 2 chunks of 256
    run_sweep(loaded, ["bsc"], axes, "rmse_pos", tmp_path / "full")
    with pytest.raises(KeyboardInterrupt):
        run_sweep(loaded, ["bsc"], axes, "rmse_pos", tmp_path / "cut", progress=_stop_after(1))
    res = runner.invoke(app, ["sweep", "--resume", str(tmp_path / "cut")])
    assert res.exit_code == 0, res.output
    assert ((tmp_path / "cut" / "points.csv").read_text()
            == (tmp_path / "full" / "points.csv").read_text())


def test_resume_refuses_a_job_started_by_another_version(tmp_path):
    import json

    from quadrobust import __version__

    loaded = load_scenario("scenario2", duration=1.0)
    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(loaded, ["bsc"], 6, 1, STUDY, "study", tmp_path / "cut", chunk=2,
                       progress=_stop_after(1))
    job_file = partial_folder(tmp_path / "cut") / "job.json"
    job = json.loads(job_file.read_text())
    assert job["quadrobust_version"] == __version__
    job_file.write_text(json.dumps({**job, "quadrobust_version": "0.0.1"}))
    res = runner.invoke(app, ["montecarlo", "--resume", str(tmp_path / "cut")])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert f"started with quadrobust 0.0.1, this is {__version__}" in flat
    assert "--overwrite" in flat and job_file.is_file()  # the finished work is kept
    assert not (tmp_path / "cut").exists()


def test_kill_9_then_resume_from_the_command_line(tmp_path):
    out = tmp_path / "mc"
    cmd = [sys.executable, "-m", "quadrobust.cli", "montecarlo", "scenario1", "--controllers",
           "pidsmc", "--runs", "40", "--chunk", "2", "--duration", "20", "--threads", "1",
           "--seed", "3", "--study", _study_file(tmp_path), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    chunks = wait_for_chunks(proc, out, 2, timeout=120)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list(chunks.glob("*.json")))
    assert 2 <= kept < 20 and not out.exists()
    res = runner.invoke(app, ["montecarlo", "--resume", str(out)])
    assert res.exit_code == 0, res.output
    ref = tmp_path / "ref"
    res = runner.invoke(app, ["montecarlo", "scenario1", "--controllers", "pidsmc", "--runs",
                              "40", "--chunk", "8", "--duration", "20", "--seed", "3",
                              "--study", _study_file(tmp_path), "--out", str(ref)])
    assert res.exit_code == 0
    assert (out / "runs.csv").read_text() == (ref / "runs.csv").read_text()


def test_sigterm_ends_cleanly_with_a_message(tmp_path):
    out = tmp_path / "mc"
    cmd = [sys.executable, "-m", "quadrobust.cli", "montecarlo", "scenario1", "--controllers",
           "bsc", "--runs", "400", "--chunk", "2", "--duration", "20", "--threads", "1",
           "--study", _study_file(tmp_path), "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # the first chunk, also on a loaded VM where the import alone takes minutes (a SIGTERM
    # before any chunk is saved would test something else)
    chunks = wait_for_chunks(proc, out, 1, timeout=400)
    assert any(chunks.glob("*.json")), "no chunk saved before the deadline"
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143  # 128 + SIGTERM, documented in the README
    assert "stopped by SIGTERM:" in stderr and "--resume" in stderr
    assert not out.exists() and chunks.is_dir()


def test_tune_interrupted_then_resumed_gives_the_same_gains(tmp_path):
    from quadrobust.analysis.tuning import Objective
    from quadrobust.experiments.tune import run_tune

    scen = [load_scenario("scenario2", duration=2.0)]
    args = ("pidsmc", scen, Objective(), 40, 2, Study(), 1)
    run_tune(*args, tmp_path / "full")
    with pytest.raises(KeyboardInterrupt):
        run_tune(*args, tmp_path / "cut", progress=_stop_after(2))
    assert (partial_folder(tmp_path / "cut") / "chunks" / "cma_generations.json").is_file()
    res = runner.invoke(app, ["tune", "--resume", str(tmp_path / "cut")])
    assert res.exit_code == 0, res.output
    assert ((tmp_path / "cut" / "tuned_gains.toml").read_text()
            == (tmp_path / "full" / "tuned_gains.toml").read_text())
    assert ((tmp_path / "cut" / "history.csv").read_text()
            == (tmp_path / "full" / "history.csv").read_text())
