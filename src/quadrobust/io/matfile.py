"""timeseries.mat: MATLAB v5 file readable by `load` (and scipy.io.loadmat).

Variables: `signals` (struct, one N x 1 column per logged signal; a name MATLAB does not take
as a field, e.g. a plugin's `e.R`, is made one, `e_R`), `data` (N x K matrix, the
columns in the order of `columns`), `columns` (1 x K cell of names), `units` and `long_names`
(structs, signal -> text), `config` (the resolved configuration as a nested struct) and
`config_json` (the same as JSON text, exactly). MATLAB:

    S = load('timeseries.mat');
    TT = array2timetable(S.data, 'RowTimes', seconds(S.signals.t), 'VariableNames', S.columns);
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.engine.result import Result
from quadrobust.io import units as U
from quadrobust.io.resolved import config_json, resolved_config

_FIELD = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")  # a MATLAB struct field name


def field_name(key: str) -> str:
    """A key as a MATLAB field: invalid characters become '_', a leading digit gets 'x'."""
    if _FIELD.match(key):
        return key
    text = re.sub(r"[^A-Za-z0-9_]", "_", key) or "x"
    return (text if text[0].isalpha() else "x" + text)[:63]


def field_names(columns: list[str]) -> list[str]:
    """The struct field of each column (`signals`, `units`, `long_names`): the column name when
    MATLAB takes it, else made valid, with a suffix where two would clash."""
    out: list[str] = []
    for c in columns:
        f, k = field_name(c), 2
        while f in out:
            f, k = f"{field_name(c)[:60]}_{k}", k + 1
        out.append(f)
    return out


def mat_struct(value: Any) -> Any:
    """A JSON tree as savemat's nested dicts (structs); lists of numbers as row vectors, other
    lists as cells; None (a JSON null) as an empty matrix."""
    if isinstance(value, dict):
        return {field_name(str(k)): mat_struct(v) for k, v in value.items()}
    if isinstance(value, list):
        if value and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            return np.asarray(value, dtype=np.float64)
        cell = np.empty((len(value),), dtype=object)
        for i, v in enumerate(value):
            cell[i] = mat_struct(v)
        return cell
    if value is None:
        return np.zeros((0, 0))
    return value


def write_mat(result: Result, path: Path, attrs: dict[str, Any]) -> None:
    from scipy.io import savemat

    columns = list(result.columns)
    data = np.ascontiguousarray(result.data, dtype=np.float64)
    fields = field_names(columns)
    signals = {f: data[:, j].reshape(-1, 1) for j, f in enumerate(fields)}
    config = resolved_config(result, attrs)
    cells = np.empty((1, len(columns)), dtype=object)
    cells[0, :] = columns
    savemat(path, {
        "signals": signals, "data": data, "columns": cells,
        "units": {f: U.unit(c) for f, c in zip(fields, columns, strict=True)},
        "long_names": {f: U.long_name(c) for f, c in zip(fields, columns, strict=True)},
        "config": mat_struct(config), "config_json": config_json(config),
    }, do_compression=True, oned_as="column", long_field_names=True)


def read_mat(path: Path) -> tuple[list[str], dict[str, np.ndarray], dict[str, Any],
                                  np.ndarray | None]:
    """(columns, name -> values, the run block, the `data` matrix or None) of a .mat file;
    reads the 0.2/0.3 layout too (1 x N rows, no `data`, `config` a JSON text holding only
    the run block)."""
    from scipy.io import loadmat

    m = loadmat(path, simplify_cells=True)
    signals = m["signals"]
    names = [str(c) for c in np.atleast_1d(m["columns"])]
    fields = field_names(names)
    if sorted(fields) != sorted(str(k) for k in signals):
        raise ValueError("its 'columns' list does not name its signals")
    cols = {c: np.atleast_1d(np.asarray(signals[f])).reshape(-1)
            for c, f in zip(names, fields, strict=True)}
    text = m.get("config_json", m.get("config"))
    if not isinstance(text, str):
        raise ValueError("its 'config_json' (the run's configuration and status) is missing")
    run = json.loads(text).get("run", {})
    data = None
    if "data" in m:
        data = np.asarray(m["data"])
        rows = cols[names[0]].size if names else 0
        if data.ndim < 2:  # simplify_cells squeezes a single row or column
            data = data.reshape(rows, len(names))
    return names, cols, run, data
