"""Readers of the stored time series (CSV, NetCDF4 or NetCDF3, .mat of both layouts) and
their bit-for-bit comparison with a re-run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.experiments.rerun.compare import Tally, column_structure, require_regular


def read_series(path: Path, fmt: str
                ) -> tuple[list[str], dict[str, np.ndarray], dict[str, Any], np.ndarray | None]:
    """(column names in file order, name -> values, the run attributes the file carries, the
    .mat file's `data` matrix or None). Reads the NetCDF4 (CF) and .mat layouts of 0.7 and
    the NetCDF3 and 1 x N .mat files of 0.2/0.3."""
    require_regular(path)
    if fmt == "csv":
        from quadrobust.io.writers import read_csv

        header, data = read_csv(path)
        if data.size and data.shape[1] != len(header):
            raise ValueError(f"{data.shape[1]} numbers a row, {len(header)} column names")
        if data.size == 0:
            data = np.zeros((0, len(header)))
        return list(header), {h: data[:, i] for i, h in enumerate(header)}, {}, None
    if fmt == "netcdf":
        import xarray as xr

        from quadrobust.io.dataset import dataset_columns

        with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as ds:
            ds.load()
            names, raw = dataset_columns(ds)
            attrs = dict(ds.attrs)
        cols = {k: _real(v, k) for k, v in raw.items()}
        run = attrs.get("run")
        if not isinstance(run, str):
            raise ValueError("the file's 'run' attribute (its status) is missing")
        return names, cols, json.loads(run), None
    from quadrobust.io.matfile import read_mat

    names, raw, run, data = read_mat(path)
    cols = {k: _real(v, k) for k, v in raw.items()}
    return names, cols, run, None if data is None else _real(data, "data")


def _real(values: Any, name: str) -> np.ndarray:
    """Float64 values of a stored signal; complex or non-numeric values are refused, not cast
    (a cast would drop an imaginary part silently)."""
    a = np.asarray(values)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"'{name}' holds {a.dtype} values, not real numbers")
    return a.astype(np.float64)


def compare_series(tally: Tally, stored_names: list[str], cols: dict[str, np.ndarray],
                   fresh_names: tuple[str, ...], fresh: np.ndarray, ordered: bool) -> None:
    column_structure(tally, list(cols), list(fresh_names),
                     list(stored_names) if ordered else None)
    lengths = []
    for j, c in enumerate(fresh_names):
        if c not in cols:
            continue
        stored = cols[c]
        if stored.shape != fresh[:, j].shape:
            lengths.append(f"{c} ({stored.size})")
            continue
        tally.numbers(stored, fresh[:, j])
    if lengths:
        tally.structure.append(f"{fresh.shape[0]} rows re-run, other lengths stored: "
                               + ", ".join(lengths[:3]) + (" ..." if len(lengths) > 3 else ""))


def compare_matrix(tally: Tally, stored_names: list[str], matrix: np.ndarray,
                   fresh_names: tuple[str, ...], fresh: np.ndarray) -> None:
    """A stored rows x columns matrix (columns named by `stored_names`) against the re-run."""
    if matrix.ndim != 2 or matrix.shape[1] != len(stored_names):
        tally.structure.append(f"data matrix of shape {matrix.shape}, not rows x "
                               f"{len(stored_names)} columns")
        return
    if matrix.shape[0] != fresh.shape[0]:
        tally.structure.append(f"data matrix: {matrix.shape[0]} rows stored, "
                               f"{fresh.shape[0]} re-run")
        return
    for j, c in enumerate(stored_names):
        if c in fresh_names:
            tally.numbers(matrix[:, j], fresh[:, fresh_names.index(c)])
