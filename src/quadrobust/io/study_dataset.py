"""One NetCDF4 file per study: `results.nc` of compare/reproduce (every run's time series on
`case` x `controller` x `time`, plus status, t_stop and whole-run metrics per run) and
`runs.nc` of Monte Carlo (per-run metrics on `controller` x `run`, the sampled parameters on
`run`). CF-1.10 metadata as in io/dataset.py. Runs shorter than the longest (a diverged run,
a shorter scenario) are padded with NaN; each says so in its `run_status__*` attribute."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.io import dataset as D
from quadrobust.io import units as U

RESULTS_FILE = "results.nc"
RUNS_FILE = "runs.nc"
PER_RUN = ("status", "status_code", "t_stop", "samples")


def case_label(variant: str, scenario: str) -> str:
    return f"{variant}__{scenario}"


def study_dataset(entries: list[tuple[str, str, str, Any]], title: str,
                  history: str = "written by quadrobust") -> Any:
    """entries: (variant, scenario, controller, Result as written to runs/) in study order."""
    import xarray as xr

    cases = list(dict.fromkeys((v, s) for v, s, _, _ in entries))
    ctrls = list(dict.fromkeys(c for _, _, c, _ in entries))
    by_key = {(v, s, c): r for v, s, c, r in entries}
    longest = max((r for *_, r in entries), key=lambda r: r.data.shape[0])
    grid = longest.t
    shared = all(np.array_equal(r.t, grid[:r.data.shape[0]]) for *_, r in entries)
    dim = "time" if shared else "sample"
    nc, nk, nt = len(cases), len(ctrls), grid.size
    layout: dict[str, tuple[tuple[str, ...], bool]] = {}
    for *_, r in entries:
        for var, cols, rotor in D.layout(tuple(r.columns)):
            layout.setdefault(var, (cols, rotor))
    arrays = {var: np.full((nc, nk, nt, 4) if rotor else (nc, nk, nt), np.nan)
              for var, (_, rotor) in layout.items()}
    times = np.full((nc, nk, nt), np.nan)
    status = np.full((nc, nk), "not run", dtype=object)
    code = np.full((nc, nk), -1, dtype=np.int32)
    t_stop = np.full((nc, nk), np.nan)
    samples = np.zeros((nc, nk), dtype=np.int32)
    metric_names = list(dict.fromkeys(m for *_, r in entries for m in r.metrics))
    metrics = {m: np.full((nc, nk), np.nan) for m in metric_names}
    notes: dict[str, str] = {}
    for i, (v, s) in enumerate(cases):
        for j, c in enumerate(ctrls):
            r = by_key.get((v, s, c))
            if r is None:
                continue
            n = r.data.shape[0]
            idx = {col: k for k, col in enumerate(r.columns)}
            times[i, j, :n] = r.t
            for var, (cols, rotor) in layout.items():
                if not all(col in idx for col in cols):
                    continue
                if rotor:
                    arrays[var][i, j, :n, :] = r.data[:, [idx[col] for col in cols]]
                else:
                    arrays[var][i, j, :n] = r.data[:, idx[cols[0]]]
            status[i, j], code[i, j], t_stop[i, j], samples[i, j] = (
                r.status, r.status_code, r.t_stop, n)
            for m in metric_names:
                metrics[m][i, j] = r.metrics.get(m, np.nan)
            notes[f"run_status__{case_label(v, s)}__{c}"] = (
                f"{r.status}; t_stop = {r.t_stop!r} s; {n} of {nt} samples"
                + (", NaN after" if n < nt else ""))
    base = ("case", "controller", dim)
    variables: dict[str, Any] = {}
    for var, (cols, rotor) in layout.items():
        attrs = D.group_attrs(var) if rotor else D.variable_attrs(cols[0])
        variables[var] = (base + ((D.ROTOR_DIM,) if rotor else ()), arrays[var], attrs)
    per_run = ("case", "controller")
    variables["status"] = (per_run, status.astype(str), {"long_name": "run status"})
    variables["status_code"] = (per_run, code, {"long_name": "run status code (0 ok, -1 not "
                                                "run)", "units": "1"})
    variables["t_stop"] = (per_run, t_stop, _metric_attrs("t_stop"))
    variables["samples"] = (per_run, samples, {"long_name": "logged samples of the run (the "
                                               "rest of the time axis is NaN)", "units": "1"})
    for m in metric_names:
        variables[m if m not in variables else f"metric_{m}"] = (per_run, metrics[m],
                                                                 _metric_attrs(m))
    coords: dict[str, Any] = {
        "case": ("case", [case_label(v, s) for v, s in cases],
                 {"long_name": "case: variant__scenario"}),
        "variant": ("case", [v for v, _ in cases], {"long_name": "variant of the study"}),
        "scenario": ("case", [s for _, s in cases], {"long_name": "scenario name"}),
        "controller": ("controller", ctrls, {"long_name": "controller name"}),
    }
    if shared:
        coords["time"] = ("time", grid, D.time_attrs())
    else:  # other sampling grids: one time axis per run
        variables["time"] = (base, times, D.time_attrs())
    if any(rotor for _, rotor in layout.values()):
        name, values, cattrs = D.rotor_coord()
        coords[name] = (name, values, cattrs)
    attrs = D.global_attrs(title, history)
    attrs["comment"] = ("every run of the study; NaN where a run stopped early (diverged), is "
                        "shorter than the longest, or does not log a signal; see status, "
                        "t_stop, samples and the run_status__* attributes")
    attrs.update(notes)
    ds = xr.Dataset(variables, coords=coords, attrs=attrs)
    return ds.isel(case=0) if nc == 1 else ds


def _metric_attrs(name: str) -> dict[str, str]:
    unit, long = U.describe_quantity(name)
    return {"units": unit, "long_name": long}


def write_study_dataset(records: list[Any], path: Path, export_every: int = 1,
                        title: str = "quadrobust study") -> Path:
    """results.nc of a compare/reproduce study from its RunRecords (each time series
    decimated by `export_every`, as runs/ holds it)."""
    entries = [(r.variant, r.scenario, r.controller, decimated(r.result, export_every))
               for r in records]
    ds = study_dataset(entries, title)
    ds.to_netcdf(path, engine="h5netcdf", encoding=D.encoding(ds))
    return path


def decimated(result: Any, every: int) -> Any:
    """The result with every `every`-th logged row (as runs/ holds it)."""
    import dataclasses

    return result if every <= 1 else dataclasses.replace(result, data=result.data[::every])
