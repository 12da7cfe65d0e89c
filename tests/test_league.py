"""The league: the aggregation on a hand-made table, determinism, the suite file's checks, the
tuned-gains cache, the command line."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.engine.lanes import LANE_ENGINE
from quadrobust.league.run import cvar
from quadrobust.league.score import aggregate, metric_ranks, sensitivity
from quadrobust.league.suite import METRICS, load_entries, load_suite

runner = CliRunner()


def test_aggregation_on_a_hand_made_table():
    """3 controllers, 2 entries, 2 metrics. Entry 0: metric 0 = (1, 2, 3) -> ranks 1, 2, 3;
    metric 1 = (2, 2, 1) -> 2.5, 2.5, 1. Entry 1: (3, 1, 2) -> 3, 1, 2; (NaN, 1, 2) -> 3, 1, 2
    (NaN last). Weights (1, 3): entry scores a = (1 + 7.5)/4, (3 + 9)/4 ..."""
    v = np.array([[[1, 2], [3, np.nan]], [[2, 2], [1, 1]], [[3, 1], [2, 2]]], dtype=float)
    names = ["a", "b", "c"]
    np.testing.assert_array_equal(metric_ranks(v)[:, 0, 1], [2.5, 2.5, 1.0])
    np.testing.assert_array_equal(metric_ranks(v)[:, 1, 1], [3.0, 1.0, 2.0])
    agg = aggregate(v, np.array([1.0, 3.0]), names)
    expect = np.array([[(1 + 3 * 2.5) / 4, (3 + 3 * 3) / 4],
                       [(2 + 3 * 2.5) / 4, (1 + 3 * 1) / 4],
                       [(3 + 3 * 1) / 4, (2 + 3 * 2) / 4]])
    np.testing.assert_allclose(agg["entry_score"], expect)
    np.testing.assert_allclose(agg["overall"], expect.mean(axis=1))
    assert list(agg["place"]) == [3, 1, 2]
    assert list(agg["entry_place"][:, 0]) == [2, 3, 1]
    # a tie of scores is broken by name: deterministic
    tie = aggregate(np.array([[[1.0]], [[1.0]]]), np.array([1.0]), ["z", "y"])
    assert list(tie["place"]) == [2, 1]


def test_sensitivity_is_linear_in_the_weights_and_deterministic():
    rng = np.random.default_rng(4)
    v = rng.random((4, 3, len(METRICS)))
    names = ["p", "q", "r", "s"]
    w = np.ones(len(METRICS))
    a = sensitivity(v, w, names, METRICS, 500, seed=11)
    b = sensitivity(v, w, names, METRICS, 500, seed=11)
    assert a == b
    assert sum(a["first_share"].values()) == pytest.approx(1.0)
    for n in names:
        lo, hi = a["place_range"][n]
        assert 1 <= lo <= a["mean_place"][n] <= hi <= 4
    # leaving a metric out = ranking with its weight 0
    w0 = w.copy()
    w0[0] = 0.0
    ranked = aggregate(v, w0, names)["place"]
    assert a["leave_one_out"][METRICS[0]] == [names[i] for i in np.argsort(ranked)]


def test_cvar_is_the_tail_mean():
    x = np.arange(1.0, 101.0)
    assert cvar(x, 0.95) == pytest.approx(np.mean(x[x >= np.quantile(x, 0.95)]))
    assert cvar(x, 0.95) > np.quantile(x, 0.95) > np.mean(x)


SUITE = """
[suite]
name = "tiny"
version = 3
seed = 5

[scoring]
log_every = 20
weight_draws = 200

[[entry]]
name = "helix"
scenario = "scenario2"
overrides = {{ simulation = {{ duration = 2.0 }} }}

[[entry]]
name = "mc"
scenario = "scenario2"
overrides = {{ simulation = {{ duration = 2.0 }} }}
runs = 3
[entry.study.vehicle]
mass = {{ relative = 0.2 }}

[tuning]
scenarios = ["scenario2"]
duration = 1.0
budget = 6
seed = 1
{extra}
"""


def _suite(tmp_path, extra="", name="suite.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(SUITE.format(extra=extra)), encoding="utf-8")
    return path


def test_the_league_is_deterministic_and_writes_its_outputs(tmp_path):
    suite = _suite(tmp_path)
    outs = []
    for k in range(2):
        out = tmp_path / f"L{k}"
        res = runner.invoke(app, ["league", "--controllers", "bsc,pid,lqr", "--suite",
                                  str(suite), "--out", str(out)])
        assert res.exit_code == 0, res.output
        outs.append(out)
    for name in ("league.csv", "league.json", "report.html", "report.md", "suite.toml",
                 "figures/places.png", "figures/entry_mc.png", "figures/sensitivity.png"):
        assert (outs[0] / name).is_file(), name
    assert (outs[0] / "league.csv").read_bytes() == (outs[1] / "league.csv").read_bytes()
    a = json.loads((outs[0] / "league.json").read_text())
    b = json.loads((outs[1] / "league.json").read_text())
    assert a["ranking"] == b["ranking"] and a["sensitivity"] == b["sensitivity"]
    assert a["suite"] == {"name": "tiny", "version": 3, "source": "suite.toml", "seed": 5}
    assert sorted(r["controller"] for r in a["ranking"]) == ["bsc", "lqr", "pid"]
    assert [r["place"] for r in a["ranking"]] == [1, 2, 3]
    # the league scores from logs: those fly in lanes (every built-in feedback law has a lane form)
    assert a["engine"] == {"bsc": LANE_ENGINE, "lqr": LANE_ENGINE, "pid": LANE_ENGINE}
    rows = (outs[0] / "league.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 3 + 3  # header, entries x controllers, overall
    # --runs replaces the Monte Carlo entry's run count, not the single run's
    res = runner.invoke(app, ["league", "--controllers", "bsc", "--suite", str(suite), "--runs",
                              "2", "--out", str(tmp_path / "L2")])
    assert res.exit_code == 0, res.output
    runs = [r.split(",")[2] for r in (tmp_path / "L2" / "league.csv").read_text().splitlines()[1:3]]
    assert runs == ["1", "2"]


def test_the_monte_carlo_entry_uses_common_random_numbers(tmp_path):
    suite, source = load_suite(_suite(tmp_path))
    from quadrobust.league.run import batch_plan

    entries = load_entries(suite, source)
    e, loaded = entries[1]
    a = batch_plan(e, loaded, suite.suite.seed)
    b = batch_plan(e, loaded, suite.suite.seed)
    np.testing.assert_array_equal(a["plants"], b["plants"])  # every controller: the same plants
    assert np.unique(a["plants"][:, 0]).size == 3


@pytest.mark.parametrize(("extra", "fragment"), [
    ("[scoring.weights]\nrmse = 0\nworst = 0\ncvar = 0\nenergy = 0\ninput_tv = 0\n"
     "infeasible = 0\nfailure = 0", "at least one weight must be positive"),
    ("[[entry]]\nname = \"helix\"\nscenario = \"scenario1\"", "entry names repeat"),
    ("[[entry]]\nname = \"many\"\nscenario = \"scenario1\"\nruns = 4", "needs an [entry.study]"),
    ("[[entry]]\nname = \"bad\"\nscenario = \"scenario9\"", "entry 'bad'"),
    ("[surprise]\nx = 1", "surprise"),
    ("[[entry]]\nname = \"overall\"\nscenario = \"scenario1\"", "'overall' is reserved"),
    ("[[entry]]\nname = \"same\"\nscenario = \"scenario2\"\nruns = 2\n[entry.study]",
     "varies something"),
    ("[[entry]]\nname = \"heavy\"\nscenario = \"scenario2\"\nruns = 2\n"
     "[entry.study.vehicle]\nmass = { relative = 5.0 }", "non-positive mass"),
    ("[[entry]]\nname = \"lag\"\nscenario = \"scenario2\"\nruns = 2\n"
     "[entry.study.actuators]\nmotor_time_constant = { min = 0.0, max = 0.05 }",
     "entry 'lag': study, key 'actuators.motor_time_constant': a range from 0 s"),
    ("[[entry]]\nname = \"short\"\nscenario = \"scenario2\"\n"
     "overrides = { simulation = { duration = 0.01 } }", "leaves no logged error"),
])
def test_a_bad_suite_is_refused_and_nothing_is_written(tmp_path, extra, fragment):
    suite = _suite(tmp_path, extra)
    out = tmp_path / "L"
    res = runner.invoke(app, ["league", "--controllers", "bsc", "--suite", str(suite), "--out",
                              str(out)])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert fragment in text and "suite.toml" in text
    assert not out.exists()


def test_bad_league_options_are_refused(tmp_path):
    out = tmp_path / "L"
    for args, fragment in ((["--controllers", "openloop"], "not a feedback controller"),
                           (["--budget", "10"], "it needs --tuned"),
                           (["--controllers", "hinf"], "unknown controller 'hinf'; the league "
                                                       "ranks: adrc, bsc, lqr,"),
                           (["--runs", "0"], "--runs"),
                           (["--suite", str(tmp_path / "none.toml")], "not found")):
        res = runner.invoke(app, ["league", *args, "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert fragment in " ".join(res.output.split()) and "openloop," not in res.output
        assert not out.exists()


def test_tuned_gains_are_cached_in_the_output(tmp_path):
    suite = _suite(tmp_path)
    out = tmp_path / "L"
    args = ["league", "--controllers", "bsc,se3", "--tuned", "--suite", str(suite), "--out",
            str(out)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    first = json.loads((out / "league.json").read_text())
    assert {c: i["cached"] for c, i in first["tuned_info"].items()} == {"bsc": False,
                                                                      "se3": False}
    text = (out / "tuned" / "se3.toml").read_text()
    res = runner.invoke(app, [*args, "--overwrite"])
    assert res.exit_code == 0, res.output
    again = json.loads((out / "league.json").read_text())
    assert {c: i["cached"] for c, i in again["tuned_info"].items()} == {"bsc": True, "se3": True}
    assert (out / "tuned" / "se3.toml").read_text() == text
    assert again["ranking"] == first["ranking"]
    # another budget is another key: tuned afresh
    res = runner.invoke(app, [*args, "--overwrite", "--budget", "4"])
    assert res.exit_code == 0, res.output
    third = json.loads((out / "league.json").read_text())
    assert not third["tuned_info"]["bsc"]["cached"]


def test_runs_needs_a_monte_carlo_entry(tmp_path):
    suite = tmp_path / "one.toml"
    suite.write_text('[suite]\nname = "one"\nversion = 1\n[[entry]]\nname = "s2"\n'
                     'scenario = "scenario2"\n', encoding="utf-8")
    res = runner.invoke(app, ["league", "--controllers", "bsc", "--suite", str(suite), "--runs",
                              "5", "--out", str(tmp_path / "L")])
    assert res.exit_code == 2 and "no Monte Carlo entry" in res.output
    assert not (tmp_path / "L").exists()


def test_suite_paths_failures_and_weights(tmp_path):
    """A relative scenario path is read beside the suite; a study's [failure] counts; weights of
    any size score the same ranking (they are divided by their largest); the scenario file a
    suite names is an input the output may not hold."""
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "s.toml").write_text(
        (__import__("quadrobust").scenario.config.scenario_path("scenario2")).read_text(),
        encoding="utf-8")
    extra = ("[[entry]]\nname = \"mine\"\nscenario = \"mine/s.toml\"\n"
             "overrides = { simulation = { duration = 2.0 } }\n")
    suite = _suite(tmp_path, extra)
    text = suite.read_text().replace("[entry.study.vehicle]\nmass = { relative = 0.2 }",
                                     "[entry.study.vehicle]\nmass = { relative = 0.2 }\n"
                                     "[entry.study.failure]\nmax_rmse_pos = 0.001")
    suite.write_text(text, encoding="utf-8")
    out = tmp_path / "L"
    res = runner.invoke(app, ["league", "--controllers", "bsc,pid", "--suite", str(suite),
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "league.json").read_text())
    assert "mine" in summary["entries"]
    assert summary["per_entry"]["mc"]["bsc"]["failure"] == 1.0  # every run above 1 mm RMSE
    weights = "".join(f"{m} = 1e300\n" for m in METRICS)
    big = suite.read_text().replace("weight_draws = 200\n",
                                    "weight_draws = 200\n[scoring.weights]\n" + weights)
    (tmp_path / "big.toml").write_text(big, encoding="utf-8")
    res = runner.invoke(app, ["league", "--controllers", "bsc,pid", "--suite",
                              str(tmp_path / "big.toml"), "--out", str(tmp_path / "B")])
    assert res.exit_code == 0, res.output
    scaled = json.loads((tmp_path / "B" / "league.json").read_text())  # strict JSON: no NaN
    assert all(np.isfinite(r["score"]) for r in scaled["ranking"])
    res = runner.invoke(app, ["league", "--controllers", "bsc", "--suite", str(suite), "--out",
                              str(tmp_path / "mine"), "--overwrite"])
    assert res.exit_code == 2 and (tmp_path / "mine" / "s.toml").is_file()


def test_a_monte_carlo_entry_flies_its_studys_motor_time_constants(tmp_path):
    """An entry whose study draws a motor time constant per run flies each run with it (the
    league's plan dropped it, and every run flew the scenario's motors); a study that varies
    only that constant varies something."""
    from quadrobust.control.contract import get_controller
    from quadrobust.league.run import batch_plan, prepare_flight
    from quadrobust.model import layout as L

    path = tmp_path / "suite.toml"
    path.write_text(textwrap.dedent("""
        [suite]
        name = "lag"
        version = 1
        seed = 5
        [[entry]]
        name = "lag"
        scenario = "scenario1"
        runs = 4
        overrides = { simulation = { duration = 0.5 } }
        [entry.study.actuators]
        motor_time_constant = { min = 0.01, max = 0.05 }
    """))
    suite, source = load_suite(path)
    e, loaded = load_entries(suite, source)[0]
    plan = batch_plan(e, loaded, suite.suite.seed)
    assert plan["motor_tau"] is not None and np.unique(plan["motor_tau"]).size == 4
    _, runs = prepare_flight(e, loaded, "bsc", get_controller("bsc").default_gains,
                             suite.scoring, plan)
    np.testing.assert_array_equal(runs.plants[:, L.P.motor_tau], plan["motor_tau"])
