"""`quadrobust reproduce`: both chapter scenarios x the three controllers, default gains."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from quadrobust.engine.simulate import simulate
from quadrobust.io.folder import atomic_folder, write_json
from quadrobust.io.run_folder import write_run

SCENARIOS = ("scenario1", "scenario2")
CONTROLLERS = ("bsc", "smc", "pidsmc")


def run_reproduce(out_dir: Path, overwrite: bool = False, formats: tuple[str, ...] = ("csv",),
                  progress: Any = None, scenarios: tuple[str, ...] = SCENARIOS,
                  controllers: tuple[str, ...] = CONTROLLERS,
                  duration: float | None = None) -> list[tuple[str, str, str, dict[str, float]]]:
    """Run every (scenario, controller) pair, write each run's folder under runs/, and the
    whole-run metrics table as metrics.csv and metrics.json. Returns the table rows."""
    rows: list[tuple[str, str, str, dict[str, float]]] = []
    with atomic_folder(out_dir, overwrite) as tmp:
        runs = tmp / "runs"
        runs.mkdir()
        for scen in scenarios:
            for ctrl in controllers:
                if progress is not None:
                    progress.print(f"running {scen} with {ctrl} ...")
                result = simulate(scen, ctrl, duration=duration)
                write_run(result, runs / f"{scen}_{ctrl}", formats,
                          command=f"quadrobust run {scen} --controller {ctrl}")
                rows.append((scen, ctrl, result.status, result.metrics))
        keys = list(rows[0][3])
        with open(tmp / "metrics.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["scenario", "controller", "status", *keys])
            for scen, ctrl, status, m in rows:
                w.writerow([scen, ctrl, status, *(repr(m[k]) for k in keys)])
        write_json(tmp / "metrics.json", [
            {"scenario": s, "controller": c, "status": st, **m} for s, c, st, m in rows])
    return rows
