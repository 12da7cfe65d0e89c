"""reproduce and compare on shortened configurations: every promised file, figures headless."""

from __future__ import annotations

import json
import os

import pytest
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.experiments.reproduce import run_reproduce
from quadrobust.experiments.study import Case

runner = CliRunner()
FIG_KINDS = ("states", "inputs", "trajectory3d", "errors", "sliding", "metrics", "rotors",
             "chattering")


@pytest.fixture(scope="module")
def short_reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "out"
    cases = [
        Case("baseline", "scenario1", "short", duration=6.0),
        Case("baseline", "scenario2", "short", duration=3.0),
        Case("zero_after_40", "scenario1", "short", duration=6.0,
             overrides={"disturbance": {"defined_until": 5.5, "beyond": "zero"}}),
        Case("raw_commands", "scenario2", "short", duration=3.0,
             cascade={"command_filter": False}),
    ]
    records = run_reproduce(out, cases=cases, export_every=5)
    return out, records


def test_reproduce_writes_every_promised_file(short_reproduction):
    out, records = short_reproduction
    for name in ("COMPLETE", "report.md", "report.html", "metrics.csv", "metrics.json",
                 "events.csv", "windows.json"):
        assert (out / name).is_file(), name
    for scen in ("scenario1", "scenario2"):
        for kind in FIG_KINDS:
            png = out / "figures" / f"{scen}_{kind}.png"
            pdf = out / "figures" / f"{scen}_{kind}.pdf"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            assert pdf.read_bytes()[:4] == b"%PDF"
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert len(runs) == 12 == len(records)
    for run in runs:
        folder = out / "runs" / run
        for name in ("timeseries.csv", "scenario.toml", "vehicle.toml", "gains.toml", "run.toml",
                     "metrics.json", "COMPLETE"):
            assert (folder / name).is_file(), (run, name)
    rows = json.loads((out / "metrics.json").read_text())
    assert {(r["scenario"], r["variant"]) for r in rows} == {
        ("scenario1", "baseline"), ("scenario2", "baseline"), ("scenario1", "zero_after_40"),
        ("scenario2", "raw_commands")}
    csv_rows = (out / "runs" / "scenario2__baseline__bsc" / "timeseries.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + (3000 // 5 + 1)  # header + every 5th of 3001 samples


def test_report_holds_findings_tables_and_embedded_figures(short_reproduction):
    out, records = short_reproduction
    md = (out / "report.md").read_text()
    for claim in ("PIDSMC tracks better than BsC and SMC", "SMC responds more slowly",
                  "Choices where the chapter is silent", "Does a variant change the ranking?"):
        assert claim in md
    rmse = f"{records[0].summary['rmse_pos']:.3g}"
    assert rmse in md  # the findings quote the numbers of this run
    html = (out / "report.html").read_text()
    pngs = sorted((out / "figures").glob("*.png"))
    assert len(pngs) == 2 * len(FIG_KINDS)  # every kind for both scenarios' baseline runs
    assert html.count("<img src='data:image/png;base64,") == len(pngs)  # each embedded once


def test_compare_cli_and_its_bad_input(tmp_path):
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["compare", "scenario2", "--controllers", "bsc,pidsmc",
                              "--duration", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "report.html").is_file() and (out / "COMPLETE").is_file()
    assert "not testable" in (out / "report.md").read_text().lower()  # no SMC to compare
    bad = tmp_path / "bad"
    gains = tmp_path / "g.toml"
    gains.write_text('[controller]\nname = "bsc"\n')
    for args, frag in (
        (["compare", "scenario2", "--controllers", "bsc,hinf"], "registered: adrc, bsc"),
        (["compare", "scenario7"], "built-in: helix_turbulence, scenario1"),
        (["compare", "scenario2", "--gains", f"smc={gains}"], "not 'smc'"),
        (["compare", "scenario2", "--controllers", "bsc", "--gains", f"pidsmc={gains}"],
         "not among the compared"),
        (["reproduce", "--export-every", "0"], "--export-every"),
    ):
        res = runner.invoke(app, args + ["--out", str(bad)])
        assert res.exit_code == 2, res.output
        assert frag in " ".join(res.output.split())
        assert not bad.exists()


def test_compare_without_figures_writes_everything_else(tmp_path):
    out = tmp_path / "cmp"
    res = runner.invoke(app, ["compare", "scenario2", "--controllers", "bsc", "--duration",
                              "0.5", "--no-figures", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert not (out / "figures").exists()
    for name in ("COMPLETE", "metrics.csv", "events.csv", "results.nc", "report.html",
                 "runs/scenario2__baseline__bsc/timeseries.csv"):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    assert "--no-figures" in md and ".png" not in md and "3-D RMSE" in md
    bad = tmp_path / "m"
    res = runner.invoke(app, ["compare", "scenario2", "--no-figures", "--measured", "--out",
                              str(bad)])
    flat = " ".join(res.output.split())
    assert res.exit_code == 2 and "--measured" in flat and "without --no-figures" in flat
    assert not bad.exists()


def test_figures_need_no_display_and_no_pyplot(tmp_path):
    """Figures are built on matplotlib.figure.Figure: no pyplot state, no display."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from quadrobust.engine.simulate import simulate\n"
        "from quadrobust.analysis.runs import analyse\n"
        "from quadrobust.scenario.config import load_scenario\n"
        "from quadrobust.plots.figures import scenario_figures\n"
        "from pathlib import Path\n"
        "s = load_scenario('scenario2', duration=1.0)\n"
        "recs = [analyse(simulate(s, c), s) for c in ('bsc', 'smc')]\n"
        f"paths = scenario_figures(recs, [r.summary for r in recs], Path(r'{tmp_path}'), 't')\n"
        "assert 'matplotlib.pyplot' not in sys.modules\n"
        "print(len(paths))\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MPLBACKEND")}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == str(2 * len(FIG_KINDS))  # PNG and PDF of each kind


def test_reproduce_tuned_puts_both_comparisons_side_by_side(tmp_path, monkeypatch):
    from dataclasses import replace

    from quadrobust.experiments import reproduce

    # the shipped tuned cases as they are, flown for 2 s and without figures (80 s of each and
    # their figures took a minute; tests/test_figures.py draws the tuned variant's figures)
    monkeypatch.setattr(reproduce, "TUNED_CASES",
                        [replace(c, duration=2.0) for c in reproduce.TUNED_CASES])
    out = tmp_path / "rt"
    records = run_reproduce(out, cases=[Case("baseline", "scenario2", "short", duration=2.0)],
                            tuned=True, export_every=50, with_figures=False)
    variants = {(r.scenario, r.variant) for r in records}
    assert ("scenario1", "tuned") in variants and ("scenario2", "tuned") in variants
    md = (out / "report.md").read_text()
    assert "Default gains against tuned gains" in md
    assert "ranking by 3-D RMSE at tuned gains" in md
    tuned_pid = next(r for r in records if r.variant == "tuned" and r.controller == "pidsmc")
    assert tuned_pid.result.config["gains"].gains.x.K_P != 4.0  # the tuned file, not defaults
