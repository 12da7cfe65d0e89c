"""`quadrobust rerun DIR`: re-run a results folder from its resolved configuration and check
that it gives the same numbers, bit for bit."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from quadrobust.control.contract import get_controller
from quadrobust.engine.simulate import simulate
from quadrobust.errors import QuadrobustError
from quadrobust.io.folder import require_complete
from quadrobust.io.run_folder import versions
from quadrobust.io.writers import read_csv
from quadrobust.model.vehicle import load_vehicle
from quadrobust.scenario.config import load_scenario


def version_note(run: dict) -> str:
    """What a difference may come from: the versions the folder was written with, against these
    (the numbers are promised bit-identical for one machine and one set of versions only)."""
    changed = [f"{k.removesuffix('_version')} {run.get(k, '?')} -> {v}"
               for k, v in versions().items()
               if str(run.get(k, "?")) != v]
    if not changed:
        return ("written with the same quadrobust, Numba, NumPy and Python versions as this "
                "re-run: the difference is not explained by a version change")
    return ("written with other versions than this re-run (" + ", ".join(changed) + "); a new "
            "quadrobust version may move the last bits (CHANGELOG.md says which changes do)")


def rerun(folder: Path) -> tuple[bool, str]:
    """Returns (identical, message). Refuses incomplete folders and folders of other kinds."""
    folder = Path(folder)
    require_complete(folder)
    run_file = folder / "run.toml"
    if not run_file.is_file() or not (folder / "gains.toml").is_file():
        raise QuadrobustError(f"{folder}: not a single-run results folder (no run.toml and "
                              "gains.toml); rerun takes the folder written by `quadrobust run`")
    with open(run_file, "rb") as fh:
        run = tomllib.load(fh)["run"]
    ctrl = get_controller(run["controller"])
    loaded = load_scenario(str(folder / "scenario.toml"))
    plant = load_vehicle(str(folder / "vehicle.toml"), source=str(folder / "vehicle.toml"))
    nominal = load_vehicle(str(folder / "nominal.toml"), source=str(folder / "nominal.toml"))
    gains = ctrl.load_gains(str(folder / "gains.toml")) if ctrl.load_gains else None
    result = simulate(loaded, ctrl, gains, plant=plant, nominal=nominal,
                      log_every=int(run["log_every"]))
    csv = folder / "timeseries.csv"
    if not csv.is_file():
        return result.status_code == run["status_code"], (
            f"re-ran {folder.name}: status {result.status}; no timeseries.csv to compare")
    columns, stored = read_csv(csv)
    every = int(run.get("export_every", 1))
    fresh = result.data[::every]
    if tuple(columns) != tuple(result.columns) or stored.shape != fresh.shape:
        return False, (f"{folder.name}: shape or columns differ (stored {stored.shape}, "
                       f"re-run {fresh.shape}); {version_note(run)}")
    same = np.array_equal(stored, fresh, equal_nan=True)
    if same:
        return True, (f"{folder.name}: re-run identical, bit for bit ({stored.shape[0]} rows x "
                      f"{stored.shape[1]} columns); status {result.status}")
    diff = np.nanmax(np.abs(stored - fresh))
    return False, (f"{folder.name}: re-run differs (max abs difference {diff:.3g}); "
                   f"{version_note(run)}")
