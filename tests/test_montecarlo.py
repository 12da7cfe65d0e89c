"""Monte Carlo: common random numbers, batch = single, determinism, statistics, bad studies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.analysis.statistics import cvar, describe, summarise
from quadrobust.analysis.study_config import Study, sample_runs
from quadrobust.cli import app
from quadrobust.config import validate
from quadrobust.engine.simulate import simulate, simulate_batch
from quadrobust.experiments.montecarlo import BatchPlan, run_plan
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario

runner = CliRunner()
STUDY = {"vehicle": {"mass": {"relative": 0.2}, "Izz": {"relative": 0.1, "distribution": "normal",
                                                        "truncate": 2.0}},
         "initial_state": {"x": {"absolute": 0.3}}, "disturbance": {"spread": {"relative": 0.5}}}


def _plan(loaded, n, seed=3, study=STUDY):
    st = validate(Study, study, "test")
    plants, x0, scales, labels, base = sample_runs(st, loaded.vehicle,
                                                   compile_scenario(loaded).x0, n, seed)
    return BatchPlan(plants, x0, scales, labels), base


def test_sampling_is_per_run_and_reproducible():
    loaded = load_scenario("scenario2", duration=1.0)
    a, _ = _plan(loaded, 10)
    b, _ = _plan(loaded, 25)
    np.testing.assert_array_equal(a.plants, b.plants[:10])  # run i does not depend on n
    c, _ = _plan(loaded, 10, seed=4)
    assert not np.array_equal(a.plants, c.plants)
    m = a.plants[:, 0] / loaded.vehicle.mass
    assert np.all((m >= 0.8) & (m <= 1.2))
    izz = a.plants[:, 5] / loaded.vehicle.Izz
    assert np.all(np.abs(izz - 1) <= 0.2 + 1e-12)  # truncated at 2 sigma = 20 %


def test_batch_equals_single_runs_and_is_deterministic_across_threads_and_chunks():
    loaded = load_scenario("scenario2", duration=2.0)
    plan, base = _plan(loaded, 9)
    ref = run_plan(loaded, ["pidsmc", "smc"], plan, base.pack(), chunk=256, threads=2)
    again = run_plan(loaded, ["pidsmc", "smc"], plan, base.pack(), chunk=4, threads=1)
    assert ref == again
    for i in (0, 5, 8):
        one = simulate_batch(loaded, "pidsmc", plants=plan.plants[i:i + 1],
                             nominals=base.pack()[None, :], x0=plan.x0[i:i + 1],
                             dist_scale=plan.scales[i:i + 1])
        assert one.metrics(0) == {k: ref[i][k] for k in one.metrics(0)}


def test_no_uncertainty_reproduces_the_nominal_run_exactly():
    loaded = load_scenario("scenario1", duration=6.0)
    plan, base = _plan(loaded, 3, study={})
    rows = run_plan(loaded, ["bsc"], plan, base.pack())
    nominal = simulate(loaded, "bsc").metrics
    for r in rows:
        assert {k: r[k] for k in nominal} == nominal


def test_statistics_against_hand_computed_values():
    v = np.arange(1.0, 11.0)
    d = describe(v)
    assert d["mean"] == 5.5 and d["median"] == 5.5
    assert d["std"] == pytest.approx(math.sqrt(sum((x - 5.5) ** 2 for x in v) / 9))
    assert d["p95"] == pytest.approx(9.55)
    assert d["cvar10"] == 10.0 and cvar(np.arange(20.0)) == 18.5
    rows = [{"controller": "a", "status": "ok", "rmse_pos": x} for x in (0.1, 0.2, 0.9)]
    rows.append({"controller": "a", "status": "diverged: x", "rmse_pos": 5.0})
    s = summarise(rows, ["a"], max_rmse_pos=0.5, metrics=("rmse_pos",))[0]
    assert s["failed"] == 2 and s["diverged"] == 1 and s["failure_rate"] == 0.5
    assert s["mean"] == pytest.approx(0.4) and s["n"] == 3


@pytest.mark.parametrize("text, fragment", [
    ('[vehicle]\nmasss = { relative = 0.1 }\n', "unknown parameter; allowed: mass"),
    ('[vehicle]\nmass = { relative = -0.1 }\n', "vehicle.mass.relative"),
    ('[vehicle]\nmass = { relative = 0.1, distribution = "normal" }\n',
     "can produce a non-positive mass"),
    ('[vehicle]\nmass = { relative = 1.2 }\n', "can produce a non-positive mass"),
    ('[vehicle]\nmass = { relative = 0.1, absolute = 0.1 }\n', "exactly one of"),
    ('[initial_state]\nphi = { absolute = 2.0 }\n', "Euler singularity"),
    ('[oops]\n', "unknown key"),
])
def test_bad_study_files(tmp_path, text, fragment):
    study = tmp_path / "study.toml"
    study.write_text(text)
    out = tmp_path / "out"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "3", "--study", str(study),
                              "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert fragment in " ".join(res.output.split()) and "study.toml" in res.output
    assert not out.exists()


def test_zero_runs_and_diverged_runs(tmp_path):
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "0", "--out",
                              str(tmp_path / "a")])
    assert res.exit_code == 2 and "--runs" in res.output and not (tmp_path / "a").exists()
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "50000000", "--out",
                              str(tmp_path / "a")])
    assert res.exit_code == 2 and "more than half the memory" in " ".join(res.output.split())
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no partial folder either
    study = tmp_path / "heavy.toml"  # a mass far off nominal: SMC loses the plant
    study.write_text('[vehicle]\nmass = { relative = 0.9 }\n[disturbance]\n'
                     'spread = { relative = 0.9 }\n')
    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "6", "--controllers",
                              "smc,pidsmc", "--duration", "3", "--study", str(study), "--out",
                              str(out)])
    assert res.exit_code == 0, res.output
    for name in ("runs.csv", "summary.csv", "summary.json", "report.html", "COMPLETE",
                 "study.toml", "scenario.toml", "run.toml"):
        assert (out / name).is_file()
    assert (out / "figures" / "distributions.png").is_file()
    lines = (out / "runs.csv").read_text().splitlines()
    assert len(lines) == 1 + 12
    for name in ("vehicle.toml", "nominal.toml", "MANIFEST.json"):  # the nominal is recorded
        assert (out / name).is_file()
    # per controller: completed and diverged counts beside the statistics of the completed runs
    import csv

    summary = list(csv.DictReader((out / "summary.csv").open()))
    for c in ("smc", "pidsmc"):
        mine = [r for r in csv.DictReader((out / "runs.csv").open()) if r["controller"] == c]
        ok = sum(r["status"] == "ok" for r in mine)
        row = next(r for r in summary if r["controller"] == c and r["metric"] == "rmse_pos")
        assert (int(row["completed"]), int(row["diverged"])) == (ok, 6 - ok)
    assert "completed" in res.output and "diverged" in res.output  # the printed table too
    html = (out / "report.html").read_text()
    assert "completed" in html and "diverged" in html


def test_sweep_over_mass_and_gain(tmp_path):
    out = tmp_path / "sw"
    res = runner.invoke(app, ["sweep", "scenario2", "--controllers", "pidsmc", "--duration", "2",
                              "--param", "mass=0.3:0.7:3", "--param", "gains.zeta=0.05:0.4:2",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    rows = (out / "points.csv").read_text().splitlines()
    assert len(rows) == 1 + 6
    bad = runner.invoke(app, ["sweep", "scenario2", "--controllers", "bsc", "--param",
                              "gains.zeta=0.05:0.4:2", "--out", str(tmp_path / "b")])
    assert bad.exit_code == 2 and "has no gain 'zeta'" in bad.output
    assert not (tmp_path / "b").exists()


def test_parquet_tables_equal_the_csv_tables(tmp_path):
    import csv

    import pyarrow.parquet as pq

    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "4", "--controllers",
                              "bsc,pidsmc", "--duration", "1", "--parquet", "--out", str(out)])
    assert res.exit_code == 0, res.output
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    table = pq.read_table(out / "runs.parquet").to_pylist()
    assert len(table) == len(rows) == 8
    assert list(table[0]) == list(rows[0])  # same columns, same order
    for got, want in zip(table, rows, strict=True):
        assert got["controller"] == want["controller"] and got["status"] == want["status"]
        assert got["rmse_pos"] == float(want["rmse_pos"])  # full precision in both
    sw = tmp_path / "sw"
    res = runner.invoke(app, ["sweep", "scenario2", "--controllers", "bsc", "--duration", "1",
                              "--param", "mass=0.4:0.6:3", "--parquet", "--out", str(sw)])
    assert res.exit_code == 0, res.output
    assert pq.read_table(sw / "points.parquet").num_rows == 3


def test_parquet_without_pyarrow_is_refused_before_running(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow -> ImportError
    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "2", "--parquet", "--out",
                              str(out)])
    assert res.exit_code == 2
    assert "--parquet" in res.output and "quadrobust[parquet]" in res.output
    assert not out.exists() and list(tmp_path.iterdir()) == []
