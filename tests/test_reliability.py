"""Reliability promises: rerun reproduces a folder exactly, incomplete folders are refused,
divergence is reported with its cause, caps refuse before allocating."""

from __future__ import annotations

import shutil

from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.errors import ConfigError

runner = CliRunner()


def _tamper(csv, row, column):
    """Add 1e-9 to one number of a results CSV."""
    lines = csv.read_text().splitlines()
    fields = lines[row].split(",")
    fields[column] = repr(float(fields[column]) + 1e-9)
    lines[row] = ",".join(fields)
    csv.write_text("\n".join(lines) + "\n")


def test_rerun_reproduces_a_folder_bit_for_bit(tmp_path):
    out = tmp_path / "run"
    res = runner.invoke(app, ["run", "scenario1", "-c", "pidsmc", "--duration", "3", "--out",
                              str(out)])
    assert res.exit_code == 0
    res = runner.invoke(app, ["rerun", str(out)])
    assert res.exit_code == 0 and "identical, bit for bit" in res.output
    _tamper(out / "timeseries.csv", 100, 1)  # one number changed by 1e-9: rerun must notice
    res = runner.invoke(app, ["rerun", str(out)])
    assert res.exit_code == 1 and "differs" in res.output
    assert "same quadrobust, Numba, NumPy and Python versions" in " ".join(res.output.split())


def test_rerun_names_the_versions_when_they_differ(tmp_path):
    from quadrobust import __version__

    out = tmp_path / "run"
    runner.invoke(app, ["run", "scenario2", "-c", "bsc", "--duration", "1", "--out", str(out)])
    run_toml = out / "run.toml"
    text = run_toml.read_text()
    assert f'quadrobust_version = "{__version__}"' in text
    run_toml.write_text(text.replace(f'quadrobust_version = "{__version__}"',
                                     'quadrobust_version = "0.0.1"'))
    res = runner.invoke(app, ["rerun", str(out)])
    flat = " ".join(res.output.split())
    # the numbers are the same, but run.toml was edited after it was written: the manifest says so
    assert res.exit_code == 1 and "run.toml" in flat and "changed since it was written" in flat
    _tamper(out / "timeseries.csv", 50, 2)
    res = runner.invoke(app, ["rerun", str(out)])
    flat = " ".join(res.output.split())
    assert res.exit_code == 1 and "differs" in flat
    assert f"quadrobust 0.0.1 -> {__version__}" in flat and "CHANGELOG.md" in flat


def test_readers_refuse_incomplete_folders(tmp_path):
    out = tmp_path / "run"
    runner.invoke(app, ["run", "scenario2", "-c", "bsc", "--duration", "1", "--out", str(out)])
    broken = tmp_path / "broken"
    shutil.copytree(out, broken)
    (broken / "COMPLETE").unlink()
    res = runner.invoke(app, ["rerun", str(broken)])
    assert res.exit_code == 2 and "not a complete quadrobust results folder" in res.output


def test_divergent_gains_report_the_cause(tmp_path):
    gains = tmp_path / "g.toml"  # a destabilising yaw loop: far too slow K against d_psi
    gains.write_text("[gains]\nphi = { c1 = 0.01, c2 = 0.01 }\ntheta = { c1 = 0.01, c2 = 0.01 }\n")
    out = tmp_path / "div"
    res = runner.invoke(app, ["run", "scenario1", "-c", "bsc", "--gains", str(gains), "--out",
                              str(out)])
    assert res.exit_code == 1, res.output
    assert "diverged" in res.output and "at t =" in res.output
    assert (out / "COMPLETE").is_file()  # the data up to the divergence is kept
    assert "diverged" in (out / "run.toml").read_text()


def test_memory_cap_refuses_before_allocating(tmp_path):
    from quadrobust.scenario.compile import check_memory

    try:
        check_memory(10**15, "x.toml", "simulation", "the arrays")
    except ConfigError as exc:
        assert "more than half the memory available" in str(exc) and "x.toml" in str(exc)
    else:
        raise AssertionError("no error")
