"""One run as a CF-1.10 xarray Dataset (what `Result.to_xarray()` returns and timeseries.nc
holds), and the way back from such a file to the run's columns.

Layout: a `time` coordinate (s, axis T); every logged column a variable on `time` named as
the column, but the rotor speeds w1..w4 and the commands w1_cmd..w4_cmd, which are
`rotor_speed(time, rotor)` and `rotor_speed_command(time, rotor)` on a `rotor` dimension of
size 4 (rotor numbers 1..4). Every variable carries `units` (UDUNITS), `long_name` and
`quadrobust_column` (the column name(s) it holds, so a reader gets the columns back exactly).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadrobust import __version__
from quadrobust.io import units as U
from quadrobust.model import layout as L

CONVENTIONS = "CF-1.10"
ROTOR_DIM = "rotor"
ROTOR_GROUPS = {
    "rotor_speed": (tuple(L.ROTOR_NAMES), "applied rotor speed"),
    "rotor_speed_command": (tuple(w + "_cmd" for w in L.ROTOR_NAMES),
                            "commanded rotor speed (before any limit)"),
}
RESERVED = {"time", ROTOR_DIM, *ROTOR_GROUPS}


def time_attrs() -> dict[str, str]:
    return {"units": "s", "standard_name": "time", "axis": "T",
            "long_name": "time since the start of the run (control sample times)"}


def rotor_coord() -> tuple[str, np.ndarray, dict[str, str]]:
    return (ROTOR_DIM, np.arange(1, 5, dtype=np.int32),
            {"long_name": "rotor number i of w_i ('+' mixer: rotors 1, 3 on the x arm, 2, 4 "
                          "on the y arm)",
             "units": "1"})


def variable_attrs(column: str) -> dict[str, str]:
    unit, long = U.describe(column)
    attrs = {"units": unit, "long_name": long, "quadrobust_column": column}
    std = U.standard_name(column)
    if std:
        attrs["standard_name"] = std
    return attrs


def variable_name(column: str) -> str:
    """The variable of a column: its own name unless a reserved name (a plugin's diagnostic
    called `time` or `rotor_speed`), which gets a `signal_` prefix."""
    return f"signal_{column}" if column in RESERVED else column


def layout(columns: tuple[str, ...]) -> list[tuple[str, tuple[str, ...], bool]]:
    """(variable name, the columns it holds, on the rotor dimension?) for the columns but `t`,
    in column order (a rotor group where its first member stood)."""
    have = set(columns)
    grouped = {c: var for var, (cols, _) in ROTOR_GROUPS.items() if have >= set(cols)
               for c in cols}
    out: list[tuple[str, tuple[str, ...], bool]] = []
    for c in columns:
        if c == "t":
            continue
        if c in grouped:
            var = grouped[c]
            if c == ROTOR_GROUPS[var][0][0]:
                out.append((var, ROTOR_GROUPS[var][0], True))
            continue
        out.append((variable_name(c), (c,), False))
    return out


def group_attrs(var: str) -> dict[str, str]:
    cols, long = ROTOR_GROUPS[var]
    return {"units": U.unit(cols[0]), "long_name": long, "quadrobust_column": " ".join(cols)}


def global_attrs(title: str, history: str) -> dict[str, str]:
    return {"Conventions": CONVENTIONS, "title": title,
            "institution": "not recorded (a simulation written by quadrobust)",
            "source": f"quadrobust {__version__}",
            # no date: the same run gives the same file, bit for bit (docs/reliability.md)
            "history": f"quadrobust {__version__}: {history}",
            "references": "docs/file-formats.md of quadrobust (the file layout)"}


def run_dataset(result: Any, attrs: dict[str, Any] | None = None,
                history: str = "written by quadrobust") -> Any:
    """The run as an xarray Dataset; `attrs` (the resolved configuration) is stored as JSON in
    the `quadrobust_config` attribute and its run block in `run`."""
    import xarray as xr

    from quadrobust.io.resolved import config_json, resolved_config

    idx = {c: i for i, c in enumerate(result.columns)}
    data = result.data
    variables: dict[str, Any] = {}
    for var, cols, rotor in layout(tuple(result.columns)):
        if rotor:
            block = data[:, [idx[c] for c in cols]]
            variables[var] = (("time", ROTOR_DIM), block, group_attrs(var))
        else:
            variables[var] = ("time", data[:, idx[cols[0]]], variable_attrs(cols[0]))
    coords: dict[str, Any] = {"time": ("time", data[:, idx["t"]], time_attrs())}
    if any(len(v[0]) == 2 for v in variables.values()):
        name, values, cattrs = rotor_coord()
        coords[name] = (name, values, cattrs)
    config = resolved_config(result, attrs)
    run = config["run"]
    gattrs = global_attrs(f"quadrobust run: {result.controller} on {result.scenario}", history)
    gattrs.update({"controller": result.controller, "scenario": result.scenario,
                   "status": result.status, "status_code": np.int32(result.status_code),
                   "t_stop": float(result.t_stop),
                   "comment": "one row per logged control sample; the run stopped at t_stop "
                              "(status says why when it diverged)",
                   "run": config_json(run), "quadrobust_config": config_json(config)})
    return xr.Dataset(variables, coords=coords, attrs=gattrs)


def encoding(ds: Any, compress: bool = True) -> dict[str, dict[str, Any]]:
    """No _FillValue (NaN stays NaN, as the run logged it); floats deflated losslessly."""
    enc: dict[str, dict[str, Any]] = {}
    for name in list(ds.data_vars) + list(ds.coords):
        v = ds[name]
        e: dict[str, Any] = {}
        if v.dtype.kind == "f":
            e["_FillValue"] = None
            if compress and v.size > 0 and name in ds.data_vars:
                e.update(zlib=True, complevel=4, shuffle=True)
        enc[str(name)] = e
    return enc


def dataset_columns(ds: Any) -> tuple[list[str], dict[str, np.ndarray]]:
    """(column names, name -> values) of a run file: the new layout (quadrobust_column
    attributes, rotor groups) and the one-variable-per-column files of 0.2/0.3 alike. Values
    are read as they are stored (a cast would hide a complex or text variable)."""
    names = ["t"]
    cols: dict[str, np.ndarray] = {"t": np.asarray(ds["time"].values)}
    for var in ds.data_vars:
        v = ds[var]
        label = v.attrs.get("quadrobust_column")
        members = str(label).split() if isinstance(label, str) and label else [str(var)]
        if ROTOR_DIM in v.dims and v.ndim == 2:
            block = np.asarray(v.transpose("time", ROTOR_DIM).values)
            if block.shape[1] != len(members):
                raise ValueError(f"'{var}': {block.shape[1]} rotors, {len(members)} column "
                                 "names in its quadrobust_column attribute")
            for j, c in enumerate(members):
                names.append(c)
                cols[c] = block[:, j]
            continue
        if v.ndim != 1 or len(members) != 1:
            raise ValueError(f"'{var}' has dimensions {v.dims}, not (time,) or (time, rotor)")
        key = members[0] if members[0] != "t" else "t (a variable)"  # never replaces time
        names.append(key)
        cols[key] = np.asarray(v.values)
    for c in ds.coords:
        if str(c) == ROTOR_DIM:
            if not np.array_equal(np.asarray(ds[c].values), np.arange(1, 5)):
                raise ValueError("its rotor coordinate is not 1, 2, 3, 4")
        elif str(c) != "time":
            cols[f"coordinate {c}"] = np.asarray(ds[c].values)
    return names, cols
