"""Writing one run's results folder: time series, the complete resolved configuration, metrics."""

from __future__ import annotations

import dataclasses
import platform
from pathlib import Path
from typing import Any

import numba
import numpy as np

from quadrobust import __version__
from quadrobust.control.contract import get_controller
from quadrobust.engine.result import Result
from quadrobust.io import tomlw
from quadrobust.io.folder import atomic_folder, write_json
from quadrobust.io.writers import write_timeseries


def versions() -> dict[str, str]:
    """The versions a results folder records (and `rerun` compares with its own)."""
    return {"quadrobust_version": __version__, "numba_version": numba.__version__,
            "numpy_version": np.__version__, "python": platform.python_version()}


def save_scenario(folder: Path, loaded: Any, prefix: str = "") -> None:
    """The resolved scenario and its resolved vehicle, so a resume or a rerun reads nothing
    outside the folder (a vehicle file named by a relative path is not read again)."""
    (folder / f"{prefix}scenario.toml").write_text(tomlw.dumps(loaded.resolved()),
                                                   encoding="utf-8")
    (folder / f"{prefix}vehicle.toml").write_text(
        "# resolved plant vehicle of the scenario\n"
        + tomlw.dumps({"vehicle": loaded.vehicle.model_dump()}), encoding="utf-8")


def load_saved_scenario(folder: Path, prefix: str = "") -> Any:
    """The scenario `save_scenario` wrote, with its saved vehicle."""
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import load_scenario

    vpath = str(Path(folder) / f"{prefix}vehicle.toml")
    return load_scenario(str(Path(folder) / f"{prefix}scenario.toml"),
                         vehicle=load_vehicle(vpath, source=vpath))


def run_config(result: Result, command: str | None = None, seed: int = 0) -> dict[str, Any]:
    """Everything needed to re-run: scenario, plant, nominal, gains, engine settings, versions."""
    cfg = result.config
    gains = cfg["gains"]
    ctrl_oracle = bool(get_controller(result.controller).oracle(gains))
    return {
        "run": {
            **versions(),
            "command": command or "",
            "seed": seed,
            "controller": result.controller,
            "scenario": result.scenario,
            "log_every": int(cfg.get("log_every", 1)),
            "status": result.status,
            "status_code": result.status_code,
            "t_stop": result.t_stop,
            "plant_model": str(cfg.get("plant_model", "chapter")),
            "infeasible_time": float(result.metrics["infeasible_time"]),
            "disturbance_feedforward_oracle": ctrl_oracle,
        },
        "scenario": cfg["scenario"].resolved(),
        "plant": cfg["plant"].resolved(),
        "nominal": cfg["nominal"].resolved(),
        "gains": gains.model_dump(),
    }


def write_run(result: Result, folder: Path, formats: tuple[str, ...] = ("csv",),
              overwrite: bool = False, command: str | None = None,
              export_every: int = 1, extra: dict[str, Any] | None = None,
              inputs: tuple[str, ...] = (), locked: bool = False) -> Path:
    """Write a run's folder; `export_every` > 1 writes every N-th logged row of the time series
    (the metrics are always those of the full-rate run); `extra` goes into run.toml's [run]
    (e.g. the variant of a reproduce run); `inputs` are the command's input files, which the
    output folder may not hold; `locked`: the caller holds the output's lock already."""
    conf = run_config(result, command)
    conf["run"]["export_every"] = export_every
    conf["run"]["formats"] = list(formats)
    conf["run"].update(extra or {})
    exported = result
    if export_every > 1:
        exported = dataclasses.replace(result, data=result.data[::export_every])
    with atomic_folder(folder, overwrite, inputs, locked) as tmp:
        write_timeseries(exported, tmp, formats, {"run": conf["run"]})
        (tmp / "scenario.toml").write_text(
            "# resolved scenario: every default filled in; a valid scenario file\n"
            + tomlw.dumps(conf["scenario"]), encoding="utf-8")
        (tmp / "vehicle.toml").write_text(
            "# resolved plant vehicle (the true model)\n" + tomlw.dumps({"vehicle": conf["plant"]}),
            encoding="utf-8")
        (tmp / "nominal.toml").write_text(
            "# resolved nominal vehicle (what the controller believes)\n"
            + tomlw.dumps({"vehicle": conf["nominal"]}), encoding="utf-8")
        (tmp / "gains.toml").write_text("# resolved gains\n" + tomlw.dumps(conf["gains"]),
                                        encoding="utf-8")
        banner = ""
        if conf["run"]["disturbance_feedforward_oracle"]:
            banner = ("# WARNING: disturbance_feedforward = true: the controller used the TRUE\n"
                      "# disturbance (chapter-literal Eqs. 44-45, an oracle no real controller"
                      " has)\n")
        (tmp / "run.toml").write_text(banner + tomlw.dumps({"run": conf["run"]}),
                                      encoding="utf-8")
        write_json(tmp / "metrics.json", {"status": result.status, "metrics": result.metrics})
    return folder
