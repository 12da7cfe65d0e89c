"""Re-running a `reproduce` or `compare` folder: every run of `runs/`, then the top-level
tables (metrics.csv, metrics.json, events.csv, windows.json) re-created from the fresh runs."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from quadrobust.experiments.rerun.compare import compare_table_files, read_table
from quadrobust.experiments.rerun.dataset import compare_dataset
from quadrobust.experiments.rerun.report import Report
from quadrobust.experiments.rerun.single import SERIES, Rerun, rerun_folder, run_roles
from quadrobust.experiments.study import run_folder_name
from quadrobust.io.names import safe_name as safe_part

TABLES = ("metrics.csv", "metrics.json", "events.csv", "windows.json")
DATASET = "results.nc"  # the study's runs as one NetCDF4 dataset (written since 0.7)


def study_roles(rel: str) -> str | None:
    if rel in TABLES or rel == DATASET:
        return "compared"
    parts = rel.split("/")
    if len(parts) == 3 and parts[0] == "runs":
        return run_roles(parts[2])
    return None


def variant_of(rerun: Rerun) -> str:
    """run.toml's `variant`; for folders written before it was recorded, the middle of the
    folder name `{scenario}__{variant}__{controller}`."""
    v = rerun.run.get("variant")
    if isinstance(v, str):
        return v
    return variant_from_name(rerun.folder.name, rerun.loaded.name, rerun.result.controller)


def variant_from_name(name: str, scenario: str, controller: str) -> str:
    for s, c in ((scenario, controller), (safe_part(scenario), safe_part(controller))):
        head, tail = f"{s}__", f"__{c}"
        if name.startswith(head) and name.endswith(tail) and len(name) > len(head) + len(tail):
            return name[len(head):len(name) - len(tail)]
    parts = name.split("__")
    return parts[1] if len(parts) == 3 else "baseline"


def rerun_study(folder: Path, report: Report, progress: Any = None) -> list[Rerun | None]:
    runs_dir = folder / "runs"
    dirs = sorted(d for d in runs_dir.iterdir() if d.is_dir() and not d.is_symlink())
    if not dirs:
        report.unchecked("runs/", "no run folders in it")
    # the formats every run folder of one study was written in
    held = {fmt for d in dirs for name, fmt in SERIES.items() if (d / name).exists()}
    done: list[Rerun | None] = []
    for k, d in enumerate(dirs):
        if progress is not None:
            progress(k, len(dirs), f"re-running {d.name}")
        prefix = f"runs/{d.name}/"
        if not (d / "COMPLETE").is_file() or not (d / "run.toml").is_file():
            report.unchecked(prefix, "not a complete run folder (no COMPLETE marker or no "
                             "run.toml): not re-run")
            done.append(None)
            continue
        done.append(rerun_folder(d, report, prefix, held))
    if progress is not None:
        progress(len(dirs), len(dirs), "re-creating the tables")
    made = _tables(folder, report, done)
    if (folder / DATASET).exists():
        compare_dataset(folder / DATASET, report, done)
    ok = sum(r is not None for r in done)
    report.summary = (f"{ok} of {len(done)} run folders re-run; the tables "
                      + ("re-created from them" if made else "not re-created"))
    return done


def _tables(folder: Path, report: Report, done: list[Rerun | None]) -> bool:
    from quadrobust.analysis.runs import analyse
    from quadrobust.experiments.study import write_tables

    present = []
    for name in TABLES:
        if (folder / name).is_file():
            present.append(name)
        else:
            report.unchecked(name, "missing: every reproduce and compare folder holds it")
    failed = sum(r is None for r in done)
    if failed:
        for name in present:
            report.unchecked(name, f"not re-created: {failed} run(s) could not be re-run")
        return False
    if not present:
        return False
    records = [analyse(r.result, r.loaded, variant_of(r)) for r in done if r is not None]
    order: list[tuple[str, str, str]] = []
    try:  # the stored row order (the order of the cases and controllers of the study)
        header, rows = read_table(folder / "metrics.csv")
        cols = [header.index(c) for c in ("variant", "scenario", "controller")]
        order = [tuple(r[i] for i in cols) for r in rows if len(r) == len(header)]
    except (OSError, ValueError, IndexError):
        pass  # metrics.csv is reported unreadable below; the runs' folder order is used
    have = {(r.variant, r.scenario, r.controller) for r in records}
    lost = [key for key in order if key not in have]
    for variant, scenario, ctrl in lost:
        folder_name = run_folder_name(scenario, variant, ctrl)
        report.unchecked(f"runs/{folder_name}/", "missing: metrics.csv has "
                         "a row for this run, but no run folder holds it")
    if lost:
        for name in present:
            report.unchecked(name, f"not re-created: {len(lost)} run(s) of the study are "
                             "missing")
        return False

    def rank(rec: Any) -> int:
        key = (rec.variant, rec.scenario, rec.controller)
        return order.index(key) if key in order else len(order)

    records.sort(key=rank)
    with tempfile.TemporaryDirectory(prefix="quadrobust-rerun-") as tmp:
        fresh = Path(tmp)
        write_tables(records, fresh)
        compare_table_files(report, folder, fresh, present,
                            f"re-created from the {len(records)} re-runs")
    return True
