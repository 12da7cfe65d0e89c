"""What the command line prints: tables that fit without cutting a value, --version, `show`
that loads back with unit comments, progress for piped output (cli/tables.py, cli/common.py)."""

from __future__ import annotations

import io
import re
import subprocess
import sys
import tomllib

import pytest
from rich.console import Console
from typer.testing import CliRunner

import quadrobust
from quadrobust.cli import app
from quadrobust.cli.common import PlainProgress, kernels_compiled
from quadrobust.cli.tables import fit_table
from quadrobust.scenario.config import builtin_scenarios, load_scenario

runner = CliRunner()
HEADERS = ["scenario", "variant", "controller", "status", "3-D RMSE [m]", "RMSE psi [rad]",
           "TV u_m [N]", "CI u_phi [N m]", "peak Omega [rad/s]", "infeasible [s]"]


def _rows(n: int, variant: str = "baseline") -> list[list[str]]:
    return [["scenario1", f"{variant}{i}" if n > 3 else variant, c, "ok", f"0.{i}33333",
             "0.03439", "7.508e+04", "0.0131", f"71{i}.8", "73.71"]
            for i, c in zip(range(n), ["bsc", "smc", "pidsmc"] * n, strict=False)]


def _render(renderable, width: int = 150) -> str:
    console = Console(width=width, file=io.StringIO(), markup=False, color_system=None)
    console.print(renderable)
    return console.file.getvalue()


@pytest.mark.parametrize("n, layout", [(3, "transposed"), (12, "split"), (1, "transposed")])
def test_a_wide_table_fits_80_columns_and_keeps_every_value(n, layout):
    rows = _rows(n, variant="a_rather_long_variant_name" if layout == "split" else "baseline")
    text = _render(fit_table("Summary", HEADERS, rows, keys=3, width=80))
    assert max(len(line.rstrip()) for line in text.splitlines()) <= 80
    for row in rows:
        for cell in row[4:]:  # numbers are never cut or wrapped
            assert re.search(rf"(?<![\w.+-]){re.escape(cell)}(?![\w.+-])", text), cell
    if layout == "split":
        assert "Summary (1)" in text and "Summary (2)" in text
        assert text.count("a_rather_long_variant_name0") >= 2  # the keys repeat in every part
    else:
        assert "(transposed)" in text
        for h in HEADERS[4:]:
            assert h in text  # the metric names become rows, with their units


def test_a_table_that_fits_is_left_as_it_is():
    text = _render(fit_table("Small", HEADERS[:5], [r[:5] for r in _rows(3)], keys=3, width=80))
    assert "transposed" not in text and "(1)" not in text
    assert "3-D RMSE [m]" in text and "0.133333" in text


def test_text_wraps_at_spaces_and_markup_is_never_read():
    rows = [["s1", "80", "a long caption " * 8], ["s2", "20", "[bold]not markup[/bold] [m]"]]
    text = _render(fit_table("Titles", ["name", "duration [s]", "title"], rows), width=150)
    assert "[bold]not markup[/bold] [m]" in text
    text80 = _render(fit_table("Titles", ["name", "duration [s]", "title"], rows, width=60))
    assert max(len(line.rstrip()) for line in text80.splitlines()) <= 60
    assert text80.count("caption") == 8 and text80.count("long") == 8  # words are never cut


def test_rows_must_match_the_headers():
    with pytest.raises(ValueError, match="one cell per header"):
        fit_table("x", ["a", "b"], [["1"]])


def test_the_compare_summary_fits_80_columns_when_piped(tmp_path):
    # a relative --out: the closing "wrote PATH" line holds the path unbroken (so that it can be
    # copied), and a temporary folder's path alone can pass 80 columns (under pytest-xdist, say)
    proc = subprocess.run([sys.executable, "-m", "quadrobust.cli", "compare", "scenario2",
                           "--duration", "1", "--no-figures", "--out", "c"],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert "3-D RMSE [m]" in proc.stdout and "pidsmc" in proc.stdout
    # piped stderr gets plain progress lines with the elapsed time, not a live bar
    assert re.search(r"^\[\s*\d+\.\d s\] .*\(\d+/\d+", proc.stderr, re.M), proc.stderr


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0
    assert res.output.startswith(f"quadrobust {quadrobust.__version__} (Python ")
    assert "NumPy" in res.output and "Numba" in res.output


@pytest.mark.parametrize("name", builtin_scenarios())
def test_show_loads_back_as_the_same_scenario_with_unit_comments(name, tmp_path):
    res = runner.invoke(app, ["show", name])
    assert res.exit_code == 0, res.output
    path = tmp_path / "shown.toml"
    path.write_text(res.output, encoding="utf-8")
    tomllib.loads(res.output)  # plain TOML
    again = load_scenario(str(path))
    assert again.resolved() == load_scenario(name).resolved()
    assert again.vehicle.resolved() == load_scenario(name).vehicle.resolved()
    assert re.search(r"^duration = [\d.]+  # s$", res.output, re.M)
    assert re.search(r"^psi = .*  # rad$", res.output, re.M)
    assert re.search(r"^x = \[  # m, expression of t in s$", res.output, re.M)
    assert re.search(r"^# mass = [\d.]+  # kg$", res.output, re.M)  # the vehicle, commented
    res2 = runner.invoke(app, ["show", str(path)])
    assert res2.output == res.output  # a fixed point


def test_plain_progress_prints_at_phase_starts_periodically_and_at_the_end(capsys):
    t = [0.0]
    p = PlainProgress(every=10.0, clock=lambda: t[0])
    seen = []
    for i in range(0, 101):
        t[0] = i * 0.5  # 50 s of runs, one update every 0.5 s
        p.update(i, 100, "scenario1 bsc")
    t[0] = 60.0
    p.update(0, 4, "figures: scenario1 states")  # a new phase: printed at once
    t[0] = 61.0
    p.update(1, 4, "figures: scenario1 inputs")  # too soon: silent
    t[0] = 64.0
    p.update(4, 4, "figures: scenario1 metrics")  # the end of the phase
    seen = capsys.readouterr().err.splitlines()
    assert len(seen) == 1 + 4 + 1 + 1 + 1, seen  # start, 10-40 s, 100/100 at 50 s, figures: start, end
    assert seen[0].startswith("[    0.0 s] scenario1 bsc (0/100")
    assert "(20/100, about 40 s left)" in seen[1]  # 10 s for 20 runs: 40 s for the other 80
    assert seen[-2].startswith("[   60.0 s] figures: scenario1 states (0/4")
    assert seen[-1].startswith("[   64.0 s] figures: scenario1 metrics (4/4)")


def test_the_kernels_are_found_in_the_cache_once_compiled():
    from quadrobust.engine.simulate import simulate

    simulate("scenario2", "bsc", duration=0.01)  # compiles the kernels, or loads them
    assert kernels_compiled()


def test_the_lane_forms_are_found_in_the_cache_once_a_lane_batch_flew():
    from quadrobust.cli.common import lane_forms_compiled
    from quadrobust.engine.simulate import simulate_batch

    res = simulate_batch("scenario1", "bsc", n_runs=2, duration=0.01)
    assert res.engine.startswith("lanes")
    assert lane_forms_compiled()


@pytest.mark.parametrize("command, kernels, lanes, expected", [
    ("run", False, False, ["compiling the simulation kernels"]),
    ("montecarlo", False, False, ["compiling the simulation kernels", "lane forms"]),
    ("league", True, False, ["lane forms"]),
    ("sweep", True, True, []),
    ("compare", True, False, []),  # single runs: no lane batch
])
def test_the_compile_notice_says_what_will_compile(monkeypatch, capsys, command, kernels,
                                                   lanes, expected):
    from quadrobust.cli import common

    monkeypatch.setattr(common, "kernels_compiled", lambda: kernels)
    monkeypatch.setattr(common, "lane_forms_compiled", lambda: lanes)
    common.compile_notice(command)
    text = " ".join(capsys.readouterr().err.split())  # unwrapped
    assert text.count("quadrobust: ") == len(expected), text
    for words in expected:
        assert words in text


def test_the_controller_list_fits_80_columns_when_piped():
    proc = subprocess.run([sys.executable, "-m", "quadrobust.cli", "controllers"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert max(len(line) for line in proc.stdout.splitlines()) <= 80
    for name in ("bsc", "smc", "pidsmc", "pid", "se3", "stsmc", "adrc", "lqr", "openloop"):
        assert re.search(rf"^│ {name}\s+│", proc.stdout, re.M), name
