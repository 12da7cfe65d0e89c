"""Re-running one run folder (written by `quadrobust run`, or one of a study's `runs/`)."""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadrobust.config import read_toml, validate
from quadrobust.errors import ConfigError
from quadrobust.experiments.rerun.compare import (
    Tally,
    as_written,
    bits_equal,
    read_json,
    require_regular,
    why,
)
from quadrobust.experiments.rerun.report import Report
from quadrobust.experiments.rerun.series import compare_matrix, compare_series, read_series
from quadrobust.io.writers import EXTENSIONS, FORMATS, UNITS_SIDECAR

INPUTS = ("run.toml", "scenario.toml", "vehicle.toml", "nominal.toml", "gains.toml")
SERIES = {name: fmt for fmt, name in EXTENSIONS.items()}  # file name -> format


def run_roles(rel: str) -> str | None:
    if rel in SERIES or rel in ("metrics.json", UNITS_SIDECAR):
        return "compared"
    return "input" if rel in INPUTS else None


@dataclass
class Rerun:
    """A run folder re-run: the fresh result, the scenario it flew, its run.toml [run]."""

    folder: Path
    result: Any
    loaded: Any
    run: dict[str, Any]


def read_run(folder: Path) -> dict[str, Any]:
    """run.toml's [run] table (a ConfigError, exit 2, when it is malformed)."""
    path = folder / "run.toml"
    data = read_toml(path)
    run = data.get("run")
    if not isinstance(run, dict):
        raise ConfigError(str(path), "no [run] table: not a run.toml quadrobust wrote")
    return run


def need(run: dict[str, Any], key: str, kind: type | tuple[type, ...], source: str,
         default: Any = None) -> Any:
    """A key of run.toml's [run], of the given type (bool is never taken for int)."""
    if key not in run:
        if default is not None:
            return default
        raise ConfigError(source, "missing (a run.toml quadrobust wrote has it)", key=f"run.{key}")
    value = run[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise ConfigError(source, f"expected {names}, got {value!r}", key=f"run.{key}")
    return value


def load_saved(folder: Path, scenario: str = "scenario.toml", vehicle: str | None = None) -> Any:
    """The resolved scenario a folder holds; with `vehicle`, the saved resolved vehicle is used
    as it is (the scenario's vehicle name or file is not read again)."""
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import LoadedScenario, Scenario

    path = folder / scenario
    cfg = validate(Scenario, read_toml(path), str(path))
    if vehicle is not None:
        vpath = str(folder / vehicle)
        v = load_vehicle(vpath, source=vpath)
    else:
        v = load_vehicle(cfg.scenario.vehicle, dict(cfg.vehicle_overrides) or None, str(path))
    return LoadedScenario(cfg, v, str(path))


def controller(name: str, source: str) -> Any:
    from quadrobust.control.contract import get_controller

    try:
        return get_controller(name)
    except ConfigError as exc:
        raise ConfigError(source, f"{exc.detail}; a plugin's controller needs --plugin FILE",
                          key="run.controller") from None


def formats_written(run: dict[str, Any]) -> set[str] | None:
    """The time-series formats run.toml says were written: its `formats`, else the
    `--format` of a recorded `quadrobust run` command; None when it does not say."""
    fmts = run.get("formats")
    if isinstance(fmts, list) and all(isinstance(f, str) for f in fmts):
        return {f for f in fmts if f in FORMATS}
    try:
        words = shlex.split(str(run.get("command", "")))
    except ValueError:
        return None
    if words[:2] != ["quadrobust", "run"]:
        return None
    text = "csv"  # the default of `quadrobust run --format`
    for i, w in enumerate(words):
        if w == "--format" and i + 1 < len(words):
            text = words[i + 1]
        elif w.startswith("--format="):
            text = w.split("=", 1)[1]
    return {f.strip() for f in text.split(",") if f.strip() in FORMATS}


def rerun_folder(folder: Path, report: Report, prefix: str = "",
                 formats: set[str] | None = None) -> Rerun | None:
    """Re-run one run folder and compare its time series (every format), metrics.json and
    run.toml's status. `formats`: the formats the folder should hold when run.toml does not
    say. None when the folder cannot be re-run (reported as not fully checked)."""
    from quadrobust.engine.simulate import simulate
    from quadrobust.model.vehicle import load_vehicle

    src = str(folder / "run.toml")
    run = read_run(folder)
    ctrl = controller(need(run, "controller", str, src), src)
    log_every = need(run, "log_every", int, src)
    every = need(run, "export_every", int, src, default=1)
    if log_every < 1 or every < 1:
        raise ConfigError(src, "log_every and export_every must be >= 1", key="run")
    needed = ["scenario.toml", "vehicle.toml", "nominal.toml"]
    if ctrl.load_gains is not None:
        needed.append("gains.toml")
    missing = [n for n in needed if not (folder / n).is_file()]
    for n in missing:
        report.unchecked(prefix + n, "missing: quadrobust writes it in every run folder and the "
                         "re-run needs it; the run is not re-run")
    if missing:
        return None
    loaded = load_saved(folder, vehicle="vehicle.toml")
    nominal = load_vehicle(str(folder / "nominal.toml"), source=str(folder / "nominal.toml"))
    gains = ctrl.load_gains(str(folder / "gains.toml")) if ctrl.load_gains else None
    result = simulate(loaded, ctrl, gains, plant=loaded.vehicle, nominal=nominal,
                      log_every=log_every)
    said = formats_written(run)
    expect = said if said is not None else (formats or set())
    fresh = result.data[::every]
    seen = 0
    for name, fmt in SERIES.items():
        path = folder / name
        if not path.exists():
            if fmt in expect:
                why = "run.toml says it was written" if said is not None else \
                    "the other run folders of this study hold one"
                report.unchecked(prefix + name, f"missing: {why}")
            continue
        seen += 1
        _series(path, fmt, report, prefix + name, result, fresh)
    if not seen and not expect:
        report.unchecked(prefix + "timeseries.*", "no time series in any format: a run folder "
                         "always holds one")
    if (folder / UNITS_SIDECAR).exists():  # written since 0.7 next to timeseries.csv
        _sidecar(folder / UNITS_SIDECAR, report, prefix + UNITS_SIDECAR, result)
    _metrics(folder / "metrics.json", report, prefix + "metrics.json", result)
    _status(run, report, prefix + "run.toml", result)
    return Rerun(folder, result, loaded, run)


def _series(path: Path, fmt: str, report: Report, what: str, result: Any, fresh: Any) -> None:
    try:
        names, cols, attrs, matrix = read_series(path, fmt)
    except ImportError as exc:
        report.unchecked(what, f"cannot read {fmt} here ({why(exc)})")
        return
    except Exception as exc:  # noqa: BLE001  (any unreadable file is reported, never identical)
        report.unchecked(what, f"unreadable ({why(exc)})")
        return
    tally = Tally()
    compare_series(tally, names, cols, tuple(result.columns), fresh, ordered=fmt == "csv")
    if matrix is not None:  # the .mat file's `data` matrix, columns in the order of `columns`
        compare_matrix(tally, names, matrix, tuple(result.columns), fresh)
    if attrs:  # the run attributes NetCDF and .mat files carry
        for key in ("status", "status_code", "t_stop"):
            if key in attrs:
                tally.value(attrs[key], _fresh_status(result)[key], "attribute ")
    if tally.differs:
        report.differs(what, tally.describe())
    else:
        report.same(what, f"{fresh.shape[0]} rows x {fresh.shape[1]} columns, bit for bit")


def _sidecar(path: Path, report: Report, what: str, result: Any) -> None:
    """timeseries.units.csv: every column of the re-run, in order, with its unit and long name."""
    from quadrobust.io.units import describe
    from quadrobust.io.writers import read_units_sidecar

    try:
        require_regular(path)
        stored = read_units_sidecar(path)
    except Exception as exc:  # noqa: BLE001  (any unreadable file is reported)
        report.unchecked(what, f"unreadable ({why(exc)})")
        return
    tally = Tally()
    tally.value([list(r) for r in stored], [[c, *describe(c)] for c in result.columns])
    if tally.differs:
        report.differs(what, f"the columns, units and long names: {tally.describe()}")
    else:
        report.same(what, f"{len(stored)} columns with their units and long names")


def _fresh_status(result: Any) -> dict[str, Any]:
    return {"status": result.status, "status_code": int(result.status_code),
            "t_stop": float(result.t_stop)}


def _metrics(path: Path, report: Report, what: str, result: Any) -> None:
    if not path.exists():
        report.unchecked(what, "missing: quadrobust writes it in every run folder")
        return
    try:
        stored = read_json(path)
    except Exception as exc:  # noqa: BLE001
        report.unchecked(what, f"unreadable ({why(exc)})")
        return
    tally = Tally()
    tally.value(stored, as_written({"status": result.status, "metrics": result.metrics}))
    if tally.differs:
        report.differs(what, tally.describe())
    else:
        report.same(what, f"status and {len(result.metrics)} metrics")


def _status(run: dict[str, Any], report: Report, what: str, result: Any) -> None:
    fresh = _fresh_status(result)
    bad = []
    for key, value in fresh.items():
        stored = run.get(key)
        if key == "status":
            same = stored == value
        else:
            same = (isinstance(stored, int | float) and not isinstance(stored, bool)
                    and bits_equal(float(stored), float(value)))
        if not same:
            bad.append(f"{key} {stored!r} stored, {value!r} re-run")
    if bad:
        report.differs(what, "; ".join(bad))
    else:
        report.same(what, f"status, status_code, t_stop: {result.status}")

