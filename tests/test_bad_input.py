"""Every bad input stops with a message naming the file and key, exit code 2, and no output."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.scenario.config import builtin_dir

runner = CliRunner()
SCEN1 = (builtin_dir() / "scenario1.toml").read_text()


def _run(args: list[str]):
    return runner.invoke(app, args, catch_exceptions=False)


def _bad_scenario(tmp_path: Path, text: str) -> tuple[Path, Path]:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path, tmp_path / "out"


CASES = [
    ("malformed", SCEN1.replace('name = "scenario1"', 'name = "scenario1'), ["line 4", "malformed TOML"]),
    ("unknown key", SCEN1.replace("substeps = 1 ", "substepz = 1 "),
     ["simulation.substepz", "did you mean 'substeps'", "allowed keys"]),
    ("unknown table", SCEN1 + "\n[extra]\na = 1\n", ["key 'extra'", "unknown key"]),
    ("wrong type", SCEN1.replace("duration = 80.0", 'duration = "long"'), ["simulation.duration"]),
    ("missing key", SCEN1.replace("duration = 80.0", ""), ["simulation.duration", "required"]),
    ("zero duration", SCEN1.replace("duration = 80.0", "duration = 0.0"),
     ["simulation.duration", "greater than 0"]),
    ("negative period", SCEN1.replace("control_period = 0.001", "control_period = -0.001"),
     ["simulation.control_period", "greater than 0"]),
    ("zero substeps", SCEN1.replace("substeps = 1 ", "substeps = 0 "),
     ["simulation.substeps", "greater than or equal to 1"]),
    ("non-finite", SCEN1.replace("psi = 0.5", "psi = nan"), ["initial_state.psi", "finite"]),
    ("inf duration", SCEN1.replace("duration = 80.0", "duration = inf"), ["simulation.duration"]),
    ("until order", SCEN1.replace('{ until = 20, expr = "0.5" }', '{ until = 10, expr = "0.5" }'),
     ["reference.x", "must increase"]),
    ("unknown name", SCEN1.replace('"0.25*t - 4.5"', '"0.25*s - 4.5"'),
     ["reference.x[2].expr", "unknown name 's'"]),
    ("unknown function", SCEN1.replace('"0.5*cos(0.5*t)"', '"0.5*cosh(0.5*t)"'),
     ["unknown function 'cosh'"]),
    ("attribute", SCEN1.replace('"0.5*cos(0.5*t)"', '"t.__class__"'), ["attribute access"]),
    ("subscript", SCEN1.replace('"0.5*cos(0.5*t)"', '"(t,)[0]"'), ["subscripts"]),
    ("lambda", SCEN1.replace('"0.5*cos(0.5*t)"', '"(lambda: 0)()"'), ["plain function calls"]),
    ("short pieces", SCEN1.replace('{ expr = "3" }', '{ until = 50, expr = "3" }'),
     ["reference.x", "before the duration"]),
    ("bad vehicle", SCEN1.replace('vehicle = "A"', 'vehicle = "Z"'), ["unknown vehicle 'Z'"]),
    ("non-positive mass", SCEN1 + "\n[vehicle_overrides]\nmass = -1.0\n",
     ["vehicle_overrides.mass", "greater than 0"]),
    ("zero inertia", SCEN1 + "\n[vehicle_overrides]\nIxx = 0.0\n", ["vehicle_overrides.Ixx"]),
    ("grid", SCEN1.replace("duration = 80.0", "duration = 80.0005"), ["whole number of control"]),
    ("too long", SCEN1.replace("control_period = 0.001", "control_period = 1e-9"),
     ["integration steps"]),
]


@pytest.mark.parametrize("label, text, fragments", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_is_rejected(tmp_path, label, text, fragments):
    path, out = _bad_scenario(tmp_path, text)
    res = _run(["run", str(path), "--controller", "bsc", "--out", str(out)])
    assert res.exit_code == 2, res.output
    msg = " ".join(res.output.split())
    assert str(path.name) in msg
    for frag in fragments:
        assert frag in msg, (frag, msg)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # no partial files


def test_file_too_large(tmp_path):
    path, out = _bad_scenario(tmp_path, SCEN1 + "#" * 300_000)
    res = _run(["run", str(path), "-c", "bsc", "--out", str(out)])
    assert res.exit_code == 2 and "larger than" in res.output and not out.exists()


def test_missing_file_and_unknown_names(tmp_path):
    out = tmp_path / "out"
    for args, frag in (
        (["run", str(tmp_path / "nope.toml"), "-c", "bsc"], "file not found"),
        (["run", "scenario9", "-c", "bsc"], "built-in: helix_turbulence, scenario1"),
        (["run", "scenario1", "-c", "hinf"], "registered: adrc, bsc"),
        (["run", "scenario1", "-c", "bsc", "--format", "xls"], "choose from csv"),
        (["run", "scenario1", "-c", "bsc", "--log-every", "0"], "--log-every"),
    ):
        res = _run(args + ["--out", str(out)])
        assert res.exit_code == 2, res.output
        assert frag in " ".join(res.output.split())
        assert not out.exists()


def test_existing_output_is_kept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "precious.txt").write_text("keep")
    res = _run(["run", "scenario2", "-c", "bsc", "--out", str(out), "--duration", "0.5"])
    assert res.exit_code == 2 and "--overwrite" in res.output
    assert (out / "precious.txt").read_text() == "keep"


def test_bad_gains_files(tmp_path):
    out = tmp_path / "out"
    cases = [
        ('[controller]\nname = "smc"\n', "is for controller 'smc', not 'bsc'"),
        ('[gains]\nx = { c1 = -2.0, c2 = 2.0 }\n', "gains.x.c1"),
        ('[gains]\nx = { c1 = 2.0, c3 = 2.0 }\n', "allowed keys: c1, c2"),
        ('[cascade]\nomega_f = 0\n', "cascade.omega_f"),
    ]
    for text, frag in cases:
        g = tmp_path / "g.toml"
        g.write_text(text)
        res = _run(["run", "scenario2", "-c", "bsc", "--gains", str(g), "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert frag in " ".join(res.output.split()) and "g.toml" in res.output
        assert not out.exists()
    # a divisor gain whose reciprocal the packer cannot form
    g.write_text('[gains]\nphi = { K_P = 1.0, K_I = 1.0, K_D = 1.0, eta = 1.0, zeta = 1e-320 }\n')
    res = _run(["run", "scenario2", "-c", "pidsmc", "--gains", str(g), "--out", str(out)])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "gains.phi.zeta" in text and "reciprocal" in text and "g.toml" in text
    assert not out.exists()
