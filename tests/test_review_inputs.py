"""A hostile pass over the inputs 0.8.0 added: Monte Carlo sampling and the "nothing varies"
refusal, `show` loading back with odd strings, a vehicle file, sensors and wind, the default
decimation of short runs. Each test names what broke before its fix (or pins what held)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.scenario.config import load_scenario

runner = CliRunner()
TEMPLATE = Path(__file__).resolve().parents[1] / "src" / "quadrobust" / "templates" / "scenario.toml"


def _cli(*args):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


def _flat(res) -> str:
    return " ".join(res.output.split())


# --- montecarlo: what varies -------------------------------------------------------------


def _mc(tmp_path, scenario, study_text, runs=4):
    study = tmp_path / "study.toml"
    study.write_text(study_text)
    res = _cli("montecarlo", scenario, "--study", study, "--runs", runs, "--duration", 0.2,
               "--controllers", "bsc", "--out", tmp_path / "mc")
    return res, study


@pytest.mark.parametrize(("scenario", "text", "signal", "factor"), [
    ("scenario2_realistic", "[weather]\nnoise_scale = { nominal = 0.0 }\n", "sensor noise",
     "noise_scale"),
    ("helix_turbulence", "[weather]\nturbulence_scale = { nominal = 0.0 }\n", "turbulence",
     "turbulence_scale"),
])
def test_random_signals_scaled_to_zero_are_refused_and_the_message_says_so(
        tmp_path, scenario, text, signal, factor):
    """The refusal said "scenario 'scenario2_realistic' has no turbulence or sensor noise" of a
    scenario with sensor noise (the study scaled it to 0): the message was false."""
    res, study = _mc(tmp_path, scenario, text)
    flat = _flat(res)
    assert res.exit_code == 2 and f"error: {study}: nothing varies" in flat, flat
    assert "has no turbulence or sensor noise" not in flat
    assert f"scales the {signal} of scenario '{scenario}' to zero" in flat and factor in flat
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


@pytest.mark.parametrize("text", [
    "[vehicle]\nmass = { relative = 1e-20 }\n",
    '[vehicle]\nmass = { relative = 0.1, distribution = "normal", truncate = 1e-300 }\n',
    "[initial_state]\nx = { absolute = 1e-300 }\nz = { relative = 1e-30 }\n",
    "[disturbance]\nspread = { relative = 1e-19 }\n",
])
def test_a_spread_lost_in_rounding_varies_nothing(tmp_path, text):
    """nominal + spread == nominal in floating point: every run flew the same plant, and the
    study was accepted as varying ("varied between the runs: vehicle.mass")."""
    res, study = _mc(tmp_path, "scenario2", text)
    assert res.exit_code == 2 and "nothing varies" in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


def test_a_tiny_but_real_spread_still_varies():
    from quadrobust.analysis.study_config import Spread
    from quadrobust.analysis.study_variation import spread_varies

    assert spread_varies(Spread(relative=1e-12, distribution="normal", truncate=1e-3), 0.5)
    assert spread_varies(Spread(absolute=1e-300), 0.0)  # around 0 any width shows
    assert spread_varies(Spread(absolute=1e-9, distribution="normal"), 1.0)  # unbounded
    assert not spread_varies(Spread(relative=0.3), 0.0)
    assert not spread_varies(None, 1.0)


def test_sobol_of_the_study_file_names_the_file(tmp_path):
    """[study] sampling = "sobol" with --runs 6: the message named only --runs, so the reader
    did not see that the study file asked for Sobol."""
    res, study = _mc(tmp_path, "scenario2",
                     '[study]\nsampling = "sobol"\n[vehicle]\nmass = { relative = 0.1 }\n', 6)
    flat = _flat(res)
    assert res.exit_code == 2 and "power-of-two" in flat and "4 or 8" in flat
    assert f'[study] sampling = "sobol" of {study}' in flat
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


@pytest.mark.parametrize(("value", "words"), [
    ("0", "greater than or equal to 0.5"), ("1", "less than or equal to 0.999"),
    ("nan", "finite"), ("inf", "finite"), ("1.5", "0.999"), ('"0.9"', "valid number"),
])
def test_confidence_outside_its_range_is_refused_by_key(tmp_path, value, words):
    res, study = _mc(tmp_path, "scenario2",
                     f"[vehicle]\nmass = {{ relative = 0.1 }}\n[statistics]\nconfidence = {value}\n")
    flat = _flat(res)
    assert res.exit_code == 2 and f"{study}, key 'statistics.confidence'" in flat
    assert words in flat
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


# --- show: the output loads back --------------------------------------------------------


WEIRD_TITLE = ('Quote " back\\\\slash # hash \\n newline \\t tab \u00e9 \u4e2d\u6587 '
               '\U0001F600 \\u2028 \\u0085 \\u0001 \\u007F \'\'\' """')


def _weird_scenario(tmp_path: Path) -> Path:
    (tmp_path / "myveh.toml").write_text(
        (TEMPLATE.parents[1] / "model" / "presets" / "A.toml").read_text(encoding="utf-8")
        .replace('title = "Set A', 'title = "# not a comment \\n Set A'), encoding="utf-8")
    s = TEMPLATE.read_text(encoding="utf-8")
    s = s.replace('title = "A helix with a constant wind-like disturbance"',
                  f'title = "{WEIRD_TITLE.replace(chr(34), chr(92) + chr(34))}"')
    s = s.replace('description = "Template scenario: edit the reference, the disturbances and '
                  'the vehicle."', "description = '''\nmulti\nline # not a comment\n[table]\n'''")
    s = s.replace('vehicle = "A"', 'vehicle = "myveh.toml"')
    for line in ("[wind.mean]", 'x = "2"', "[wind.turbulence]", 'model = "dryden"',
                 'intensity = "light"', "[[wind.gust]]", "onset = 8.0", "length = 1.0",
                 "amplitude = 3.0", "[sensors]", "latency = 1", "position = { noise = 5e-4 }",
                 "attitude = { noise = 0.005 }"):
        s = s.replace(f"\n# {line}", f"\n{line}", 1)
    s = s.replace("[vehicle_overrides]", "[vehicle_overrides]\nrotor_limits = { enabled = true }"
                  "\nmass = 1", 1)
    path = tmp_path / "weird.toml"
    path.write_text(s, encoding="utf-8")
    return path


def test_show_of_odd_strings_a_vehicle_file_sensors_and_wind_loads_back(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the vehicle file is found from the working folder
    path = _weird_scenario(tmp_path)
    first = load_scenario(str(path))
    assert first.config.scenario.title.startswith('Quote " back\\slash # hash \n')
    res = runner.invoke(app, ["show", str(path)])
    assert res.exit_code == 0, res.output
    tomllib.loads(res.output)
    shown = tmp_path / "shown.toml"
    shown.write_text(res.output, encoding="utf-8")
    again = load_scenario(str(shown))
    assert again.resolved() == first.resolved()
    assert again.vehicle.resolved() == first.vehicle.resolved()
    assert runner.invoke(app, ["show", str(shown)]).output == res.output  # a fixed point


# --- decimation of short runs ------------------------------------------------------------


def test_run_shorter_than_the_default_log_every_logs_every_sample(tmp_path):
    out = tmp_path / "r"
    res = _cli("run", "scenario2", "-c", "bsc", "--duration", 0.005, "-o", out)
    assert res.exit_code == 0, res.output
    assert len((out / "timeseries.csv").read_text().splitlines()) == 1 + 6  # t = 0 .. 5 ms
    res = _cli("run", "scenario2", "-c", "bsc", "--duration", 0.005, "--log-every", 6,
               "-o", tmp_path / "r2")
    assert res.exit_code == 2 and "--log-every" in res.output and "from 1 to 5" in res.output
    assert not (tmp_path / "r2").exists()


def test_animate_of_a_one_row_series_says_why_and_what_to_do(tmp_path):
    """A series of one row (an older compare of a run shorter than its --export-every wrote
    one): animate said only "needs at least two rows"."""
    out = tmp_path / "c"
    res = _cli("compare", "scenario2", "--controllers", "bsc", "--duration", 0.005,
               "--no-figures", "-o", out)
    assert res.exit_code == 0, res.output
    csv = out / "runs" / "scenario2__baseline__bsc" / "timeseries.csv"
    csv.write_text("\n".join(csv.read_text().splitlines()[:2]) + "\n")  # the header, t = 0
    res = _cli("animate", out, "-o", tmp_path / "a.gif")
    flat = _flat(res)
    assert res.exit_code == 2 and "timeseries.csv" in flat and "1 row(s)" in flat
    assert "--export-every 1" in flat
    assert not (tmp_path / "a.gif").exists()


def test_compare_writes_every_sample_of_a_run_shorter_than_the_default_export(tmp_path):
    """compare's default --export-every is 10, as run's --log-every: a run of 5 samples writes
    all of them (6 rows with t = 0), and an explicit N beyond the run is refused."""
    out = tmp_path / "short"
    res = _cli("compare", "scenario2", "--duration", "0.005", "--controllers", "bsc",
               "--no-figures", "--out", out)
    assert res.exit_code == 0, res.output
    rows = (out / "runs" / "scenario2__baseline__bsc" / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 1 + 6
    res = _cli("compare", "scenario2", "--duration", "0.05", "--export-every", "100",
               "--controllers", "bsc", "--out", tmp_path / "x")
    assert res.exit_code == 2 and "--export-every" in res.output and "1 to 50" in res.output
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("value", ["abc", "0", "-2", "1e3", "257", "٣"])
def test_a_bad_figure_worker_setting_is_refused_before_anything_flies(value, tmp_path,
                                                                      monkeypatch):
    monkeypatch.setenv("QUADROBUST_FIGURE_WORKERS", value)
    for cmd in (["compare", "scenario2", "--duration", "0.5"], ["reproduce"]):
        res = _cli(*cmd, "--out", tmp_path / "o")
        assert res.exit_code == 2
        assert "QUADROBUST_FIGURE_WORKERS" in _flat(res) and "1 to 256" in _flat(res)
        assert not (tmp_path / "o").exists()


def test_a_good_figure_worker_setting_is_taken(monkeypatch):
    from quadrobust.plots.writer import default_workers, workers_setting

    monkeypatch.setenv("QUADROBUST_FIGURE_WORKERS", " 3 ")
    assert workers_setting() == 3 and default_workers(10) == 3 and default_workers(2) == 2
    monkeypatch.setenv("QUADROBUST_FIGURE_WORKERS", "")
    assert workers_setting() is None and default_workers(10) >= 1
