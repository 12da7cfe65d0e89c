"""`quadrobust rerun DIR` re-creates every numeric artefact of a results folder and compares it
bit for bit: exit 0 identical, 1 differs (naming the file), 3 not fully checked, 2 bad input."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from quadrobust.cli import app

runner = CliRunner()


def _cli(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def _rerun(folder, *args: str):
    return _cli("rerun", folder, *args)


def _line(res, name: str) -> str:
    """The output line about `name` (a file of the folder)."""
    for line in res.output.splitlines():
        if line.startswith(f"{name}: "):
            return line
    raise AssertionError(f"no line about {name} in:\n{res.output}")


def _verdict(res) -> str:
    return [line for line in res.output.splitlines() if line.startswith("verdict: ")][-1]


def _bump(x: float) -> float:
    """The next float64 after x: the smallest change a number can have."""
    return float(np.nextafter(x, np.inf))


def _edit_cell(csv, row: int, column: str, new) -> None:
    lines = csv.read_text().splitlines()
    header = lines[0].split(",")
    fields = lines[row].split(",")
    j = header.index(column)
    fields[j] = new(fields[j])
    lines[row] = ",".join(fields)
    csv.write_text("\n".join(lines) + "\n")


def _write_manifest(folder) -> None:
    """A MANIFEST.json of the folder as it is now (the format quadrobust writes)."""
    files = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and p.name not in ("COMPLETE", "MANIFEST.json"):
            files[rel] = {"bytes": p.stat().st_size,
                          "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
    (folder / "MANIFEST.json").write_text(json.dumps({"files": files}, indent=2))


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """Results folders of every kind, written once through the CLI (copied before tampering)."""
    base = tmp_path_factory.mktemp("made")
    (base / "s.toml").write_text("[vehicle]\nmass = { relative = 0.1 }\n")
    commands = [
        ["run", "scenario2", "-c", "bsc", "--duration", "1", "--out", str(base / "run"),
         "--format", "csv,netcdf,mat"],
        ["run", "scenario2", "-c", "pidsmc", "--duration", "1", "--out", str(base / "nc"),
         "--format", "netcdf"],
        ["compare", "scenario2", "--controllers", "bsc,pidsmc", "--duration", "1", "--out",
         str(base / "cmp")],
        ["montecarlo", "scenario2", "--controllers", "bsc", "--runs", "6", "--duration", "1",
         "--study", str(base / "s.toml"), "--out", str(base / "mc"), "--parquet"],
        ["sweep", "scenario2", "--param", "mass=0.4:0.6:3", "--controllers", "bsc",
         "--duration", "1", "--out", str(base / "sweep"), "--parquet"],
    ]
    for argv in commands:
        # argv as a shell gives it, so run.toml records the command that wrote the folder
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(sys, "argv", ["quadrobust", *argv])
            res = runner.invoke(app, argv)
        assert res.exit_code == 0, res.output
    return base


@pytest.fixture
def copy(made, tmp_path):
    def make(name: str):
        return shutil.copytree(made / name, tmp_path / name)
    return make


# --- single runs ----------------------------------------------------------------------------


def test_a_run_in_every_format_reruns_identical(made):
    res = _rerun(made / "run")
    assert res.exit_code == 0, res.output
    for name in ("timeseries.csv", "timeseries.nc", "timeseries.mat", "metrics.json",
                 "run.toml"):
        assert ": identical" in _line(res, name)
    assert _verdict(res).startswith("verdict: re-run identical, bit for bit")


def test_a_netcdf_only_run_is_compared_and_a_tampered_value_found(copy):
    import xarray as xr

    folder = copy("nc")
    res = _rerun(folder)
    assert res.exit_code == 0, res.output
    assert "timeseries.nc: identical" in res.output and "timeseries.csv" not in res.output
    path = folder / "timeseries.nc"
    with xr.open_dataset(path) as ds:
        ds.load()
    ds["z"].values[10] = _bump(float(ds["z"].values[10]))
    ds.to_netcdf(path)
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    line = _line(res, "timeseries.nc")
    assert "differs" in line and "1 of" in line and "max abs difference" in line
    assert "timeseries.nc" in _verdict(res)


def test_a_tampered_metrics_json_value_differs(copy):
    folder = copy("run")
    data = json.loads((folder / "metrics.json").read_text())
    data["metrics"]["rmse_pos"] = _bump(data["metrics"]["rmse_pos"])
    (folder / "metrics.json").write_text(json.dumps(data, indent=2))
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    assert "differs" in _line(res, "metrics.json") and "metrics.json" in _verdict(res)
    assert "same quadrobust, Numba, NumPy and Python versions" in res.output


def test_an_edited_status_in_run_toml_differs(copy):
    folder = copy("run")
    text = (folder / "run.toml").read_text()
    assert 'status = "ok"' in text
    (folder / "run.toml").write_text(text.replace('status = "ok"', 'status = "edited"'))
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    line = _line(res, "run.toml")
    assert "differs" in line and "'edited' stored" in line


def test_a_nan_put_into_the_csv_differs_as_a_nan(copy):
    folder = copy("run")
    _edit_cell(folder / "timeseries.csv", 20, "x", lambda _: "nan")
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    line = _line(res, "timeseries.csv")
    assert "differs" in line and "1 a NaN or missing value against a number" in line


def test_a_tampered_mat_file_differs(copy):
    from scipy.io import loadmat, savemat

    folder = copy("run")
    path = folder / "timeseries.mat"
    m = loadmat(path, simplify_cells=True)
    m["signals"]["u_m"][30] += 1e-9
    savemat(path, {"signals": m["signals"], "columns": np.array(m["columns"], dtype=object),
                   "config": m["config"]}, do_compression=True)
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    assert "differs" in _line(res, "timeseries.mat")
    assert "timeseries.csv: identical" in res.output


def test_an_unknown_numeric_file_is_not_fully_checked(copy):
    folder = copy("run")
    (folder / "extra.csv").write_text("a,b\n1,2\n")
    res = _rerun(folder)
    assert res.exit_code == 3, res.output
    assert "not fully checked" in _line(res, "extra.csv")
    assert _verdict(res).startswith("verdict: not fully checked")
    assert "identical, bit for bit" not in res.output


def test_a_deleted_timeseries_the_run_toml_names_is_not_fully_checked(copy):
    folder = copy("run")
    (folder / "timeseries.nc").unlink()
    res = _rerun(folder)
    assert res.exit_code == 3, res.output
    line = _line(res, "timeseries.nc")
    assert "not fully checked" in line and "missing" in line
    assert "identical, bit for bit" not in res.output


def test_manifest_lists_are_checked(copy):
    folder = copy("run")
    run_toml = folder / "run.toml"  # a run.toml that says neither its formats nor its command
    lines = [line for line in run_toml.read_text().splitlines()
             if not line.startswith(("formats", "command"))]
    run_toml.write_text("\n".join(lines) + "\n")
    _write_manifest(folder)
    res = _rerun(folder)
    assert res.exit_code == 0, res.output
    assert "MANIFEST.json: identical" in res.output
    # a changed input, even with the same numbers, is a folder that is not as written
    original = (folder / "vehicle.toml").read_text()
    with open(folder / "vehicle.toml", "a") as fh:
        fh.write("# a comment\n")
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    assert "changed since it was written" in _line(res, "vehicle.toml")
    (folder / "vehicle.toml").write_text(original)
    # a file the manifest lists is gone: not fully checked
    (folder / "timeseries.mat").unlink()
    res = _rerun(folder)
    assert res.exit_code == 3, res.output
    assert "MANIFEST.json lists it" in _line(res, "timeseries.mat")


# --- reproduce and compare folders ----------------------------------------------------------


def test_a_compare_folder_reruns_identical_tables_included(made):
    res = _rerun(made / "cmp")
    assert res.exit_code == 0, res.output
    for name in ("metrics.csv", "metrics.json", "events.csv", "windows.json",
                 "runs/scenario2__baseline__bsc/timeseries.csv",
                 "runs/scenario2__baseline__pidsmc/metrics.json"):
        assert ": identical" in _line(res, name)
    assert "figures/" in res.output and "report.html" in res.output  # said not to be compared


def test_a_tampered_compare_table_or_run_differs(copy):
    folder = copy("cmp")
    _edit_cell(folder / "metrics.csv", 2, "rmse_pos", lambda v: repr(_bump(float(v))))
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    assert "differs" in _line(res, "metrics.csv")
    assert "identical" in _line(res, "metrics.json")
    run = "runs/scenario2__baseline__bsc/timeseries.csv"
    _edit_cell(folder / run, 5, "y", lambda v: repr(float(v) + 1e-9))
    res = _rerun(folder)
    assert res.exit_code == 1 and "differs" in _line(res, run)


def test_the_variant_is_read_from_the_folder_name_when_run_toml_lacks_it():
    from quadrobust.experiments.rerun.study import variant_from_name

    assert variant_from_name("scenario1__zero_after_40__bsc", "scenario1", "bsc") == \
        "zero_after_40"
    assert variant_from_name("my_scen__raw__pd", "my scen", "pd") == "raw"


# --- Monte Carlo and sweeps ------------------------------------------------------------------


def test_a_montecarlo_folder_reruns_identical(made):
    res = _rerun(made / "mc")
    assert res.exit_code == 0, res.output
    assert "all 6 runs" in _line(res, "runs.csv")
    for name in ("runs.csv", "runs.parquet", "summary.csv", "summary.json"):
        assert ": identical" in _line(res, name)
    res = _rerun(made / "mc", "--runs", "2")
    assert res.exit_code == 0, res.output
    assert "2 of 6 runs (ids 0, 5)" in _line(res, "runs.csv")


def test_a_tampered_montecarlo_row_in_the_sample_differs(copy):
    folder = copy("mc")
    _edit_cell(folder / "runs.csv", 1, "tv_u_m", lambda v: repr(_bump(float(v))))  # run 0
    res = _rerun(folder, "--runs", "2")
    assert res.exit_code == 1, res.output
    assert "differs" in _line(res, "runs.csv") and "runs.csv" in _verdict(res)
    assert "differs" in _line(res, "runs.parquet")  # no longer the same as runs.csv


def test_a_tampered_montecarlo_summary_differs(copy):
    folder = copy("mc")
    _edit_cell(folder / "summary.csv", 1, "mean", lambda v: repr(_bump(float(v))))
    res = _rerun(folder)
    assert res.exit_code == 1, res.output
    assert "differs" in _line(res, "summary.csv")
    assert "identical" in _line(res, "summary.json")


def _as_written_by_0_7(folder) -> None:
    """The folder as 0.7.0 wrote it: its summary without the columns 0.8.0 added, in 0.7.0's
    column order, and run.toml naming 0.7.0 (a real 0.7.0 folder reruns identical this way)."""
    import csv

    from quadrobust.experiments.rerun.batch import LAYOUT_0_7

    with open(folder / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(folder / "summary.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, LAYOUT_0_7, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    old = [{k: r[k] for k in LAYOUT_0_7} for r in json.loads((folder / "summary.json").read_text())]
    (folder / "summary.json").write_text(json.dumps(old, indent=2))
    run = folder / "run.toml"
    text = run.read_text()
    assert 'quadrobust_version = "' in text
    run.write_text(re.sub(r'quadrobust_version = "[^"]*"', 'quadrobust_version = "0.7.0"', text))
    _write_manifest(folder)


def test_a_summary_written_by_0_7_is_compared_in_its_own_columns(copy):
    folder = copy("mc")
    _as_written_by_0_7(folder)
    res = _rerun(folder)
    assert "before the columns excluded, mean_low" in res.output
    for name in ("summary.csv", "summary.json"):
        assert ": identical" in _line(res, name), res.output
    _edit_cell(folder / "summary.csv", 1, "mean", lambda v: repr(_bump(float(v))))
    _write_manifest(folder)
    res = _rerun(folder)
    assert res.exit_code == 1 and "differs" in _line(res, "summary.csv")  # still checked


def test_parquet_without_pyarrow_is_not_fully_checked(copy, monkeypatch):
    folder = copy("mc")
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    res = _rerun(folder)
    assert res.exit_code == 3, res.output
    assert "pyarrow" in _line(res, "runs.parquet")


def test_a_sweep_folder_reruns_identical_and_a_tampered_point_differs(made, copy):
    res = _rerun(made / "sweep")
    assert res.exit_code == 0, res.output
    assert "all 3 grid points" in _line(res, "points.csv")
    assert "identical" in _line(res, "points.parquet")
    folder = copy("sweep")
    _edit_cell(folder / "points.csv", 3, "rmse_pos", lambda v: repr(_bump(float(v))))
    res = _rerun(folder, "--runs", "2")  # points 0 and 2: the last is always re-run
    assert res.exit_code == 1, res.output
    assert "differs" in _line(res, "points.csv")


def test_sample_ids_spread_over_the_runs():
    from quadrobust.experiments.rerun import sample_ids

    ids = sample_ids(100, 10)
    assert len(ids) == 10 and ids[0] == 0 and ids[-1] == 99
    assert sample_ids(6, 10) == list(range(6))
    assert sample_ids(5, 1) == [0, 4]


# --- bad input ------------------------------------------------------------------------------


def test_bad_input_exits_2_without_a_traceback(copy, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "COMPLETE").write_text("complete\n")
    res = _rerun(empty)
    assert res.exit_code == 2 and "not a results folder" in res.output
    (empty / "run.toml").write_text('[run]\ncontroller = "bsc"\n')
    (empty / "tuned_gains.toml").write_text("")
    res = _rerun(empty)
    assert res.exit_code == 2 and "a tuning folder" in res.output
    folder = copy("run")
    (folder / "run.toml").write_text("[run\ncontroller = 3\n")
    res = _rerun(folder)
    assert res.exit_code == 2 and "malformed TOML" in res.output
    assert isinstance(res.exception, SystemExit) and "Traceback" not in res.output
    (folder / "run.toml").write_text("[run]\ncontroller = 3\nlog_every = 1\n")
    res = _rerun(folder)
    assert res.exit_code == 2 and "run.controller" in res.output
    res = _rerun(folder, "--runs", "0")
    assert res.exit_code == 2 and "--runs" in res.output
