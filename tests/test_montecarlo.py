"""Monte Carlo: common random numbers, batch = single, determinism, statistics, bad studies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.analysis.intervals import wilson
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


def _mass_study(folder):
    path = folder / "mass.toml"
    path.write_text("[vehicle]\nmass = { relative = 0.1 }\n")
    return path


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
    ("[actuators]\nmotor_time_constant = { min = 0.0, max = 0.05 }\n",
     "key 'actuators.motor_time_constant': a range from 0 s draws time constants shorter than the "
     "RK sub-step 0.001 s"),
    ("[actuators]\nmotor_time_constant = { min = 0.0002, max = 0.05 }\n",
     "key 'actuators.motor_time_constant': 0.0002 s is shorter than the RK sub-step 0.001 s"),
    ("[actuators]\nmotor_time_constant = { min = 0.0005, max = 0.0005 }\n",
     "key 'actuators.motor_time_constant': 0.0005 s is shorter than the RK sub-step 0.001 s"),
    ("[actuators]\nmotor_time_constant = { min = 0.05, max = 0.01 }\n",
     "key 'actuators.motor_time_constant': Value error, max (0.01) must be >= min (0.05)"),
    ("[actuators]\nmotor_time_constant = { min = 0.01, max = 20.0 }\n",
     "key 'actuators.motor_time_constant.max': Input should be less than or equal to 10"),
])
def test_bad_study_files(tmp_path, text, fragment):
    study = tmp_path / "study.toml"
    study.write_text(text)
    out = tmp_path / "out"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "3", "--study", str(study),
                              "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert fragment in " ".join(res.output.split()) and "study.toml" in res.output
    assert not out.exists() and list(tmp_path.iterdir()) == [study]


def test_zero_runs_and_diverged_runs(tmp_path):
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "0", "--out",
                              str(tmp_path / "a")])
    assert res.exit_code == 2 and "--runs" in res.output and not (tmp_path / "a").exists()
    study = tmp_path / "heavy.toml"  # a mass far off nominal: SMC loses the plant
    study.write_text('[vehicle]\nmass = { relative = 0.9 }\n[disturbance]\n'
                     'spread = { relative = 0.9 }\n')
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "50000000", "--study",
                              str(study), "--out", str(tmp_path / "a")])
    assert res.exit_code == 2 and "more than half the memory" in " ".join(res.output.split())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["heavy.toml"]  # no partial folder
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
        assert int(row["failed"]) >= 6 - ok and int(row["runs"]) == 6
        assert float(row["failure_rate_low"]) <= float(row["failure_rate"]) \
            <= float(row["failure_rate_high"])
        assert (float(row["divergence_rate_low"]), float(row["divergence_rate_high"])) == \
            pytest.approx(wilson(6 - ok, 6))
        if ok >= 2:
            assert float(row["mean_low"]) <= float(row["mean"]) <= float(row["mean_high"])
            assert float(row["cvar10_low"]) <= float(row["cvar10"]) <= float(row["cvar10_high"])
    flat = " ".join(res.output.split())
    for word in ("completed", "diverged", "failed", "CI", "Wilson", "bootstrap"):
        assert word in flat, word  # the printed tables too
    html = (out / "report.html").read_text()
    for word in ("completed", "diverged", "95% CI", "Wilson", "3-D RMSE [m]", "mean [m]"):
        assert word in html, word
    import tomllib

    run = tomllib.loads((out / "run.toml").read_text())["run"]
    assert run["sampling"] == "random" and "percentile bootstrap" in run["intervals"]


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
                              "bsc,pidsmc", "--duration", "1", "--parquet", "--study",
                              str(_mass_study(tmp_path)), "--out", str(out)])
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
    study = _mass_study(tmp_path)
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "2", "--parquet", "--study",
                              str(study), "--out", str(out)])
    assert res.exit_code == 2
    assert "--parquet" in res.output and "quadrobust[parquet]" in res.output
    assert not out.exists() and list(tmp_path.iterdir()) == [study]


# --- a study that varies nothing is refused ----------------------------------------------------


@pytest.mark.parametrize("study_text", [None, "[vehicle]\nmass = { relative = 0.0 }\n"
                                        "[initial_state]\nphi = { relative = 0.5 }\n"
                                        "[weather]\nlatency = { min = 2, max = 2 }\n"])
def test_a_study_that_varies_nothing_is_refused(tmp_path, study_text):
    """No study, or one whose spreads are all zero (a relative spread of phi0 = 0 is zero, a
    latency range of one value is a constant), on a scenario without turbulence or noise."""
    args = ["montecarlo", "scenario2", "--runs", "5", "--out", str(tmp_path / "mc")]
    if study_text is not None:
        (tmp_path / "zero.toml").write_text(study_text)
        args += ["--study", str(tmp_path / "zero.toml")]
    before = sorted(tmp_path.iterdir())
    res = runner.invoke(app, args)
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "nothing varies between the runs" in flat and "--runs 1" in flat
    assert "same plant" in flat and "quadrobust init study" in flat
    assert ("--study" if study_text is None else "zero.toml") in flat
    assert sorted(tmp_path.iterdir()) == before  # nothing written, no partial folder


def test_one_run_without_a_study_is_the_nominal_run(tmp_path):
    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "1", "--controllers", "bsc",
                              "--duration", "0.5", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "one nominal run per controller" in " ".join(res.output.split())
    import csv

    row = next(csv.DictReader((out / "summary.csv").open()))
    assert (row["runs"], row["completed"], row["n"]) == ("1", "1", "1")
    assert row["mean_low"] == "" or row["mean_low"] == "nan"  # one run: no interval


def test_the_scenarios_own_randomness_counts_as_variation():
    from quadrobust.analysis.study_variation import what_varies

    def varies(name, study=None):
        loaded = load_scenario(name, duration=0.5)
        return what_varies(validate(Study, study or {}, "test"), loaded.vehicle,
                           compile_scenario(loaded))

    assert varies("scenario2") == []
    assert any("turbulence" in v for v in varies("helix_turbulence"))
    assert any("sensor noise" in v for v in varies("scenario2_realistic"))
    assert varies("scenario2_realistic", {"weather": {"noise_scale": {"nominal": 0.0}}}) == []
    assert varies("scenario2", {"vehicle": {"mass": {"absolute": 0.01}}}) == ["vehicle.mass"]
    assert varies("scenario2", {"weather": {"latency": {"min": 0, "max": 1}}}) == \
        ["weather.latency"]
    # a spread relative to a nominal of 0 is zero: psi starts at 0.5, x at 0.5, phi at 0
    assert varies("scenario2", {"initial_state": {"phi": {"relative": 0.3}}}) == []


# --- sampling methods -------------------------------------------------------------------------

UNIFORM = {"vehicle": {"mass": {"relative": 0.2}, "Ixx": {"absolute": 1e-3}},
           "initial_state": {"x": {"absolute": 0.3}}, "weather": {"latency": {"min": 0, "max": 3}}}


def _design(method, n, seed=5, study=UNIFORM):
    loaded = load_scenario("scenario2", duration=1.0)
    st = validate(Study, {**study, "study": {"sampling": method}}, "test")
    return sample_runs(st, loaded.vehicle, compile_scenario(loaded).x0, n, seed), loaded


def _unit(samples, loaded):
    """The uniform coordinate of each sampled quantity, inverted from its value."""
    v = loaded.vehicle
    return np.array([[(s["mass"] / v.mass - 0.8) / 0.4, (s["Ixx"] - v.Ixx + 1e-3) / 2e-3,
                      (s["x0_x"] - 0.5 + 0.3) / 0.6] for s in samples])


@pytest.mark.parametrize("method, n", [("latin_hypercube", 12), ("sobol", 16)])
def test_designs_put_one_run_in_each_stratum(method, n):
    (plants, _, _, samples, _), loaded = _design(method, n)
    u = _unit(samples, loaded)
    for j in range(u.shape[1]):  # each of the n strata of every coordinate holds one run
        assert sorted(np.floor(u[:, j] * n).astype(int)) == list(range(n)), (method, j)
    lat = np.array([s["latency"] for s in samples])
    assert set(lat) <= {0.0, 1.0, 2.0, 3.0}
    assert np.all(np.bincount(lat.astype(int), minlength=4) == n // 4)  # 4 equal strata
    np.testing.assert_array_equal(plants[:, 0], [s["mass"] for s in samples])


def test_sobol_balance_in_two_dimensions_and_determinism():
    from quadrobust.analysis.sampling import unit_points

    u = unit_points("sobol", 64, 3, seed=11)
    for a, b in ((0, 1), (0, 2), (1, 2)):  # every 8 x 8 box of a (0, 6, 2)-net holds one
        boxes = np.floor(u[:, [a, b]] * 8).astype(int)
        assert np.all(np.bincount(boxes[:, 0] * 8 + boxes[:, 1], minlength=64) == 1)
    np.testing.assert_array_equal(u, unit_points("sobol", 64, 3, seed=11))
    assert not np.array_equal(u, unit_points("sobol", 64, 3, seed=12))
    for method in ("latin_hypercube", "sobol"):
        (a, *_), _ = _design(method, 8)
        (b, *_), _ = _design(method, 8)
        (c, *_), _ = _design(method, 8, seed=6)
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)


def test_a_coordinate_maps_through_the_random_draws_inverse_cdf():
    from quadrobust.analysis.study_config import Spread, _draw, from_uniform

    for spread in (Spread(relative=0.2), Spread(absolute=0.1, distribution="normal",
                                                 truncate=2.0)):
        u = np.random.default_rng(3).random()
        assert from_uniform(spread, 0.5, u) == _draw(np.random.default_rng(3), spread, 0.5)
    z = from_uniform(Spread(absolute=1.0, distribution="normal"), 0.0, 0.975)
    assert z == pytest.approx(1.959963984540054, rel=1e-9)  # the untruncated normal's quantile
    assert math.isfinite(from_uniform(Spread(absolute=1.0, distribution="normal"), 0.0, 0.0))


def test_sampling_option_run_toml_and_resume(tmp_path):
    import tomllib

    study = _mass_study(tmp_path)
    base = ["montecarlo", "scenario2", "--controllers", "bsc", "--duration", "0.3", "--study",
            str(study)]
    res = runner.invoke(app, [*base, "--runs", "6", "--sampling", "sobol", "--out",
                              str(tmp_path / "a")])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2 and "--runs" in flat and "power-of-two" in flat and "4 or 8" in flat
    res = runner.invoke(app, [*base, "--runs", "4", "--sampling", "halton", "--out",
                              str(tmp_path / "a")])
    assert res.exit_code == 2 and "--sampling" in res.output and "latin_hypercube" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mass.toml"]
    res = runner.invoke(app, [*base, "--runs", "4", "--sampling", "latin_hypercube", "--out",
                              str(tmp_path / "lhs")])
    assert res.exit_code == 0, res.output
    run = tomllib.loads((tmp_path / "lhs" / "run.toml").read_text())["run"]
    saved = tomllib.loads((tmp_path / "lhs" / "study.toml").read_text())
    assert run["sampling"] == saved["study"]["sampling"] == "latin_hypercube"
    # an interrupted Latin hypercube job resumes only as a Latin hypercube job
    from quadrobust.analysis.study_config import load_study, with_sampling
    from quadrobust.experiments.montecarlo import run_montecarlo
    from quadrobust.io.resumable import partial_folder

    def stop(done, total, what):
        raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(load_scenario("scenario2", duration=0.3), ["bsc"], 4, 0,
                       with_sampling(load_study(str(study)), "latin_hypercube"), str(study),
                       cut, chunk=2, progress=stop)
    job = (partial_folder(cut) / "job.json").read_bytes()
    for other in ("random", "sobol"):
        res = runner.invoke(app, ["montecarlo", "--resume", str(cut), "--sampling", other])
        flat = " ".join(res.output.split())
        assert res.exit_code == 2 and "--sampling" in flat and "disagrees" in flat, res.output
        assert (partial_folder(cut) / "job.json").read_bytes() == job and not cut.exists()
    res = runner.invoke(app, ["montecarlo", "--resume", str(cut), "--sampling",
                              "latin_hypercube"])
    assert res.exit_code == 0, res.output
    assert (cut / "runs.csv").read_text() == (tmp_path / "lhs" / "runs.csv").read_text()


# --- the motor time constant as a sweep axis -----------------------------------------------------


def _with_motors(loaded, tau):
    from quadrobust.scenario.config import LoadedScenario

    act = loaded.config.actuators.model_copy(update={"motor_time_constant": tau})
    return LoadedScenario(loaded.config.model_copy(update={"actuators": act}), loaded.vehicle,
                          loaded.source)


def test_a_sweep_over_the_motor_time_constant_flies_each_point_with_its_own_motors(tmp_path):
    """--param motor_time_constant: each grid point has the metrics, bit for bit, of the
    scenario with that constant in its [actuators] (0: rotors without dynamics), points with
    and without motors in one batch; the column carries its unit in the report."""
    import csv

    out = tmp_path / "sw"
    res = runner.invoke(app, ["sweep", "scenario2", "--controllers", "bsc,smc", "--duration",
                              "2", "--param", "motor_time_constant=0:0.06:4", "--out", str(out)])
    assert res.exit_code == 0, res.output
    with open(out / "points.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 8
    loaded = load_scenario("scenario2", duration=2.0)
    for row in rows:
        tau = float(row["motor_time_constant"])
        alone = simulate_batch(_with_motors(loaded, tau), row["controller"], n_runs=1)
        assert float(row["rmse_pos"]) == alone.metrics(0)["rmse_pos"], row
    by_tau = {float(r["motor_time_constant"]): float(r["rmse_pos"]) for r in rows
              if r["controller"] == "bsc"}
    assert np.allclose(sorted(by_tau), [0.0, 0.02, 0.04, 0.06], rtol=0, atol=1e-15)
    assert len(set(by_tau.values())) == 4
    assert "motor_time_constant [s]" in (out / "report.html").read_text()


@pytest.mark.parametrize(("axis", "scenario", "says"), [
    ("motor_time_constant=-0.01:0.02:3", "scenario2", "-0.01 s: a motor time constant is from 0"),
    ("motor_time_constant=0:20:2", "scenario2", "20 s: a motor time constant is from 0 to 10 s"),
    ("motor_time_constant=0.0002:0.02:2", "scenario2", "0.0002 s is shorter than the RK sub-step"),
])
def test_a_motor_time_constant_out_of_bounds_is_refused_before_anything_is_written(
        tmp_path, axis, scenario, says):
    out = tmp_path / "sw"
    res = runner.invoke(app, ["sweep", scenario, "--controllers", "bsc", "--duration", "1",
                              "--param", axis, "--out", str(out)])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "--param" in flat and f"motor_time_constant = {says}" in flat
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_per_run_motor_time_constants_are_checked_by_the_batch_api():
    from quadrobust.errors import ConfigError
    from quadrobust.scenario.config import LoadedScenario

    loaded = load_scenario("scenario2", duration=0.5)
    for bad, got in ((np.zeros((3, 2)), "got shape (3, 2), dtype float64"),
                     (["0.02", "0.03", "0.04"], "got shape (3,), dtype <U4"),
                     ([True, False, True], "got shape (3,), dtype bool"),
                     ([None, 0.02, 0.03], "got shape (3,), dtype object"),
                     ([0.02 + 1j] * 3, "got shape (3,), dtype complex128"),
                     ([[0.02], [0.03, 0.04], [0.0]], "got list")):
        with pytest.raises(ConfigError) as refused:
            simulate_batch(loaded, "bsc", n_runs=3, motor_tau=bad)
        assert str(refused.value) == ("motor_tau: expected a 1-D array of motor time constants "
                                      f"in s, one number per run; {got}")
    for kw, says in (({"n_runs": 3, "motor_tau": 0.02}, "3 values, got 1"),
                     ({"n_runs": 2, "motor_tau": []}, "2 values, got 0"),
                     ({"dist_scale": np.ones((2, 6)), "motor_tau": [0.02] * 3}, "2 values, got 3")):
        with pytest.raises(ConfigError, match=rf"motor_tau: expected one value per run, {says}"):
            simulate_batch(loaded, "bsc", **kw)
    with pytest.raises(ConfigError, match="motor_tau: a batch needs at least one run"):
        simulate_batch(loaded, "bsc", motor_tau=[])
    one = simulate_batch(loaded, "bsc", motor_tau=0.02)  # a number: one run
    assert one.accumulators.shape[0] == 1
    with pytest.raises(ConfigError, match=r"motor_tau: nan s \(run 1\): a motor time constant"):
        simulate_batch(loaded, "bsc", n_runs=2, motor_tau=np.array([0.02, np.nan]))
    lagged = _with_motors(loaded, 0.02)
    act = lagged.config.actuators.model_copy(update={"max_acceleration": 5000.0})
    accel = LoadedScenario(lagged.config.model_copy(update={"actuators": act}), lagged.vehicle,
                           lagged.source)
    with pytest.raises(ConfigError, match=r"0 s \(run 0\): the scenario's "
                       r"actuators.max_acceleration needs motor dynamics"):
        simulate_batch(accel, "bsc", n_runs=2, motor_tau=np.array([0.0, 0.03]))
    both = simulate_batch(loaded, "bsc", motor_tau=np.array([0.03, 0.0]), log_every=50)
    for i, tau in enumerate((0.03, 0.0)):
        alone = simulate_batch(_with_motors(loaded, tau), "bsc", n_runs=1, log_every=50)
        assert np.array_equal(both.accumulators[i], alone.accumulators[0])
        assert np.array_equal(both.logs[i], alone.logs[0])


def test_the_report_flies_the_worst_run_again_with_its_own_sensor_stream(tmp_path, monkeypatch):
    """The Monte Carlo report's worst-run trace is that run as the study flew it: on a scenario
    with sensor noise each run has its own stream, and the run flown again for the figure has
    the row's metrics bit for bit (it was flown with the scenario's one stream before)."""
    from quadrobust.analysis.study_config import load_study
    from quadrobust.experiments.montecarlo import study_plan
    from quadrobust.report import montecarlo_report as R

    loaded = load_scenario("scenario2_realistic", duration=2.0)
    plan, base = study_plan(load_study(str(_mass_study(tmp_path))), loaded, 6, 3, None)
    assert plan.sensors is not None
    rows = run_plan(loaded, ["bsc"], plan, base.pack())
    flown = []
    real = R.simulate_batch
    monkeypatch.setattr(R, "simulate_batch", lambda *a, **k: flown.append(real(*a, **k)) or
                        flown[-1])
    traces = R._worst_traces(loaded, ["bsc"], rows, plan, base.pack())
    i = traces["bsc"][2]
    assert flown[0].metrics(0)["rmse_pos"] == rows[i]["rmse_pos"]


@pytest.mark.parametrize("sampling", ["random", "sobol"])
def test_a_study_draws_each_runs_motor_time_constant_from_its_range(tmp_path, sampling):
    """[actuators] motor_time_constant = { min, max }: each run's constant drawn uniformly in
    the range (a column of runs.csv), and the run flown with those motors: its metrics are
    those of the scenario with that constant in its [actuators], bit for bit."""
    import csv

    study = tmp_path / "lag.toml"
    study.write_text("[actuators]\nmotor_time_constant = { min = 0.01, max = 0.05 }\n")
    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--runs", "8", "--controllers", "bsc",
                              "--duration", "1", "--sampling", sampling, "--study", str(study),
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    taus = [float(r["motor_time_constant"]) for r in rows]
    assert all(0.01 <= t <= 0.05 for t in taus) and len(set(taus)) == 8
    import xarray as xr

    with xr.open_dataset(out / "runs.nc") as ds:  # the column's unit in the dataset
        assert ds["motor_time_constant"].attrs["units"] == "s"
    report = (out / "report.md").read_text()  # the report says what varied
    assert "motor time constant: uniform from 0.01 to 0.05 s per run" in report
    assert "nothing varies" not in report
    assert max(taus) - min(taus) > 0.02  # spread over the range, not bunched
    loaded = load_scenario("scenario2", duration=1.0)
    for r in rows[:3]:
        alone = simulate_batch(_with_motors(loaded, float(r["motor_time_constant"])), "bsc",
                               n_runs=1)
        assert float(r["rmse_pos"]) == alone.metrics(0)["rmse_pos"], r
