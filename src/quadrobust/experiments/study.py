"""Running a set of cases (scenario variants) x controllers, and writing tables, figures, report.

Shared by `quadrobust reproduce` and `quadrobust compare`.
"""

from __future__ import annotations

import csv
import json
import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadrobust.analysis.runs import RunRecord, analyse
from quadrobust.control.contract import get_controller
from quadrobust.engine.simulate import simulate
from quadrobust.errors import ConfigError
from quadrobust.io.folder import write_json
from quadrobust.io.names import check_unique, safe_name
from quadrobust.io.run_folder import write_run
from quadrobust.io.tables import write_rows
from quadrobust.model.vehicle import Vehicle
from quadrobust.scenario.config import load_scenario


@dataclass(frozen=True)
class Case:
    """One scenario variant: `scenario` is a built-in name or path; `overrides` are merged into
    the scenario file; `cascade` entries override every cascade controller's gains."""

    variant: str
    scenario: str
    description: str
    reference: str = ""
    overrides: dict[str, Any] = field(default_factory=dict)
    duration: float | None = None
    cascade: dict[str, Any] = field(default_factory=dict)
    gains_dir: str = ""  # a folder with CONTROLLER.toml gains files (e.g. the shipped tuned gains)


def parse_controllers(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError("--controllers", "give at least one controller name")
    for n in names:
        get_controller(n)  # raises with the registered names
    if len(set(names)) != len(names):
        raise ConfigError("--controllers", f"a controller is named twice: {text}")
    check_unique([(n, safe_name(n)) for n in names], "--controllers")
    return names


def parse_gains(items: list[str] | None, controllers: list[str]) -> dict[str, Any]:
    """`NAME=FILE` pairs -> validated gains models (checked before anything runs)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            if len(controllers) == 1:
                item = f"{controllers[0]}={item}"
            else:
                raise ConfigError("--gains", f"expected CONTROLLER=FILE, got '{item}'")
        name, path = item.split("=", 1)
        if name not in controllers:
            raise ConfigError("--gains", f"'{name}' is not among the compared controllers "
                              f"{', '.join(controllers)}")
        ctrl = get_controller(name)
        if ctrl.load_gains is None:
            raise ConfigError("--gains", f"controller '{name}' takes no gains file")
        out[name] = ctrl.load_gains(path)
    return out


def _gains_for(name: str, case: Case, gains: dict[str, Any]) -> Any:
    ctrl = get_controller(name)
    gm = gains.get(name, ctrl.default_gains)
    if case.gains_dir and ctrl.load_gains is not None:
        path = Path(case.gains_dir) / f"{name}.toml"
        if not path.is_file():
            raise ConfigError(str(path), f"no gains file for '{name}' in {case.gains_dir}")
        gm = ctrl.load_gains(str(path))
    if case.cascade and hasattr(gm, "cascade"):
        gm = gm.model_copy(update={"cascade": gm.cascade.model_copy(update=case.cascade)})
    return gm


def run_cases(cases: list[Case], controllers: list[str], gains: dict[str, Any] | None = None,
              plant: Vehicle | None = None, progress: Any = None) -> list[RunRecord]:
    gains = gains or {}
    loaded = {c.variant + "/" + c.scenario: load_scenario(c.scenario, duration=c.duration,
                                                          overrides=c.overrides or None)
              for c in cases}  # validate every case before running any
    check_run_folders([(loaded[c.variant + "/" + c.scenario].name, c.variant, n)
                       for c in cases for n in controllers])
    records = []
    total = len(cases) * len(controllers)
    for case in cases:
        scen = loaded[case.variant + "/" + case.scenario]
        for name in controllers:
            if progress is not None:
                progress(len(records), total, f"{scen.name} [{case.variant}] {name}")
            result = simulate(scen, name, _gains_for(name, case, gains), plant=plant)
            records.append(analyse(result, scen, case.variant))
    if progress is not None:
        progress(total, total, "done")
    return records


def _clean(v: Any) -> Any:
    if isinstance(v, float) and (math.isnan(v) or math.isinf(v)):
        return None if math.isnan(v) else "inf"
    return v


def write_tables(records: list[RunRecord], folder: Path) -> list[Path]:
    rows = [r.summary for r in records]
    write_rows(folder / "metrics.csv", rows)  # controllers without sliding variables: fewer keys
    (folder / "metrics.json").write_text(json.dumps(
        [{k: _clean(v) for k, v in row.items()} for row in rows], indent=1), encoding="utf-8")
    ev_keys = ["variant", "scenario", "controller", "time", "kind", "event", "axis", "ess",
               "settling_time", "overshoot_pct", "rise_time", "peak_deviation", "recovery_time"]
    with open(folder / "events.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(ev_keys)
        for rec in records:
            for ev in rec.event_rows:
                full = {"variant": rec.variant, "scenario": rec.scenario,
                        "controller": rec.controller, **ev}
                w.writerow([full.get(k, "") for k in ev_keys])
    windows = {f"{r.scenario}/{r.variant}/{r.controller}": {
        w: {k: _clean(v) for k, v in m.items()} for w, m in r.windows.items()} for r in records}
    write_json(folder / "windows.json", windows)
    return [folder / "metrics.csv", folder / "metrics.json", folder / "events.csv",
            folder / "windows.json"]


def run_folder_name(scenario: str, variant: str, controller: str) -> str:
    """The folder of one run inside `runs/`, from names that come from files (made safe)."""
    return "__".join(safe_name(n) for n in (scenario, variant, controller))


def check_run_folders(triples: list[tuple[str, str, str]]) -> None:
    """Refuse, before anything runs, two runs that would share a folder."""
    check_unique([("/".join(t), run_folder_name(*t)) for t in triples], "runs")


def write_runs(records: list[RunRecord], folder: Path, formats: tuple[str, ...],
               export_every: int = 1) -> None:
    check_run_folders([(r.scenario, r.variant, r.controller) for r in records])
    for rec in records:
        write_run(rec.result, folder / run_folder_name(rec.scenario, rec.variant, rec.controller),
                  formats, command=shlex.join(["quadrobust", "run", rec.scenario,
                                               "--controller", rec.controller]),
                  export_every=export_every, extra={"variant": rec.variant})
