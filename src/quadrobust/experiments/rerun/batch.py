"""Re-running Monte Carlo and sweep folders: a sample of the runs (grid points), spread over
the run ids, with exactly the inputs of the study, compared row by row; the Monte Carlo
summary re-computed from the stored runs; Parquet tables compared with the CSV."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.config import validate
from quadrobust.errors import ConfigError
from quadrobust.experiments.rerun.compare import (
    Table,
    Tally,
    clean_nan,
    compare_table_files,
    compare_tables,
    parquet_table,
    read_table,
    typed_rows,
    why,
)
from quadrobust.experiments.rerun.report import Report
from quadrobust.experiments.rerun.single import controller, load_saved, need, read_run

INPUTS = ("run.toml", "scenario.toml", "vehicle.toml", "nominal.toml")
MC_FILES = {"runs.csv": "compared", "runs.parquet": "compared", "runs.nc": "compared",
            "summary.csv": "compared",
            "summary.json": "compared", "study.toml": "input",
            **dict.fromkeys(INPUTS, "input")}
SWEEP_FILES = {"points.csv": "compared", "points.parquet": "compared", "points.nc": "compared",
               **dict.fromkeys(INPUTS, "input")}


def montecarlo_roles(rel: str) -> str | None:
    return MC_FILES.get(rel)


def sweep_roles(rel: str) -> str | None:
    return SWEEP_FILES.get(rel)


def sample_ids(n: int, wanted: int) -> list[int]:
    """`wanted` run ids spread evenly over 0..n-1, the first and last always among them;
    every id when wanted >= n."""
    if wanted >= n:
        return list(range(n))
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, max(wanted, 2))})


def _inputs(folder: Path, report: Report, needed: tuple[str, ...]) -> bool:
    missing = [n for n in needed if not (folder / n).is_file()]
    for n in missing:
        report.unchecked(n, "missing: the folder's kind always holds it and the re-run needs "
                         "it; nothing is re-run")
    return not missing


def _scenario(folder: Path) -> tuple[Any, np.ndarray | None]:
    """The scenario with its saved plant vehicle (vehicle.toml, when the folder has one) and
    the saved nominal (nominal.toml, when it has one) packed."""
    from quadrobust.model.vehicle import load_vehicle

    has_vehicle = (folder / "vehicle.toml").is_file()
    loaded = load_saved(folder, vehicle="vehicle.toml" if has_vehicle else None)
    nominal = None
    if (folder / "nominal.toml").is_file():
        path = str(folder / "nominal.toml")
        nominal = load_vehicle(path, source=path).pack()
    return loaded, nominal


def _controllers(run: dict[str, Any], src: str) -> list[str]:
    names = need(run, "controllers", list, src)
    if not names or not all(isinstance(n, str) for n in names):
        raise ConfigError(src, "expected a list of controller names", key="run.controllers")
    for n in names:
        controller(n, src)
    return names


def _subplan(plan: Any, ids: list[int]) -> Any:
    return plan.subset(ids)


def _precision(run: dict[str, Any], src: str) -> str:
    """run.toml's precision: the arithmetic the study's runs flew in (float64 where a folder
    from before does not say), flown again in the same."""
    from quadrobust.limits import PRECISIONS

    precision = run.get("precision", "float64")
    if precision not in PRECISIONS:
        raise ConfigError(src, f"expected one of {', '.join(PRECISIONS)}, got {precision!r}",
                          key="run.precision")
    return precision


def _fly(loaded: Any, controllers: list[str], plan: Any, nominal: np.ndarray,
         ids: list[int], progress: Any, precision: str = "float64") -> Table:
    """The rows `run_plan` writes for the runs `ids`, as the CSV writer writes them."""
    from quadrobust.experiments.montecarlo import run_plan
    from quadrobust.io.tables import write_rows

    if progress is not None:
        progress(0, 1, f"re-running {len(ids)} x {len(controllers)} runs")
    rows = run_plan(loaded, controllers, _subplan(plan, ids), nominal, precision=precision)
    for r in rows:
        r["run"] = ids[r["run"]]
    with tempfile.TemporaryDirectory(prefix="quadrobust-rerun-") as tmp:
        write_rows(Path(tmp) / "rows.csv", rows)
        return read_table(Path(tmp) / "rows.csv")


def _rows(folder: Path, report: Report, name: str, fresh: Table, n: int,
          controllers: list[str], ids: list[int], changed: set[str],
          unit: str = "runs") -> Table | None:
    """Compare the re-run rows with the stored table; return the stored table."""
    path = folder / name
    if not path.is_file():
        report.unchecked(name, "missing: the folder's kind always holds it")
        return None
    try:
        stored = read_table(path)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        report.unchecked(name, f"unreadable ({why(exc)})")
        return None
    tally = Tally()
    compare_tables(tally, stored, fresh, key=("run", "controller"), label="run")
    header, rows = stored
    if "run" in header and "controller" in header:
        i, j = header.index("run"), header.index("controller")
        keys = [(r[i], r[j]) for r in rows if len(r) == len(header)]
        want = [(str(k), c) for c in controllers for k in range(n)]
        if sorted(keys) != sorted(want):
            tally.structure.append(f"{len(keys)} rows stored, {len(want)} expected "
                                   f"({n} {unit} x {len(controllers)} controllers)")
    sample = f"all {n} {unit}" if len(ids) == n else f"{len(ids)} of {n} {unit} ({_ids(ids)})"
    sample += f" x {len(controllers)} controller(s) re-run"
    if tally.differs:
        report.differs(name, f"{sample}: {tally.describe()}")
    else:
        report.same(name, f"{sample}: {tally.compared} cells, bit for bit")
        if name in changed and len(ids) < n:
            report.unchecked(name, f"changed since it was written (MANIFEST.json) and only "
                             f"{len(ids)} of {n} {unit} were re-run: re-run all with "
                             f"--runs {n}")
    return stored


def _ids(ids: list[int]) -> str:
    return "ids " + ", ".join(map(str, ids)) if len(ids) <= 12 else \
        f"ids {ids[0]}, {ids[1]}, ... {ids[-1]}"


def _against_csv(report: Report, name: str, csv_name: str, stored_csv: Table,
                 table: Table) -> None:
    """Another file of the same table (Parquet, NetCDF) compared with the CSV, cell by cell."""
    tally = Tally()
    compare_tables(tally, stored_csv, table)
    if tally.differs:
        report.differs(name, f"against {csv_name}, every row: {tally.describe()}")
    else:
        report.same(name, f"the same as {csv_name}, every row: {tally.compared} cells")


def _parquet(folder: Path, report: Report, name: str, stored_csv: Table | None) -> None:
    path = folder / name
    if not path.exists():
        return
    csv_name = name.replace(".parquet", ".csv")
    try:
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        report.unchecked(name, "pyarrow is not installed: pip install 'quadrobust[parquet]'")
        return
    if stored_csv is None:
        report.unchecked(name, f"not compared: {csv_name} could not be read")
        return
    try:
        table = parquet_table(path)
    except Exception as exc:  # noqa: BLE001  (any unreadable file is reported)
        report.unchecked(name, f"unreadable ({why(exc)})")
        return
    _against_csv(report, name, csv_name, stored_csv, table)


def _runs_dataset(folder: Path, report: Report, name: str, stored_csv: Table | None) -> None:
    """runs.nc / points.nc (written since 0.8.0) against the stored CSV table, every row, cell
    by cell."""
    path = folder / name
    csv_name = name.replace(".nc", ".csv")
    if not path.exists():
        return
    if stored_csv is None:
        report.unchecked(name, f"not compared: {csv_name} could not be read")
        return
    try:
        import xarray as xr

        from quadrobust.experiments.rerun.compare import format_cell, require_regular
        from quadrobust.io.runs_dataset import dataset_rows

        require_regular(path)
        with xr.open_dataset(path, decode_times=False, decode_timedelta=False) as ds:
            order, rows = dataset_rows(ds.load())
        table = (order, [[format_cell(r.get(k)) for k in order] for r in rows])
    except Exception as exc:  # noqa: BLE001  (any unreadable file is reported)
        report.unchecked(name, f"unreadable ({why(exc)})")
        return
    _against_csv(report, name, csv_name, stored_csv, table)


def rerun_montecarlo(folder: Path, report: Report, wanted: int, changed: set[str],
                     progress: Any = None) -> dict[str, Any]:
    from quadrobust.analysis.statistics import summarise
    from quadrobust.analysis.study_config import load_study
    from quadrobust.control.contract import get_controller
    from quadrobust.experiments.montecarlo import study_plan
    from quadrobust.io.folder import write_json
    from quadrobust.io.tables import write_rows

    src = str(folder / "run.toml")
    run = read_run(folder)
    seed = need(run, "seed", int, src)
    n = need(run, "runs", int, src)
    from quadrobust.limits import MAX_RUNS, MAX_SEED

    for key, value, high in (("seed", seed, MAX_SEED), ("runs", n, MAX_RUNS)):
        if not (0 if key == "seed" else 1) <= value <= high:
            raise ConfigError(src, f"out of range ({value}); quadrobust writes values up to "
                              f"{high}", key=f"run.{key}")
    if n < 1:
        raise ConfigError(src, f"expected a number of runs >= 1, got {n}", key="run.runs")
    controllers = _controllers(run, src)
    gains_raw = run.get("gains", {})
    if not isinstance(gains_raw, dict):
        raise ConfigError(src, "expected a table of gains per controller", key="run.gains")
    gains = {c: validate(get_controller(c).gains_model, d, src) for c, d in gains_raw.items()}
    if not _inputs(folder, report, ("scenario.toml", "study.toml")):
        return run
    study = load_study(str(folder / "study.toml"))
    loaded, nominal = _scenario(folder)
    plan, base = study_plan(study, loaded, n, seed, gains, str(folder / "study.toml"))
    ids = sample_ids(n, wanted)
    fresh = _fly(loaded, controllers, plan, base.pack() if nominal is None else nominal, ids,
                 progress, _precision(run, src))
    stored = _rows(folder, report, "runs.csv", fresh, n, controllers, ids, changed)
    _parquet(folder, report, "runs.parquet", stored)
    _runs_dataset(folder, report, "runs.nc", stored)
    report.summary = (f"{len(ids)} of {n} runs x {len(controllers)} controller(s) re-run"
                      if len(ids) < n else f"all {n} runs x {len(controllers)} controller(s) "
                      "re-run")
    # the summary, re-computed from the stored runs (a tampered summary is caught)
    present = [m for m in ("summary.csv", "summary.json") if (folder / m).is_file()]
    for m in ("summary.csv", "summary.json"):
        if m not in present:
            report.unchecked(m, "missing: every Monte Carlo folder holds it")
    if not present:
        return run
    if stored is None:
        for m in present:
            report.unchecked(m, "not re-computed: runs.csv could not be read")
        return run
    try:
        summary = summarise(typed_rows(stored), controllers, study.failure.max_rmse_pos,
                            seed=seed, confidence=study.statistics.confidence)
    except (KeyError, TypeError, ValueError) as exc:
        for m in present:
            report.unchecked(m, f"not re-computed: runs.csv lacks what the summary needs "
                             f"({why(exc)})")
        return run
    summary = _as_written_by(run, summary, report)
    with tempfile.TemporaryDirectory(prefix="quadrobust-rerun-") as tmp:
        t = Path(tmp)
        write_rows(t / "summary.csv", summary)
        write_json(t / "summary.json", clean_nan(summary))
        compare_table_files(report, folder, t, present, "re-computed from the stored runs.csv")
    return run


# the summary columns before 0.8.0, in their order; 0.8.0 added the counts of excluded values,
# the intervals and the divergence rate. An older folder's columns are compared as they are.
LAYOUT_0_7 = ("controller", "metric", "n", "mean", "std", "median", "p95", "cvar10", "runs",
              "completed", "diverged", "failed", "failure_rate")
ADDED_IN_0_8 = ("excluded", "mean_low", "mean_high", "p95_low", "p95_high", "cvar10_low",
                "cvar10_high", "failure_rate_low", "failure_rate_high", "divergence_rate",
                "divergence_rate_low", "divergence_rate_high", "confidence")


def _as_written_by(run: dict[str, Any], summary: list[dict], report: Report) -> list[dict]:
    """The re-computed summary in the layout of the version that wrote the folder."""
    version = str(run.get("quadrobust_version", ""))
    try:
        older = tuple(int(p) for p in version.split(".")[:2]) < (0, 8)
    except ValueError:
        return summary
    if not older:
        return summary
    report.note("summary.csv, summary.json", f"written by quadrobust {version}, before the "
                f"columns {', '.join(ADDED_IN_0_8)} (0.8.0): the columns it holds are compared")
    return [{k: row[k] for k in LAYOUT_0_7 if k in row} for row in summary]


def rerun_sweep(folder: Path, report: Report, wanted: int, changed: set[str],
                progress: Any = None) -> dict[str, Any]:
    from quadrobust.experiments.sweep import parse_axis, sweep_plan

    src = str(folder / "run.toml")
    run = read_run(folder)
    controllers = _controllers(run, src)
    texts = need(run, "axes", list, src)
    try:
        axes = [parse_axis(a) for a in texts if isinstance(a, str)]
        if len(axes) != len(texts):
            raise ConfigError(src, "expected NAME=START:STOP:N strings")
    except ConfigError as exc:
        raise ConfigError(src, exc.detail, key="run.axes") from None
    if not _inputs(folder, report, ("scenario.toml",)):
        return run
    loaded, nominal = _scenario(folder)
    try:
        plan = sweep_plan(loaded, controllers, axes)
    except ConfigError as exc:
        raise ConfigError(src, exc.detail, key="run.axes") from None
    n = plan.plants.shape[0]
    ids = sample_ids(n, wanted)
    fresh = _fly(loaded, controllers, plan,
                 loaded.vehicle.pack() if nominal is None else nominal, ids, progress,
                 _precision(run, src))
    stored = _rows(folder, report, "points.csv", fresh, n, controllers, ids, changed,
                   "grid points")
    _parquet(folder, report, "points.parquet", stored)
    _runs_dataset(folder, report, "points.nc", stored)
    report.summary = (f"{len(ids)} of {n} grid points x {len(controllers)} controller(s) "
                      "re-run" if len(ids) < n else
                      f"all {n} grid points x {len(controllers)} controller(s) re-run")
    return run
