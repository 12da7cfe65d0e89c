"""`quadrobust rerun DIR`: re-run a results folder from what it holds and compare every
numeric artefact with the fresh numbers, bit for bit.

Folder kinds: a run (`quadrobust run`), a study (`reproduce`, `compare`: `runs/` and the
tables), a Monte Carlo study and a sweep (a sample of their runs, `--runs`). The verdict is
identical (0), differs (1: some number, text cell or the status differs) or not fully checked
(3: a file could not be read or compared, a file the folder says it wrote is missing, or a file
no re-run knows is there); bad input (a folder of no known kind, a malformed run.toml) raises
QuadrobustError (2). Figures and the rendered reports are not numeric artefacts and are not
compared; configuration files are the re-run's inputs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from quadrobust.errors import ConfigError, QuadrobustError
from quadrobust.experiments.rerun.batch import (
    montecarlo_roles,
    rerun_montecarlo,
    rerun_sweep,
    sample_ids,
    sweep_roles,
)
from quadrobust.experiments.rerun.inventory import check_manifest, check_unknown, describe_skipped
from quadrobust.experiments.rerun.report import DIFFERS, IDENTICAL, NOT_CHECKED, Report
from quadrobust.experiments.rerun.single import read_run, rerun_folder, run_roles
from quadrobust.experiments.rerun.study import rerun_study, study_roles
from quadrobust.io.folder import require_complete
from quadrobust.io.run_folder import versions

__all__ = ["DEFAULT_RUNS", "DIFFERS", "IDENTICAL", "NOT_CHECKED", "Report", "check",
           "folder_kind", "rerun", "sample_ids", "version_note"]

DEFAULT_RUNS = 10  # Monte Carlo runs (sweep grid points) re-run per controller by default

INPUTS_NOTE = {
    "run": "scenario.toml, vehicle.toml, nominal.toml, gains.toml and run.toml (but for its "
           "status, status_code, t_stop): the re-run's inputs",
    "study": "each run's scenario.toml, vehicle.toml, nominal.toml, gains.toml and run.toml "
             "(but for its status, status_code, t_stop): the re-runs' inputs",
    "montecarlo": "run.toml, study.toml, scenario.toml, vehicle.toml, nominal.toml: the "
                  "re-run's inputs",
    "sweep": "run.toml, scenario.toml, vehicle.toml, nominal.toml: the re-run's inputs",
}

KINDS = {"run": run_roles, "study": study_roles, "montecarlo": montecarlo_roles,
         "sweep": sweep_roles}


def version_note(run: dict) -> str:
    """What a difference may come from: the versions the folder was written with, against these
    (the numbers are promised bit-identical for one machine and one set of versions only)."""
    mine = versions()
    changed = [f"{k.removesuffix('_version')} {run[k]} -> {v}" for k, v in mine.items()
               if k in run and str(run[k]) != v]
    unrecorded = [k.removesuffix("_version") for k in mine if k not in run]
    if changed:
        return ("written with other versions than this re-run (" + ", ".join(changed) + "); a "
                "new quadrobust version may move the last bits (CHANGELOG.md says which changes "
                "do)")
    if unrecorded:
        return (f"the folder does not record its {', '.join(unrecorded)} version(s), so a "
                "version change may explain the difference (CHANGELOG.md says which changes of "
                "quadrobust do)")
    return ("written with the same quadrobust, Numba, NumPy and Python versions as this "
            "re-run: the difference is not explained by a version change")


def folder_kind(folder: Path) -> str:
    """run, study, montecarlo or sweep; QuadrobustError for anything else."""
    folder = Path(folder)
    if not (folder / "run.toml").is_file():
        if (folder / "runs").is_dir():
            return "study"
        raise QuadrobustError(f"{folder}: not a results folder rerun knows (no run.toml, no "
                              "runs/ folder); rerun takes a folder written by run, compare, "
                              "reproduce, montecarlo or sweep")
    run = read_run(folder)
    if (folder / "tuned_gains.toml").is_file():
        raise QuadrobustError(f"{folder}: a tuning folder; rerun does not re-run tunings (fly "
                              "its tuned gains with `quadrobust run --gains` and re-run that "
                              "folder)")
    if "axes" in run:
        return "sweep"
    if "runs" in run and "seed" in run and "controllers" in run:
        return "montecarlo"
    if "controller" in run:
        return "run"
    raise ConfigError(str(folder / "run.toml"), "its [run] table is not that of a run, Monte "
                      "Carlo or sweep folder (no controller, seed and runs, or axes)")


def check(folder: Path, runs: int = DEFAULT_RUNS, progress: Any = None) -> Report:
    """Re-run `folder` and compare; `runs`: Monte Carlo runs or sweep grid points re-run per
    controller (every one when >= their number). Refuses incomplete folders."""
    folder = Path(folder)
    if runs < 1:
        raise ConfigError("--runs", f"must be a whole number >= 1, got {runs}")
    if not folder.is_dir():
        raise QuadrobustError(f"{folder}: not a folder")
    require_complete(folder)
    try:
        return _check(folder, runs, progress)
    except OSError as exc:  # a file that cannot be read (permissions, a vanished file)
        raise QuadrobustError(f"{folder}: cannot read ({exc})") from None


def _check(folder: Path, runs: int, progress: Any) -> Report:
    kind = folder_kind(folder)
    report = Report(kind)
    roles = KINDS[kind]
    changed = check_manifest(folder, report, roles)
    if kind == "study" and not (folder / "MANIFEST.json").exists():
        for d in sorted((folder / "runs").iterdir()):
            if d.is_dir():
                check_manifest(d, report, run_roles, f"runs/{d.name}/")
    run: dict[str, Any] = {}
    if kind == "run":
        done = rerun_folder(folder, report)
        if done is not None:
            run = done.run
            report.summary = (f"{folder.name}: {done.result.data.shape[0]} samples; "
                              f"status {done.result.status}")
    elif kind == "study":
        reruns = rerun_study(folder, report, progress)
        ok = [r for r in reruns if r is not None]
        run = ok[0].run if ok else {}
    elif kind == "montecarlo":
        run = rerun_montecarlo(folder, report, runs, changed, progress)
    else:
        run = rerun_sweep(folder, report, runs, changed, progress)
    skipped = check_unknown(folder, report, roles)
    if skipped:
        report.not_compared.append(describe_skipped(skipped))
    report.not_compared.append(INPUTS_NOTE[kind])
    report.version_note = version_note(run)
    return report


def rerun(folder: Path, runs: int = DEFAULT_RUNS) -> tuple[bool, str]:
    """(identical, message): the report of `check` as one text."""
    report = check(folder, runs)
    return report.code == IDENTICAL, "\n".join(report.lines())
