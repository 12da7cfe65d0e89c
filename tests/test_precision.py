"""The float32 lane batch (engine/precision.py): the chapter runs within stated tolerances of
float64, the same bits whatever the block, batch or thread count, lanes that diverge stopped
as in float64, refusals that name what float32 does not cover, and a study that records it."""

from __future__ import annotations

import numpy as np
import pytest
from test_lane_engine import _varied

from quadrobust.engine.lanes import FLOAT32_CONTROLLERS, LANE_ENGINE
from quadrobust.engine.simulate import simulate_batch
from quadrobust.errors import ConfigError
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario

# float32 against float64 on the chapter runs (docs/lanes.md states the measured errors; these
# bounds are a few times the largest seen): the position RMSE relative to itself; every metric
# relative to itself or to a thousandth of its family's largest (itae_psi against itae_x: a
# float32 angle near 1 rad resolves 6e-8, so an error metric of a small yaw error is coarse).
# SMC's sign law chatters, and its input metrics follow the chatter.
RMSE_TOLERANCE = 2e-3
METRIC_TOLERANCE = {"bsc": 5e-2, "pidsmc": 1e-1, "smc": 5e-1}  # of each metric family's largest


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
@pytest.mark.parametrize("controller", FLOAT32_CONTROLLERS)
def test_float32_flies_the_chapter_runs_within_tolerance_of_float64(scenario, controller):
    loaded = load_scenario(scenario, duration=20.0)
    args = _varied(loaded, 10, seed=1)
    r64 = simulate_batch(loaded, controller, **args)
    r32 = simulate_batch(loaded, controller, precision="float32", **args)
    assert r64.engine == LANE_ENGINE
    assert r32.engine == f"{LANE_ENGINE}, float32"
    np.testing.assert_array_equal(r32.status[:, 0], r64.status[:, 0])
    assert not np.array_equal(r32.accumulators, r64.accumulators)  # float32 did fly
    for i in range(10):
        m64, m32 = r64.metrics(i), r32.metrics(i)
        assert m32["rmse_pos"] == pytest.approx(m64["rmse_pos"], rel=RMSE_TOLERANCE)
        for k, v in m64.items():  # relative to the value, or to its family's largest / 1000
            floor = 1e-3 * max(abs(m64[j]) for j in m64 if j.split("_")[0] == k.split("_")[0])
            scale = max(abs(v), floor, 1e-12)
            assert abs(m32[k] - v) <= METRIC_TOLERANCE[controller] * scale, \
                (k, m32[k], v, abs(m32[k] - v) / scale)


def test_float32_bits_do_not_depend_on_blocks_batches_or_threads():
    loaded = load_scenario("scenario1", duration=5.0)
    args = _varied(loaded, 21, seed=3)
    whole = simulate_batch(loaded, "bsc", precision="float32", **args)
    one = simulate_batch(loaded, "bsc", precision="float32", threads=1, **args)
    np.testing.assert_array_equal(one.accumulators, whole.accumulators)
    # runs 5..16 alone: other blocks, other places in a block, a padded last block
    part = simulate_batch(loaded, "bsc", precision="float32",
                          **{k: v[5:17] for k, v in args.items()})
    np.testing.assert_array_equal(part.accumulators, whole.accumulators[5:17])
    np.testing.assert_array_equal(part.status, whole.status[5:17])


def test_float32_logs_match_its_metrics_run_and_the_float64_trace():
    loaded = load_scenario("scenario2", duration=5.0)
    r64 = simulate_batch(loaded, "smc", n_runs=2, log_every=10)
    r32 = simulate_batch(loaded, "smc", n_runs=2, log_every=10, precision="float32")
    assert r32.logs.dtype == np.float64 and r32.logs.shape == r64.logs.shape
    x = r32.columns.index("x")
    np.testing.assert_allclose(r32.logs[:, :, x], r64.logs[:, :, x], atol=1e-3)  # m, SMC at 5 s
    assert not np.array_equal(r32.logs, r64.logs)


def test_a_diverging_float32_lane_stops_as_in_float64_while_the_others_fly_on():
    loaded = load_scenario("scenario1", duration=10.0)
    ds = np.ones((9, 6))
    ds[4] = 400.0  # one run pushed far out
    r64 = simulate_batch(loaded, "pidsmc", n_runs=9, dist_scale=ds)
    r32 = simulate_batch(loaded, "pidsmc", n_runs=9, dist_scale=ds, precision="float32")
    assert r64.status[4, 0] != 0 and np.all(np.delete(r64.status[:, 0], 4) == 0)
    np.testing.assert_array_equal(r32.status[:, 0], r64.status[:, 0])
    assert r32.status[4, 2] == pytest.approx(r64.status[4, 2], abs=0.05)
    np.testing.assert_allclose(r32.accumulators[0], r64.accumulators[0], rtol=1e-2, atol=1e-6)


@pytest.mark.parametrize(("kwargs", "expected"), [
    ({"controller": "lqr"}, "controller 'lqr' has no float32 lane form (float32 covers bsc, "
                            "smc, pidsmc)"),
    ({"plant_model": "rigid_body"}, "plant 'rigid_body' has no float32 lane form"),
    ({"scenario": "scenario1_realistic"}, "plant 'rigid_body' has no float32 lane form"),
    ({"scenario": "helix_turbulence"}, "float32 covers mean wind and gusts, not turbulence"),
    ({"duration": 1100.0, "n_runs": 1}, "float32 flies runs of fewer than 1048576 samples"),
    ({"motor_tau": np.full(2, 0.02)}, "without motor dynamics"),
    ({"lanes": False}, "the per-vehicle batch was asked for"),
])
def test_float32_refuses_what_it_does_not_cover_with_the_reason(kwargs, expected):
    """Each refusal with its own reason (a sensed scenario below)."""
    args = {"scenario": "scenario1", "controller": "bsc", "n_runs": 2, "duration": 0.5,
            "precision": "float32", **kwargs}
    with pytest.raises(ConfigError) as err:
        simulate_batch(args.pop("scenario"), args.pop("controller"), **args)
    assert err.value.source == "precision"
    assert expected in str(err.value) and "float64" in str(err.value)


def test_float32_refuses_the_sensor_model(tmp_path):
    from importlib.resources import files

    text = (files("quadrobust.scenario.builtin") / "scenario1.toml").read_text()
    path = tmp_path / "sensed.toml"
    path.write_text(text + "\n[sensors]\nlatency = 2\nposition = { noise = 0.002 }\n")
    with pytest.raises(ConfigError, match="float32 covers perfect sensing only"):
        simulate_batch(load_scenario(str(path), duration=0.5), "bsc", n_runs=2,
                       precision="float32")


def test_a_batch_setup_with_an_unknown_precision_is_refused_not_flown_in_float64():
    from dataclasses import replace

    from quadrobust.engine.simulate import prepare_batch, run_prepared

    setup, runs = prepare_batch("scenario1", "bsc", n_runs=2, duration=0.1)
    with pytest.raises(ConfigError, match="precision: expected one of float64, float32"):
        run_prepared(replace(setup, precision="float16"), runs)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_float32_flies_gusts_and_other_tableaux_within_tolerance(integrator):
    from test_lane_engine import _integrated

    loaded = _integrated(load_scenario("scenario1_gusts", duration=10.0), integrator)
    args = _varied(loaded, 9, seed=4)
    r64 = simulate_batch(loaded, "bsc", **args)
    r32 = simulate_batch(loaded, "bsc", precision="float32", **args)
    assert r32.engine == f"{LANE_ENGINE}, float32" and r64.engine == LANE_ENGINE
    assert setup_wind_on(loaded)
    np.testing.assert_array_equal(r32.status[:, 0], r64.status[:, 0])
    for i in range(9):
        assert r32.metrics(i)["rmse_pos"] == pytest.approx(r64.metrics(i)["rmse_pos"],
                                                          rel=RMSE_TOLERANCE)
    assert not np.array_equal(r32.accumulators, r64.accumulators)


def setup_wind_on(loaded) -> bool:
    return bool(compile_scenario(loaded).weather.wind_on)


def test_float32_twins_compute_in_float32(monkeypatch):
    """Kernels of a law, the cascade, the plant and the metrics compiled afresh as float32
    twins hold no double arithmetic: a float constant or an integer operand left in the
    source would promote a float32 (benchmarks/float32_lanes.py --audit counts the whole)."""
    import re

    from numba import float32, types

    from quadrobust.control import bsc, cascade
    from quadrobust.engine import kernel, precision
    from quadrobust.lanes import LaneViewType
    from quadrobust.model import layout as L
    from quadrobust.model import plant

    monkeypatch.setattr(precision, "CACHE", False)
    monkeypatch.setattr(precision, "_twins", {})  # fresh twins, so their code can be read
    monkeypatch.setattr(precision, "_modules", {})
    view = LaneViewType(float32)
    params = types.UniTuple(float32, L.N_PARAMS)
    wind = types.UniTuple(float32, 3)
    cases = [
        (bsc.feedback, (view, types.int64, types.int64, float32, float32, view,
                        types.int64)),
        (cascade.attitude_from_virtual, (float32, float32, float32, float32, view)),
        (cascade.wrap_angle, (float32,)),
        (plant.drift_air, (view, wind, float32, view, view)),
        (kernel._accumulate, (view, types.int64, float32, view, view, view, view, view, view,
                              params)),
    ]
    double = re.compile(r"= (fadd|fsub|fmul|fdiv)(?: \w+)* (<\d+ x )?double")
    for d, sig in cases:
        twin = precision.twin32(d)
        twin.compile(sig)
        code = twin.inspect_llvm(twin.signatures[-1])
        assert re.search(r"= fmul(?: \w+)* float", code), d.py_func.__name__  # float32 math
        assert not double.findall(code), d.py_func.__name__

@pytest.mark.parametrize("bad", ["float16", "f32", "", None, 32])
def test_an_unknown_precision_is_refused_by_name(bad):
    with pytest.raises(ConfigError, match="precision: expected one of float64, float32"):
        simulate_batch("scenario1", "bsc", n_runs=1, duration=0.1, precision=bad)


# --- studies: --precision on montecarlo and sweep -------------------------------------------

def _study(folder):
    path = folder / "study.toml"
    path.write_text("[vehicle]\nmass = { relative = 0.2 }\n")
    return str(path)


def test_a_float32_study_records_its_precision_and_reruns_in_it_bit_for_bit(tmp_path):
    import tomllib

    from typer.testing import CliRunner

    from quadrobust.cli import app

    runner = CliRunner()
    out = tmp_path / "mc"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--controllers", "bsc,smc", "--runs",
                              "12", "--duration", "2", "--chunk", "5", "--study",
                              _study(tmp_path), "--precision", "float32", "--out", str(out)])
    assert res.exit_code == 0, res.output
    run = tomllib.loads((out / "run.toml").read_text())["run"]
    assert run["precision"] == "float32"
    assert run["engine"] == {"bsc": f"{LANE_ENGINE}, float32", "smc": f"{LANE_ENGINE}, float32"}
    assert "float32 arithmetic" in (out / "report.md").read_text()
    res = runner.invoke(app, ["rerun", str(out), "--runs", "12"])
    assert res.exit_code == 0, res.output  # identical: rerun flew float32 again
    # the same study in float64 differs (float32 did fly), within the tolerances above
    ref = tmp_path / "ref"
    res = runner.invoke(app, ["montecarlo", "scenario2", "--controllers", "bsc,smc", "--runs",
                              "12", "--duration", "2", "--study", _study(tmp_path), "--out",
                              str(ref)])
    assert res.exit_code == 0, res.output
    a, b = ((p / "runs.csv").read_text().splitlines() for p in (out, ref))
    assert a[0] == b[0] and a != b


def test_a_float32_sweep_records_its_precision_and_reruns_in_it(tmp_path):
    import tomllib

    from typer.testing import CliRunner

    from quadrobust.cli import app

    runner = CliRunner()
    out = tmp_path / "sw"
    res = runner.invoke(app, ["sweep", "scenario2", "--controllers", "pidsmc", "--param",
                              "mass=0.4:0.6:5", "--duration", "2", "--precision", "float32",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    run = tomllib.loads((out / "run.toml").read_text())["run"]
    assert run["precision"] == "float32" and run["engine"]["pidsmc"].endswith(", float32")
    assert "float32 arithmetic" in (out / "report.md").read_text()
    res = runner.invoke(app, ["rerun", str(out), "--runs", "5"])
    assert res.exit_code == 0, res.output


def test_a_resume_must_agree_with_the_precision_the_study_started_with(tmp_path):
    from typer.testing import CliRunner

    from quadrobust.analysis.study_config import Study
    from quadrobust.cli import app
    from quadrobust.config import validate
    from quadrobust.experiments.montecarlo import run_montecarlo
    from quadrobust.io.resumable import partial_folder

    study = validate(Study, {"vehicle": {"mass": {"relative": 0.2}}}, "test")
    loaded = load_scenario("scenario2", duration=1.0)
    calls = [0]

    def stop(done, total, what):
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_montecarlo(loaded, ["bsc"], 6, 1, study, "study", tmp_path / "cut", chunk=2,
                       progress=stop, precision="float32")
    runner = CliRunner()
    res = runner.invoke(app, ["montecarlo", "--resume", str(tmp_path / "cut"), "--precision",
                              "float64"])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "--precision" in flat and "'float64' given" in flat and "'float32'" in flat
    assert partial_folder(tmp_path / "cut").is_dir()  # the finished chunks are kept
    res = runner.invoke(app, ["montecarlo", "--resume", str(tmp_path / "cut")])
    assert res.exit_code == 0, res.output
    run_montecarlo(loaded, ["bsc"], 6, 1, study, "study", tmp_path / "full", chunk=2,
                   precision="float32")
    assert ((tmp_path / "cut" / "runs.csv").read_text()
            == (tmp_path / "full" / "runs.csv").read_text())  # float32 after the resume too


@pytest.mark.parametrize(("command", "extra", "expected"), [
    ("montecarlo", ["--controllers", "lqr"], "controller 'lqr' has no float32 lane form"),
    ("montecarlo", ["--plant", "rigid_body"], "plant 'rigid_body' has no float32 lane form"),
    ("sweep", ["--controllers", "se3"], "controller 'se3' has no float32 lane form"),
    ("sweep", ["--param", "motor_time_constant=0.01:0.03:3"], "without motor dynamics"),
])
def test_a_study_float32_does_not_cover_is_refused_before_anything_is_written(
        tmp_path, command, extra, expected):
    from typer.testing import CliRunner

    from quadrobust.cli import app

    out = tmp_path / "out"
    args = [command, "scenario1", "--duration", "1", "--precision", "float32", "--out", str(out)]
    if command == "montecarlo":
        args += ["--runs", "4", "--study", _study(tmp_path)]
    elif "--param" not in extra:
        args += ["--param", "mass=0.4:0.5:3"]
    res = CliRunner().invoke(app, args + extra)
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "--precision" in flat and expected in flat and "float64" in flat
    assert not out.exists() and not any(tmp_path.glob(".*out*"))


@pytest.mark.parametrize("command", ["montecarlo", "sweep"])
def test_an_unknown_precision_on_the_command_line_is_refused(tmp_path, command):
    from typer.testing import CliRunner

    from quadrobust.cli import app

    out = tmp_path / "out"
    res = CliRunner().invoke(app, [command, "scenario1", "--precision", "float16", "--param",
                                   "mass=0.4:0.5:3", "--out", str(out)]
                             if command == "sweep" else
                             [command, "scenario1", "--precision", "float16", "--out", str(out)])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert "--precision: expected one of float64, float32; got 'float16'" in flat
    assert not out.exists()


# --- tune --precision: the search in float32, the reported objectives in float64 -------------

def _tune_args(tmp_path, out, *extra):
    return ["tune", "bsc", "--scenario", "scenario2", "--duration", "3", "--budget", "12",
            "--plants", "2", "--study", _study(tmp_path), "--seed", "3", "--out", str(out),
            *extra]


def test_a_float32_tune_searches_in_float32_and_reports_float64_objectives(tmp_path):
    import csv
    import json
    import tomllib

    from typer.testing import CliRunner

    from quadrobust.cli import app

    runner = CliRunner()
    res = runner.invoke(app, _tune_args(tmp_path, tmp_path / "t32", "--precision", "float32"))
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, _tune_args(tmp_path, tmp_path / "t64"))
    assert res.exit_code == 0, res.output
    b32, b64 = (json.loads((tmp_path / t / "breakdown.json").read_text()) for t in ("t32", "t64"))
    assert b32["precision"] == "float32" and b64["precision"] == "float64"
    assert b32["engine"] == f"{LANE_ENGINE}, float32; {LANE_ENGINE}"  # the search; the report
    assert b64["engine"] == LANE_ENGINE
    run = tomllib.loads((tmp_path / "t32" / "run.toml").read_text())["run"]
    assert run["precision"] == "float32"
    gains32, gains64 = ((tmp_path / t / "tuned_gains.toml").read_text() for t in ("t32", "t64"))
    assert "search flew its batches in float32" in gains32
    assert "evaluated in float64" in (tmp_path / "t32" / "report.md").read_text()
    # each generation's objectives: float32's close to float64's, not the same bits
    h32, h64 = (list(csv.DictReader(open(tmp_path / t / "history.csv", encoding="utf-8")))
                for t in ("t32", "t64"))
    best32 = [float(r["generation_best"]) for r in h32]
    best64 = [float(r["generation_best"]) for r in h64]
    assert len(best32) == len(best64) == 2 and best32 != best64
    np.testing.assert_allclose(best32, best64, rtol=5e-3)
    # both searches chose the same gains here; the float32 tune reports their objective in
    # float64: float64's number to the bit, not the float32 search's
    assert gains32.partition("\n[")[2] == gains64.partition("\n[")[2]
    assert b32["objective_tuned"] == b64["objective_tuned"] == float(h64[-1]["best_so_far"])
    assert b32["objective_tuned"] != float(h32[-1]["best_so_far"])
    assert b32["breakdown_tuned"] == b64["breakdown_tuned"]
    assert b32["objective_tuned"] <= b32["objective_default"]
    res = runner.invoke(app, _tune_args(tmp_path, tmp_path / "again", "--precision", "float32"))
    assert res.exit_code == 0, res.output
    for name in ("history.csv", "tuned_gains.toml"):  # a float32 tune is deterministic
        assert (tmp_path / "again" / name).read_bytes() == (tmp_path / "t32" / name).read_bytes()


@pytest.mark.parametrize(("extra", "expected"), [
    (["--precision", "float32", "--plant", "rigid_body"],
     "plant 'rigid_body' has no float32 lane form"),
    (["--precision", "float16"], "--precision: expected one of float64, float32; got 'float16'"),
])
def test_a_tune_float32_does_not_cover_is_refused_before_anything_is_written(tmp_path, extra,
                                                                            expected):
    from typer.testing import CliRunner

    from quadrobust.cli import app

    out = tmp_path / "out"
    res = CliRunner().invoke(app, _tune_args(tmp_path, out, *extra))
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert expected in flat
    assert not out.exists() and not any(tmp_path.glob(".*out*"))
    res = CliRunner().invoke(app, ["tune", "lqr", "--scenario", "scenario2", "--precision",
                                   "float32", "--out", str(out)])
    assert res.exit_code == 2 and "controller 'lqr' has no float32 lane form" in \
        " ".join(res.output.split())
    assert not out.exists()


def test_a_tune_resume_must_agree_with_its_precision(tmp_path):
    from typer.testing import CliRunner

    from quadrobust.analysis.study_config import Study
    from quadrobust.analysis.tuning import Objective
    from quadrobust.cli import app
    from quadrobust.experiments.tune import run_tune

    args = ("bsc", [load_scenario("scenario2", duration=1.0)], Objective(), 16, 2, Study(), 1)
    calls = [0]

    def stop(*_):
        calls[0] += 1
        if calls[0] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_tune(*args, tmp_path / "cut", progress=stop, precision="float32")
    runner = CliRunner()
    res = runner.invoke(app, ["tune", "--resume", str(tmp_path / "cut"), "--precision",
                              "float64"])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2 and "--precision" in flat and "'float32'" in flat, res.output
    res = runner.invoke(app, ["tune", "--resume", str(tmp_path / "cut"), "--precision",
                              "FLOAT32"])  # not a precision at all: named as such
    assert res.exit_code == 2 and "--precision: expected one of float64, float32; got " \
        "'FLOAT32'" in " ".join(res.output.split()), res.output
    res = runner.invoke(app, ["tune", "--resume", str(tmp_path / "cut")])
    assert res.exit_code == 0, res.output
    run_tune(*args, tmp_path / "full", precision="float32")
    assert ((tmp_path / "cut" / "history.csv").read_text()
            == (tmp_path / "full" / "history.csv").read_text())  # float32 after the resume too


# --- the elementary kernels as the float32 twins run them -----------------------------------

def _float32_kernels():
    from numba import njit

    from quadrobust.engine.precision import twin32
    from quadrobust.model.elementary import asin, atan2, sincos

    s32, a32, t32 = twin32(sincos), twin32(asin), twin32(atan2)

    @njit
    def fly(x, y):
        out = np.empty((4, x.size), np.float32)
        for i in range(x.size):
            out[0, i], out[1, i] = s32(x[i])
            out[2, i] = a32(max(np.float32(-1.0), min(np.float32(1.0), x[i])))
            out[3, i] = t32(y[i], x[i])
        return out
    return fly


def _ulps(got, exact):
    return np.abs(got.astype(np.float64) - exact) / np.spacing(np.abs(exact.astype(np.float32)))


def test_float32_sin_cos_asin_atan2_against_libm_on_dense_grids_and_edges():
    """docs/lanes.md's errors: sin and cos within 0.75 ulp on |x| <= pi/4, and beyond within
    1.24 ulp of the argument or of the value, the larger (the float32 reduction by pi/2 costs
    about an ulp of the argument); asin within 2.4 ulp, atan2 within 1.6."""
    fly = _float32_kernels()
    x = np.linspace(-np.pi / 4, np.pi / 4, 200_001).astype(np.float32)
    out = fly(x, x[::-1].copy())
    xd = x.astype(np.float64)
    assert _ulps(out[0], np.sin(xd)).max() <= 1.0 and _ulps(out[1], np.cos(xd)).max() <= 1.0
    for half_width in (10.0, 1000.0, 1e5):
        x = np.linspace(-half_width, half_width, 200_001).astype(np.float32)
        out = fly(x, x)
        for got, exact in ((out[0], np.sin(x.astype(np.float64))),
                           (out[1], np.cos(x.astype(np.float64)))):
            room = 1.5 * np.maximum(np.spacing(np.abs(x)), np.spacing(np.abs(got)))
            assert np.all(np.abs(got - exact) <= room.astype(np.float64)), half_width
    x = np.linspace(-1.0, 1.0, 200_001).astype(np.float32)
    rng = np.random.default_rng(2)
    y = rng.uniform(-10.0, 10.0, x.size).astype(np.float32)
    xs = rng.uniform(-10.0, 10.0, x.size).astype(np.float32)
    out_a = fly(x, y)
    assert _ulps(out_a[2], np.arcsin(x.astype(np.float64))).max() <= 3.0
    out_t = fly(xs, y)
    assert _ulps(out_t[3], np.arctan2(y.astype(np.float64), xs.astype(np.float64))).max() <= 2.0
    edges = np.array([1.0, -1.0, 0.0, -0.0], np.float32)  # asin at +-1 and 0; atan2 quadrants
    out = fly(edges, np.array([0.0, 0.0, 1.0, -1.0], np.float32))
    np.testing.assert_array_equal(out[2], np.float32([np.pi / 2, -np.pi / 2, 0.0, -0.0]))
    np.testing.assert_array_equal(out[3], np.float32([0.0, np.pi, np.pi / 2, -np.pi / 2]))
    assert np.signbit(out[2, 3]) and not np.signbit(out[2, 2])
