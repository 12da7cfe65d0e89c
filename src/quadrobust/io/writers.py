"""Time-series writers: CSV (full float precision), NetCDF (xarray) and MATLAB .mat."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.engine.result import Result

FORMATS = ("csv", "netcdf", "mat")
EXTENSIONS = {"csv": "timeseries.csv", "netcdf": "timeseries.nc", "mat": "timeseries.mat"}

UNITS = {
    "t": "s", "x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad",
    "dx": "m/s", "dy": "m/s", "dz": "m/s", "dphi": "rad/s", "dtheta": "rad/s", "dpsi": "rad/s",
    "x_ref": "m", "y_ref": "m", "z_ref": "m", "psi_ref": "rad", "phi_ref": "rad",
    "theta_ref": "rad", "u_m": "N", "u_phi": "N m", "u_theta": "N m", "u_psi": "N m",
    "omega_r": "rad/s", "w1": "rad/s", "w2": "rad/s", "w3": "rad/s", "w4": "rad/s",
    "d_x": "m/s^2", "d_y": "m/s^2", "d_z": "m/s^2", "d_phi": "rad/s^2", "d_theta": "rad/s^2",
    "d_psi": "rad/s^2", "w1_cmd": "rad/s", "w2_cmd": "rad/s", "w3_cmd": "rad/s",
    "w4_cmd": "rad/s", "qw": "1", "qx": "1", "qy": "1", "qz": "1", "omega_x": "rad/s",
    "omega_y": "rad/s", "omega_z": "rad/s",
}


def write_csv(result: Result, path: Path) -> None:
    """One row per logged control sample; %.17g keeps every float64 exactly."""
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(",".join(result.columns) + "\n")
        np.savetxt(fh, result.data, delimiter=",", fmt="%.17g")


def write_netcdf(result: Result, path: Path, attrs: dict[str, Any]) -> None:
    import xarray as xr

    data = {
        name: ("time", result.data[:, i], {"units": UNITS.get(name, "")})
        for i, name in enumerate(result.columns) if name != "t"
    }
    ds = xr.Dataset(data, coords={"time": ("time", result.t, {"units": "s"})},
                    attrs={k: json.dumps(v) if not isinstance(v, str) else v
                           for k, v in attrs.items()})
    ds.to_netcdf(path, engine="scipy")


def write_mat(result: Result, path: Path, attrs: dict[str, Any]) -> None:
    """A struct per signal name, loadable in MATLAB with `load('timeseries.mat')`."""
    from scipy.io import savemat

    signals = {name: result.data[:, i] for i, name in enumerate(result.columns)}
    savemat(path, {"signals": signals, "columns": np.array(result.columns, dtype=object),
                   "config": json.dumps(attrs)}, do_compression=True)


def write_timeseries(result: Result, folder: Path, formats: tuple[str, ...],
                     attrs: dict[str, Any]) -> list[Path]:
    written = []
    for fmt in formats:
        path = folder / EXTENSIONS[fmt]
        if fmt == "csv":
            write_csv(result, path)
        elif fmt == "netcdf":
            write_netcdf(result, path, attrs)
        else:
            write_mat(result, path, attrs)
        written.append(path)
    return written


def read_csv(path: Path) -> tuple[tuple[str, ...], np.ndarray]:
    with open(path, encoding="utf-8") as fh:
        header = tuple(fh.readline().strip().split(","))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data
