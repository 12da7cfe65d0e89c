"""runs.nc of a Monte Carlo study: the per-run table (runs.csv) as one CF-1.10 NetCDF4 dataset,
metrics, status and t_stop on `controller` x `run`, the sampled parameters on `run` (every
controller flies the same sampled runs: common random numbers)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.io import dataset as D
from quadrobust.io import units as U
from quadrobust.io.tables import table_keys

KEYS = ("run", "controller")


def runs_dataset(rows: list[dict[str, Any]], title: str,
                 history: str = "written by quadrobust") -> Any:
    """rows: the per-run rows as runs.csv holds them (run, controller, sampled values, status,
    t_stop, metrics), in the order controllers x runs."""
    import xarray as xr

    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    runs = sorted({int(r["run"]) for r in rows})
    pos = {k: i for i, k in enumerate(runs)}
    cols = [k for k in table_keys(rows) if k not in KEYS]
    by = {(r["controller"], int(r["run"])): r for r in rows}
    measured = {*metric_names(), "t_stop"}
    variables: dict[str, Any] = {}
    for k in cols:
        text = any(isinstance(r.get(k), str) for r in rows)
        grid = np.full((len(ctrls), len(runs)), "" if text else np.nan,
                       dtype=object if text else np.float64)
        for (c, run), r in by.items():
            if k in r and r[k] is not None:
                grid[ctrls.index(c), pos[run]] = r[k]
        attrs = {"long_name": f"run {k}"} if text else dict(
            zip(("units", "long_name"), U.describe_quantity(k), strict=True))
        if not text and k not in measured and _same_for_every_controller(grid):  # sampled
            variables[k] = (("run",), grid[0], attrs)
        else:
            variables[k] = (("controller", "run"), grid.astype(str) if text else grid, attrs)
    coords = {"run": ("run", np.asarray(runs, dtype=np.int64), {"long_name": "run id",
                                                                 "units": "1"}),
              "controller": ("controller", ctrls, {"long_name": "controller name"})}
    attrs = D.global_attrs(title, history)
    attrs["quadrobust_columns"] = " ".join(table_keys(rows))
    attrs["comment"] = ("the per-run table runs.csv as one dataset; variables on run alone "
                        "are the sampled values, the same for every controller")
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def metric_names() -> list[str]:
    """The whole-run metrics of a batch run (engine/result.py)."""
    from quadrobust.engine import layout as E
    from quadrobust.engine.result import metrics_from_accumulators

    return list(metrics_from_accumulators(np.zeros(E.N_ACCUMULATORS), 1.0))


def _same_for_every_controller(grid: np.ndarray) -> bool:
    a = grid.astype(np.float64)
    return bool(np.all((a == a[0]) & (np.signbit(a) == np.signbit(a[0]))
                       | (np.isnan(a) & np.isnan(a[0]))))


def write_runs_dataset(path: Path, rows: list[dict[str, Any]],
                       title: str = "quadrobust Monte Carlo study") -> Path:
    ds = runs_dataset(rows, title)
    ds.to_netcdf(path, engine="h5netcdf", encoding=D.encoding(ds, compress=False))
    return path


def dataset_rows(ds: Any) -> tuple[list[str], list[dict[str, Any]]]:
    """(the column order, the rows) of a runs.nc, in the order controllers x runs."""
    order = str(ds.attrs.get("quadrobust_columns", "")).split()
    if not order or any(k not in KEYS and k not in ds.variables for k in order):
        raise ValueError("its quadrobust_columns attribute does not name its variables")
    ctrls = [str(c) for c in ds["controller"].values]
    runs = [int(r) for r in ds["run"].values]
    values = {k: np.asarray(ds[k].values) for k in order if k not in KEYS}
    out = []
    for i, c in enumerate(ctrls):
        for j, run in enumerate(runs):
            row: dict[str, Any] = {"run": run, "controller": c}
            for k, a in values.items():
                v = a[j] if a.ndim == 1 else a[i, j]
                row[k] = str(v) if a.dtype.kind in "OUS" else float(v)
            out.append(row)
    return order, out
