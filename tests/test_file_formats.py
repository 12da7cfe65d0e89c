"""The files researchers open: NetCDF4 with CF-1.10 metadata, MATLAB .mat with column vectors,
units and the full configuration, the CSV units sidecar, Result.to_xarray/to_dataframe, the
study datasets (results.nc of compare/reproduce, runs.nc of Monte Carlo), the default log
rate of `quadrobust run`, and `rerun` on the new files."""

from __future__ import annotations

import json
import re
import tomllib
from types import SimpleNamespace

import h5py
import numpy as np
import pytest
import xarray as xr
from scipy.io import loadmat
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.engine.simulate import simulate
from quadrobust.experiments.rerun.compare import Tally
from quadrobust.experiments.rerun.dataset import compare_datasets
from quadrobust.experiments.rerun.series import read_series
from quadrobust.io import units as U
from quadrobust.io.run_folder import write_run
from quadrobust.io.runs_dataset import dataset_rows, write_runs_dataset
from quadrobust.io.study_dataset import decimated, study_dataset, write_study_dataset
from quadrobust.io.writers import read_units_sidecar
from quadrobust.scenario.config import load_scenario

runner = CliRunner()
UDUNITS = re.compile(r"^(1|[A-Za-z]+(-?\d+)?( [A-Za-z]+(-?\d+)?)*)$")  # "m s-1", "N m", "1"


def same_bits(a, b) -> bool:
    """Equal values and signs, NaN equal to NaN (what `rerun` calls bit for bit)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(((a == b) & (np.signbit(a) == np.signbit(b)))
                                              | (np.isnan(a) & np.isnan(b))))


def without_none(tree):
    """A JSON tree as TOML holds it (TOML has no null: tomlw leaves a None out)."""
    if isinstance(tree, dict):
        return {k: without_none(v) for k, v in tree.items() if v is not None}
    if isinstance(tree, list):
        return [without_none(v) for v in tree]
    return tree


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A rigid-body run (quaternion columns) written in every format."""
    loaded = load_scenario("scenario2", duration=1.5, overrides={"plant": {"model": "rigid_body"}})
    result = simulate(loaded, "bsc", log_every=2)
    folder = tmp_path_factory.mktemp("ff") / "run"
    write_run(result, folder, ("csv", "netcdf", "mat"), command="quadrobust run test")
    return result, folder


def test_netcdf4_carries_cf_metadata_on_every_variable(run_folder):
    result, folder = run_folder
    assert (folder / "timeseries.nc").read_bytes()[:4] == b"\x89HDF"  # NetCDF4 (HDF5)
    with xr.open_dataset(folder / "timeseries.nc", engine="h5netcdf") as ds:
        assert ds.attrs["Conventions"] == "CF-1.10"
        assert ds.attrs["source"].startswith("quadrobust ") and ds.attrs["title"]
        assert ds.attrs["institution"] and "quadrobust run test" in ds.attrs["history"]
        for name in list(ds.data_vars) + list(ds.coords):
            attrs = ds[name].attrs
            assert UDUNITS.match(attrs["units"]), (name, attrs["units"])
            assert attrs["long_name"].strip(), name
        t = ds["time"]
        assert (t.attrs["units"], t.attrs["axis"], t.attrs["standard_name"]) == ("s", "T", "time")
        assert ds.sizes["rotor"] == 4 and list(ds["rotor"].values) == [1, 2, 3, 4]
        assert ds["rotor_speed"].dims == ("time", "rotor")
        assert ds["rotor_speed_command"].dims == ("time", "rotor")
        assert "w1" not in ds and "w1_cmd" not in ds
        assert ds["x"].attrs["units"] == "m" and ds["dx"].attrs["units"] == "m s-1"
        assert ds["u_phi"].attrs["units"] == "N m" and ds["d_phi"].attrs["units"] == "rad s-2"
        assert ds["qw"].attrs["units"] == "1" and ds["omega_x"].attrs["units"] == "rad s-1"
        assert "controller diagnostic" in ds["s_x"].attrs["long_name"]
        config = json.loads(ds.attrs["quadrobust_config"])
        assert config["run"]["status"] == result.status


def test_netcdf_round_trip_is_bit_for_bit(run_folder):
    result, folder = run_folder
    with xr.open_dataset(folder / "timeseries.nc", engine="h5netcdf") as ds:
        assert same_bits(ds["time"].values, result.t)
        for k in range(4):
            assert same_bits(ds["rotor_speed"].values[:, k], result[f"w{k + 1}"])
            assert same_bits(ds["rotor_speed_command"].values[:, k], result[f"w{k + 1}_cmd"])
        grouped = {f"w{k}" for k in range(1, 5)} | {f"w{k}_cmd" for k in range(1, 5)}
        for c in result.columns:
            if c not in grouped and c != "t":
                assert same_bits(ds[c].values, result[c]), c
    names, cols, run, _ = read_series(folder / "timeseries.nc", "netcdf")
    assert sorted(names) == sorted(result.columns) and run["t_stop"] == result.t_stop


def test_mat_has_column_vectors_units_and_the_resolved_configuration(run_folder):
    result, folder = run_folder
    m = loadmat(folder / "timeseries.mat")
    n, k = result.data.shape
    signals, units, longs = m["signals"][0, 0], m["units"][0, 0], m["long_names"][0, 0]
    assert set(signals.dtype.names) == set(result.columns)
    for c in result.columns:
        assert signals[c].shape == (n, 1) and same_bits(signals[c][:, 0], result[c])
        assert str(units[c][0]) == U.unit(c) != "" and str(longs[c][0]) == U.long_name(c)
    assert m["data"].shape == (n, k) and same_bits(m["data"], result.data)
    assert [str(c[0]) for c in m["columns"][0]] == list(result.columns)
    config = json.loads(str(m["config_json"][0]))
    saved = {name: tomllib.loads((folder / f"{name}.toml").read_text())
             for name in ("run", "scenario", "vehicle", "nominal", "gains")}
    assert without_none(config["run"]) == saved["run"]["run"]
    assert without_none(config["scenario"]) == saved["scenario"]
    assert without_none(config["plant"]) == saved["vehicle"]["vehicle"]
    assert without_none(config["nominal"]) == saved["nominal"]["vehicle"]
    assert without_none(config["gains"]) == saved["gains"]
    nested = loadmat(folder / "timeseries.mat", simplify_cells=True)["config"]
    assert nested["run"]["controller"] == "bsc"
    assert nested["plant"]["mass"] == saved["vehicle"]["vehicle"]["mass"]
    assert nested["scenario"]["simulation"]["duration"] == 1.5


def test_csv_sidecar_names_every_column_with_its_unit(run_folder):
    result, folder = run_folder
    header = (folder / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == list(result.columns)  # the CSV itself is unchanged: one header row
    rows = read_units_sidecar(folder / "timeseries.units.csv")
    assert [r[0] for r in rows] == header
    assert all(UDUNITS.match(unit) and long for _, unit, long in rows)
    assert dict((c, u) for c, u, _ in rows)["u_m"] == "N"


def test_to_xarray_and_to_dataframe_carry_values_and_units(run_folder):
    result, _ = run_folder
    ds = result.to_xarray()
    assert ds.attrs["Conventions"] == "CF-1.10" and ds["z"].attrs["units"] == "m"
    assert same_bits(ds["z"].values, result["z"]) and same_bits(ds["time"].values, result.t)
    df = result.to_dataframe()
    assert df.index.name == "t" and same_bits(df.index.values, result.t)
    assert list(df.columns) == [c for c in result.columns if c != "t"]
    assert same_bits(df["w3"].values, result["w3"])
    assert df.attrs["units"]["t"] == "s" and df.attrs["units"]["dpsi"] == "rad s-1"
    assert set(df.attrs["units"]) == set(result.columns) == set(df.attrs["long_names"])


def test_unit_table_is_udunits_and_never_empty():
    for name, (unit, long) in {**U.SIGNALS, **U.DIAGNOSTICS, **U.METRICS}.items():
        assert UDUNITS.match(unit) and long, name
    assert U.describe("my_plugin_state") == ("1", U.long_name("my_plugin_state"))
    assert "controller diagnostic" in U.long_name("my_plugin_state")
    assert U.describe("dz_meas")[0] == "m s-1" and "measured" in U.long_name("dz_meas")


def test_rerun_reads_the_new_files_and_notices_a_change(run_folder, tmp_path):
    import shutil

    _, src = run_folder
    folder = tmp_path / "copy"
    shutil.copytree(src, folder)
    res = runner.invoke(app, ["rerun", str(folder)])
    assert res.exit_code == 0, res.output
    for name in ("timeseries.nc", "timeseries.mat", "timeseries.units.csv"):
        assert f"{name}: identical" in res.output
    with h5py.File(folder / "timeseries.nc", "r+") as f:  # one rotor speed, one ulp
        f["rotor_speed"][5, 2] = np.nextafter(f["rotor_speed"][5, 2], np.inf)
    text = (folder / "timeseries.units.csv").read_text()
    (folder / "timeseries.units.csv").write_text(text.replace("u_m,N,", "u_m,kN,"))
    res = runner.invoke(app, ["rerun", str(folder)])
    assert res.exit_code == 1
    lines = {line.split(":")[0]: line for line in res.output.splitlines()}
    assert "1 of" in lines["timeseries.nc"] and "differ" in lines["timeseries.nc"]
    assert "differ" in lines["timeseries.units.csv"]
    assert "timeseries.mat: identical" in res.output


def test_old_netcdf3_and_row_mat_files_still_read(run_folder, tmp_path):
    from scipy.io import savemat

    result, _ = run_folder
    old = xr.Dataset({c: ("time", result[c]) for c in result.columns if c != "t"},
                     coords={"time": ("time", result.t, {"units": "s"})},
                     attrs={"run": json.dumps({"status": "ok"})})
    old.to_netcdf(tmp_path / "old.nc", engine="scipy")
    names, cols, run, _ = read_series(tmp_path / "old.nc", "netcdf")
    assert names == list(result.columns) and run == {"status": "ok"}
    assert all(same_bits(cols[c], result[c]) for c in result.columns)
    savemat(tmp_path / "old.mat", {"signals": {c: result[c] for c in result.columns},
                                   "columns": np.array(result.columns, dtype=object),
                                   "config": json.dumps({"run": {"status": "ok"}})})
    names, cols, run, matrix = read_series(tmp_path / "old.mat", "mat")
    assert matrix is None and run == {"status": "ok"}
    assert all(same_bits(cols[c], result[c]) for c in result.columns)


def test_study_dataset_pads_a_diverged_run_with_nan(tmp_path):
    loaded = load_scenario("scenario2", duration=2.0)
    weak = loaded.vehicle.model_copy(update={"Ixx": loaded.vehicle.Ixx * 0.01,
                                             "Iyy": loaded.vehicle.Iyy * 0.01})
    runs = {("baseline", "bsc"): simulate(loaded, "bsc"), ("baseline", "smc"): simulate(
        loaded, "smc"), ("weak", "bsc"): simulate(loaded, "bsc", plant=weak),
        ("weak", "smc"): simulate(loaded, "smc", plant=weak)}
    lost = runs[("weak", "smc")]
    assert not lost.ok and lost.data.shape[0] < runs[("baseline", "bsc")].data.shape[0]
    records = [SimpleNamespace(variant=v, scenario="scenario2", controller=c, result=r)
               for (v, c), r in runs.items()]
    path = write_study_dataset(records, tmp_path / "results.nc", 2, "test study")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        full = runs[("baseline", "bsc")]
        assert dict(ds.sizes) == {"case": 2, "controller": 2, "time": 1001, "rotor": 4}
        assert ds["x"].dims == ("case", "controller", "time")
        assert ds["rotor_speed"].dims == ("case", "controller", "time", "rotor")
        assert list(ds["case"].values) == ["baseline__scenario2", "weak__scenario2"]
        assert same_bits(ds["time"].values, full.t[::2])
        cut = ds["x"].sel(case="weak__scenario2", controller="smc").values
        n = int(ds["samples"].sel(case="weak__scenario2", controller="smc"))
        assert n == lost.data[::2].shape[0] and same_bits(cut[:n], lost["x"][::2])
        assert np.isnan(cut[n:]).all() and n < 1001
        assert ds["t_stop"].sel(case="weak__scenario2", controller="smc") == lost.t_stop
        assert str(ds["status"].sel(case="weak__scenario2", controller="smc").values) == \
            lost.status
        note = ds.attrs["run_status__weak__scenario2__smc"]
        assert "diverged" in note and "NaN after" in note and repr(lost.t_stop) in note
        assert float(ds["rmse_x"].sel(case="baseline__scenario2", controller="bsc")) == \
            full.metrics["rmse_x"]
        assert ds["rmse_x"].attrs["units"] == "m"
        stored = ds.load()
    fresh = study_dataset([(r.variant, r.scenario, r.controller, decimated(r.result, 2))
                           for r in records], "re-made")
    tally = Tally()
    compare_datasets(tally, stored, fresh)  # what `rerun` does with a study's results.nc
    assert not tally.differs and tally.compared > 4 * 1001 * 50
    stored["z"][1, 0, 10] = np.nextafter(float(stored["z"][1, 0, 10]), np.inf)
    tally = Tally()
    compare_datasets(tally, stored, fresh)
    assert tally.differ == 1


def test_compare_folder_holds_results_nc_without_case_dimension(tmp_path):
    from quadrobust.experiments.study import Case, run_cases

    records = run_cases([Case("baseline", "scenario2", "short", duration=1.0)], ["bsc", "smc"])
    path = write_study_dataset(records, tmp_path / "results.nc", 1, "compare")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert dict(ds.sizes) == {"controller": 2, "time": 1001, "rotor": 4}
        assert list(ds["controller"].values) == ["bsc", "smc"]
        assert str(ds["case"].values) == "baseline__scenario2"
        assert same_bits(ds["psi"].sel(controller="smc").values, records[1].result["psi"])


def test_montecarlo_runs_dataset(tmp_path):
    from quadrobust.analysis.study_config import Study
    from quadrobust.experiments.montecarlo import run_plan, study_plan
    from quadrobust.io.tables import write_rows

    loaded = load_scenario("scenario2", duration=1.0)
    study = Study.model_validate({"vehicle": {"mass": {"relative": 0.2}}})
    plan, base = study_plan(study, loaded, 4, 7, None)
    rows = run_plan(loaded, ["bsc", "smc"], plan, base.pack())
    path = write_runs_dataset(tmp_path / "runs.nc", rows)
    write_rows(tmp_path / "runs.csv", rows)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["Conventions"] == "CF-1.10"
        assert dict(ds.sizes) == {"controller": 2, "run": 4}
        assert ds["mass"].dims == ("run",) and ds["mass"].attrs["units"] == "kg"
        assert ds["rmse_pos"].dims == ("controller", "run")
        assert ds["peak_omega"].attrs["units"] == "rad s-1"
        for r in rows:
            point = {"controller": r["controller"], "run": r["run"]}
            assert float(ds["rmse_pos"].sel(point)) == r["rmse_pos"]
            assert float(ds["mass"].sel(run=r["run"])) == r["mass"]
            assert str(ds["status"].sel(point).values) == r["status"]
        order, back = dataset_rows(ds.load())
    assert order == list(rows[0]) and back == rows


def test_run_logs_at_100_hz_by_default_and_metrics_do_not_depend_on_it(tmp_path):
    outs = {}
    for label, extra in (("default", []), ("every1", ["--log-every", "1"])):
        out = tmp_path / label
        res = runner.invoke(app, ["run", "scenario2", "-c", "bsc", "--duration", "1", "-o",
                                  str(out), *extra])
        assert res.exit_code == 0, res.output
        outs[label] = out
    assert tomllib.loads((outs["default"] / "run.toml").read_text())["run"]["log_every"] == 10
    rows = {k: len((v / "timeseries.csv").read_text().splitlines()) - 1 for k, v in outs.items()}
    assert rows == {"default": 101, "every1": 1001}
    assert (outs["default"] / "metrics.json").read_bytes() == \
        (outs["every1"] / "metrics.json").read_bytes()
    short = tmp_path / "short"  # fewer than 10 control samples: every one is logged
    res = runner.invoke(app, ["run", "scenario2", "-c", "bsc", "--duration", "0.005", "-o",
                              str(short)])
    assert res.exit_code == 0, res.output
    assert tomllib.loads((short / "run.toml").read_text())["run"]["log_every"] == 1
    assert len((short / "timeseries.csv").read_text().splitlines()) == 1 + 6
    loaded = load_scenario("scenario2", duration=1.0)
    assert simulate(loaded, "smc", log_every=1).metrics == simulate(loaded, "smc",
                                                                    log_every=7).metrics


def test_mat_keeps_a_column_name_matlab_cannot_take_as_a_field(run_folder, tmp_path):
    import dataclasses

    from quadrobust.io.matfile import read_mat, write_mat

    result, _ = run_folder
    columns = tuple("e.R" if c == "s_x" else c for c in result.columns)  # a plugin's name
    renamed = dataclasses.replace(result, columns=columns)
    write_mat(renamed, tmp_path / "t.mat", {})
    names, cols, run, matrix = read_mat(tmp_path / "t.mat")
    assert names == list(columns) and same_bits(cols["e.R"], result["s_x"])
    assert same_bits(matrix, result.data) and run["controller"] == "bsc"
    assert loadmat(tmp_path / "t.mat", simplify_cells=True)["units"]["e_R"] == "1"
