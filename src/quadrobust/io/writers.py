"""Time-series writers: CSV (full float precision) with its units sidecar, NetCDF4 (CF-1.10,
xarray + h5netcdf) and MATLAB .mat. Units and long names come from io/units.py."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.engine.result import Result
from quadrobust.io import units as U
from quadrobust.io.matfile import write_mat
from quadrobust.io.units import UNITS  # noqa: F401  (the 0.3 name of the unit table)

FORMATS = ("csv", "netcdf", "mat")
EXTENSIONS = {"csv": "timeseries.csv", "netcdf": "timeseries.nc", "mat": "timeseries.mat"}
UNITS_SIDECAR = "timeseries.units.csv"
SIDECAR_HEADER = ("column", "unit", "long_name")
NETCDF_ENGINE = "h5netcdf"


def write_csv(result: Result, path: Path) -> None:
    """One row per logged control sample; %.17g keeps every float64 exactly."""
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(result.columns) + "\n")
        np.savetxt(fh, result.data, delimiter=",", fmt="%.17g")


def write_units_sidecar(columns: tuple[str, ...], path: Path) -> None:
    """timeseries.units.csv: one row per column of timeseries.csv, in its order."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(SIDECAR_HEADER)
        for c in columns:
            w.writerow((c, *U.describe(c)))


def write_netcdf(result: Result, path: Path, attrs: dict[str, Any],
                 history: str = "written by quadrobust") -> None:
    """NetCDF4 (HDF5) with CF-1.10 metadata (io/dataset.py)."""
    from quadrobust.io.dataset import encoding, run_dataset

    ds = run_dataset(result, attrs, history=history)
    ds.to_netcdf(path, engine=NETCDF_ENGINE, encoding=encoding(ds))


def write_timeseries(result: Result, folder: Path, formats: tuple[str, ...],
                     attrs: dict[str, Any]) -> list[Path]:
    written = []
    history = str((attrs.get("run") or {}).get("command") or "written by quadrobust")
    for fmt in formats:
        path = folder / EXTENSIONS[fmt]
        if fmt == "csv":
            write_csv(result, path)
            write_units_sidecar(tuple(result.columns), folder / UNITS_SIDECAR)
            written.append(folder / UNITS_SIDECAR)
        elif fmt == "netcdf":
            write_netcdf(result, path, attrs, history)
        else:
            write_mat(result, path, attrs)
        written.append(path)
    return written


def read_csv(path: Path) -> tuple[tuple[str, ...], np.ndarray]:
    with open(path, encoding="utf-8") as fh:
        header = tuple(fh.readline().strip().split(","))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


def read_units_sidecar(path: Path) -> list[tuple[str, str, str]]:
    """The rows of timeseries.units.csv; ValueError when it is not that file."""
    with open(path, encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows or tuple(rows[0]) != SIDECAR_HEADER:
        raise ValueError(f"its header is not {','.join(SIDECAR_HEADER)}")
    bad = [i + 2 for i, r in enumerate(rows[1:]) if len(r) != 3]
    if bad:
        raise ValueError(f"line {bad[0]} does not have 3 fields")
    return [(r[0], r[1], r[2]) for r in rows[1:]]
