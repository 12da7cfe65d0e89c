"""Tuning: CMA-ES wrapper on a known optimum, a bad start improves, seeds, theory bounds."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.analysis.study_config import Study
from quadrobust.analysis.tuning import Objective, cmaes, gains_at
from quadrobust.cli import app
from quadrobust.engine.lanes import LANE_ENGINE
from quadrobust.experiments.tune import Evaluator
from quadrobust.scenario.config import load_scenario

runner = CliRunner()


def test_cmaes_finds_a_known_optimum_inside_the_box():
    target = np.array([0.3, -1.2, 2.0, 0.7])

    def f(pop):
        return np.sum((pop - target) ** 2, axis=1)

    res = cmaes(f, np.zeros(4), np.full(4, -3.0), np.full(4, 3.0), budget=600, seed=3)
    assert res.evaluations <= 600
    np.testing.assert_allclose(res.best_x, target, atol=1e-2)
    again = cmaes(f, np.zeros(4), np.full(4, -3.0), np.full(4, 3.0), budget=600, seed=3)
    assert np.array_equal(res.best_x, again.best_x)  # same seed, same result


def _hover_z(make_scenario):
    return load_scenario(str(make_scenario(duration=15.0, disturbance='z = "1"')))


def test_bsc_offset_objective_reaches_the_closed_form_optimum(make_scenario):
    """RMSE under a constant d_z decreases with c1 c2 (e_ss = -d/(1 + c1 c2)): the optimum of
    the objective on the box is its upper corner, c = 10 x the defaults."""
    ev = Evaluator("bsc", [_hover_z(make_scenario)], Objective(position_itae=0.0, yaw_itae=0.0,
                   position_rmse=1.0, input_tv=0.0, feasibility=0.0), Study(), 1, 0)
    space = ev.space
    res = cmaes(ev, space.x0, space.lower, space.upper, budget=160, seed=0)
    tuned = gains_at(space, ev.default, res.best_x)
    corner = gains_at(space, ev.default, space.upper)
    f_corner = ev(np.array([space.upper]))[0]
    assert res.best_f <= 1.1 * f_corner
    assert tuned.gains.z.c1 * tuned.gains.z.c2 >= 0.5 * corner.gains.z.c1 * corner.gains.z.c2


def test_a_bad_start_improves(make_scenario):
    ev = Evaluator("pidsmc", [_hover_z(make_scenario)], Objective(), Study(), 1, 0)
    space = ev.space
    bad = space.lower + 0.05 * (space.upper - space.lower)  # gains near their lower bounds
    f_bad = ev(np.array([bad]))[0]
    res = cmaes(ev, bad, space.lower, space.upper, budget=120, seed=1)
    assert res.best_f < 0.5 * f_bad


def test_smc_reaching_bound_is_a_lower_bound(make_scenario):
    s = load_scenario("scenario1")
    ev = Evaluator("smc", [s], Objective(), Study(), 1, 0)
    for label, lo in zip(ev.space.names, ev.space.lower, strict=True):
        gain = label.rpartition(".")[2]
        if gain == "K":
            assert math.exp(lo) >= 1.05 * 1.0 - 1e-12  # D = 1 in scenario 1
    assert any("reaching condition" in n for n in ev.space.notes)


def test_tune_cli_writes_a_gains_file_that_loads_and_runs(tmp_path):
    out = tmp_path / "t"
    args = ["tune", "pidsmc", "--scenario", "scenario2", "--duration", "4", "--budget", "24",
            "--seed", "5", "--out", str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    for name in ("tuned_gains.toml", "history.csv", "breakdown.json", "report.html",
                 "figures/convergence.png", "COMPLETE"):
        assert (out / name).is_file(), name
    text = (out / "tuned_gains.toml").read_text()
    assert "seed 5, budget 24" in text
    breakdown = json.loads((out / "breakdown.json").read_text())
    assert breakdown["engine"] == LANE_ENGINE  # PIDSMC on the chapter plant: the lane batch
    assert f'engine = "{LANE_ENGINE}"' in (out / "run.toml").read_text()
    res2 = runner.invoke(app, args[:-1] + [str(tmp_path / "t2")])
    assert (tmp_path / "t2" / "tuned_gains.toml").read_text() == text  # deterministic
    run = runner.invoke(app, ["run", "scenario2", "-c", "pidsmc", "--gains",
                              str(out / "tuned_gains.toml"), "--duration", "2", "--out",
                              str(tmp_path / "r")])
    assert run.exit_code == 0, run.output
    bad = runner.invoke(app, ["tune", "openloop", "--scenario", "scenario2", "--out",
                              str(tmp_path / "b")])
    assert bad.exit_code == 2 and "tunable: adrc, bsc, lqr" in bad.output
    assert not (tmp_path / "b").exists()
    assert res2.exit_code == 0


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_shipped_tuned_gains_beat_the_defaults(scenario):
    from quadrobust.control.contract import get_controller
    from quadrobust.experiments.reproduce import TUNED_DIR

    s = load_scenario(scenario)
    for name in ("bsc", "smc", "pidsmc"):
        ev = Evaluator(name, [s], Objective(), Study(), 1, 0)
        tuned = get_controller(name).load_gains(str(TUNED_DIR / scenario / f"{name}.toml"))
        header = (TUNED_DIR / scenario / f"{name}.toml").read_text().splitlines()[0]
        assert header.startswith(f"# tuned by: quadrobust tune {name} --scenario {scenario}")
        assert ev.breakdown(tuned)[0] < ev.breakdown(ev.default)[0]


def test_montecarlo_accepts_a_tuned_gains_file(tmp_path):
    import csv

    from quadrobust.experiments.reproduce import TUNED_DIR

    tuned = TUNED_DIR / "scenario2" / "pidsmc.toml"
    rows = {}
    study = tmp_path / "study.toml"  # a Monte Carlo study must vary something
    study.write_text("[vehicle]\nmass = { relative = 0.1 }\n")
    for label, extra in (("default", []), ("tuned", ["--gains", f"pidsmc={tuned}"])):
        out = tmp_path / label
        res = runner.invoke(app, ["montecarlo", "scenario2", "--controllers", "pidsmc", "--runs",
                                  "4", "--duration", "3", "--study", str(study), "--out",
                                  str(out), *extra])
        assert res.exit_code == 0, res.output
        with open(out / "runs.csv") as fh:
            rows[label] = [float(r["rmse_pos"]) for r in csv.DictReader(fh)]
    assert rows["default"] != rows["tuned"]
    assert "K_P = 4.0" not in (tmp_path / "tuned" / "run.toml").read_text()


@pytest.mark.parametrize(("text", "key"), [
    ("[weather]\nnoise_scale = { spread = { relative = 0.5 } }\n", "weather.noise_scale"),
    ("[weather]\nlatency = { min = 0, max = 3 }\n", "weather.latency"),
    ("[actuators]\nmotor_time_constant = { min = 0.01, max = 0.05 }\n",
     "actuators.motor_time_constant"),
])
def test_tune_refuses_a_study_that_draws_what_tuning_does_not(tmp_path, text, key):
    """Tuning samples plants, initial states and disturbance scales only: a study that also draws
    weather factors, latencies or motor time constants would be tuned over something else than
    it describes (each plant flew the scenario's own noise and motors), so it is refused before
    anything is written, in the CLI and in the Evaluator."""
    from quadrobust.analysis.study_config import load_study
    from quadrobust.errors import ConfigError

    study = tmp_path / "s.toml"
    study.write_text("[vehicle]\nmass = { relative = 0.1 }\n" + text)
    out = tmp_path / "t"
    res = runner.invoke(app, ["tune", "bsc", "--scenario", "scenario2_realistic", "--plants", "3",
                              "--budget", "4", "--duration", "1", "--study", str(study), "--out",
                              str(out)])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2, res.output
    assert str(study) in flat and key in flat and "tune does not draw" in flat
    assert not out.exists() and list(tmp_path.iterdir()) == [study]
    with pytest.raises(ConfigError, match="tune does not draw"):
        Evaluator("bsc", [load_scenario("scenario2_realistic", duration=0.1)], Objective(),
                  load_study(str(study)), 3, 0)
