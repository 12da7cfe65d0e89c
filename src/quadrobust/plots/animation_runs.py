"""The runs of a results folder that an animation can show: a `run` folder (timeseries.csv at
its top) or a study folder (`compare`, `reproduce`: runs/<scenario>__<variant>__<controller>/
each with timeseries.csv), read with the project's readers (io/writers.read_csv, the run's
run.toml, scenario.toml and vehicle.toml)."""

from __future__ import annotations

import csv
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.errors import ConfigError
from quadrobust.io.folder import require_complete
from quadrobust.io.names import safe_name
from quadrobust.io.writers import EXTENSIONS, read_csv
from quadrobust.plots import style as S
from quadrobust.plots.animation import Flight

SERIES = EXTENSIONS["csv"]  # timeseries.csv
NEEDED = ("t", "x", "y", "z", "x_ref", "y_ref", "z_ref", "phi", "theta", "psi")
QUATERNION = ("qw", "qx", "qy", "qz")
DEFAULT_ARM = 0.25  # m: drawn size where a run's vehicle.toml gives none


@dataclass
class RunInfo:
    name: str
    folder: Path
    scenario: str
    variant: str
    controller: str
    stopped: bool  # run.toml's status_code is not 0 (the run diverged or was stopped)


def _toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return {}


def _info(name: str, folder: Path) -> RunInfo:
    run = _toml(folder / "run.toml").get("run", {})
    parts = name.split("__")
    guess = parts if len(parts) == 3 else [name, "baseline", name]
    return RunInfo(name, folder, str(run.get("scenario", guess[0])),
                   str(run.get("variant", guess[1])), str(run.get("controller", guess[2])),
                   run.get("status_code", 0) != 0)


def folder_runs(folder: Path) -> tuple[bool, list[RunInfo]]:
    """(is a study folder, its runs in the folder's order: metrics.csv's rows, then names)."""
    folder = Path(folder)
    if not folder.exists():
        raise ConfigError("DIR", f"{folder}: does not exist; give a results folder written by "
                          "run, compare or reproduce")
    if not folder.is_dir():
        raise ConfigError("DIR", f"{folder}: is not a folder; give a results folder written "
                          "by run, compare or reproduce")
    require_complete(folder)
    if (folder / SERIES).is_file():
        return False, [_info(folder.name, folder)]
    runs_dir = folder / "runs"
    names = sorted(d.name for d in runs_dir.iterdir() if (d / SERIES).is_file()) \
        if runs_dir.is_dir() else []
    if not names:
        raise ConfigError("DIR", f"{folder}: holds no time series: neither {SERIES} at its top "
                          f"(a run folder) nor runs/*/{SERIES} (a compare or reproduce folder); "
                          "Monte Carlo and sweep folders keep none, and a run written with "
                          "a --format that leaves csv out has none to animate")
    infos = {n: _info(n, runs_dir / n) for n in names}
    order: list[str] = []
    try:
        with open(folder / "metrics.csv", newline="", encoding="utf-8") as fh:
            for row in csv.DictReader(fh):
                # the name experiments/study.py: run_folder_name gives a run's folder
                n = "__".join(safe_name(row[k]) for k in ("scenario", "variant", "controller"))
                if n in infos and n not in order:
                    order.append(n)
    except (OSError, KeyError, csv.Error):
        pass
    order += [n for n in names if n not in order]
    return True, [infos[n] for n in order]


def select(study: bool, runs: list[RunInfo], wanted: str | None) -> list[RunInfo]:
    """--runs (comma-separated run names) or, by default, every baseline run of the first
    scenario (all of its runs where it has no baseline)."""
    if wanted is None:
        first = runs[0].scenario
        chosen = [r for r in runs if r.scenario == first and r.variant == "baseline"]
        return chosen or [r for r in runs if r.scenario == first]
    if not study:
        raise ConfigError("--runs", "DIR is one run's folder, which holds a single run; --runs "
                          "chooses among the runs of a compare or reproduce folder")
    names = [w.strip() for w in wanted.split(",") if w.strip()]
    by_name = {r.name: r for r in runs}
    available = ", ".join(by_name)
    if not names:
        raise ConfigError("--runs", f"names no run; available: {available}")
    for n in names:
        if n not in by_name:
            raise ConfigError("--runs", f"no run named {n!r} in this folder; available: "
                              f"{available}")
    if len(set(names)) != len(names):
        raise ConfigError("--runs", f"a run is named twice: {wanted!r}")
    chosen = [by_name[n] for n in names]
    scenarios = sorted({r.scenario for r in chosen})
    if len(scenarios) > 1:
        raise ConfigError("--runs", f"the runs shown together must fly one scenario (one "
                          f"reference); these fly {', '.join(scenarios)}")
    return chosen


def load_flight(info: RunInfo, label: str) -> Flight:
    path = info.folder / SERIES
    try:
        header, data = read_csv(path)
    except (OSError, ValueError) as exc:
        raise ConfigError(str(path), f"cannot be read as a time series ({exc})") from None
    col = {name: i for i, name in enumerate(header)}
    missing = [c for c in NEEDED if c not in col]
    if missing:
        raise ConfigError(str(path), f"has no column {', '.join(missing)}; an animation needs "
                          f"{', '.join(NEEDED)}")
    if data.shape[0] < 2:
        raise ConfigError(str(path), f"has {data.shape[0]} row(s) of data; an animation needs "
                          "at least two. A run shorter than its decimation (compare and "
                          "reproduce write one sample in --export-every, default 10) keeps "
                          "only its first sample: write it again with --export-every 1")
    if data.shape[1] != len(header):
        raise ConfigError(str(path), "needs every column of the header in each row")
    t = data[:, col["t"]]
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ConfigError(str(path), "column t must be finite and increasing")

    def cols(names: tuple[str, ...]) -> np.ndarray:
        return data[:, [col[n] for n in names]]

    for names in (("x", "y", "z"), ("x_ref", "y_ref", "z_ref")):
        with np.errstate(invalid="ignore"):
            drawable = np.all(np.abs(cols(names)) < 1e6, axis=1)  # as animation._finite
        if not drawable.any():
            raise ConfigError(str(path), f"columns {', '.join(names)} hold no finite value "
                              "below 1e6 m in any row; there is nothing to draw")
    quat = cols(QUATERNION) if all(q in col for q in QUATERNION) else None
    arm = _toml(info.folder / "vehicle.toml").get("vehicle", {}).get("arm_length", DEFAULT_ARM)
    arm = float(arm) if isinstance(arm, int | float) and 0 < arm < 100 else DEFAULT_ARM
    return Flight(info.name, label, info.controller, t, cols(("x", "y", "z")),
                  cols(("x_ref", "y_ref", "z_ref")), cols(("phi", "theta", "psi")), quat, arm,
                  info.stopped)


def labels(chosen: list[RunInfo]) -> list[str]:
    """The controller's name; with its variant where two runs share a controller."""
    ctrls = [r.controller for r in chosen]
    return [S.label(r.controller) + (f" ({r.variant})" if ctrls.count(r.controller) > 1 else "")
            for r in chosen]


def title_of(info: RunInfo) -> str:
    scen = _toml(info.folder / "scenario.toml").get("scenario", {})
    title = scen.get("title") if isinstance(scen, dict) else None
    return str(title) if title else info.scenario
