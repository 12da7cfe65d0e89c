"""Writing a study's figures: one task per figure, done in worker processes (spawn-safe) or in
this one, with progress per figure. Every figure is built and saved by the same function from
the same data whatever the number of workers, so the files are the same bytes."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from quadrobust.io.names import safe_name
from quadrobust.plots.data import STATE, FigureRun, as_runs

Progress = Callable[[int, int, str], None]

# kind -> the logged columns its figure draws (a worker receives only these)
_REFS = ("x_ref", "y_ref", "z_ref", "psi_ref")
KIND_COLUMNS: dict[str, tuple[str, ...]] = {
    "states": (*STATE, *_REFS, "phi_ref", "theta_ref"),
    "inputs": ("u_m", "u_phi", "u_theta", "u_psi"),
    "chattering": ("u_m", "u_phi", "u_theta", "u_psi"),
    "trajectory3d": ("x", "y", "z", "x_ref", "y_ref", "z_ref"),
    "errors": (*STATE, *_REFS, "phi_ref", "theta_ref"),
    "sliding": tuple(f"s_{q}" for q in STATE),
    "metrics": (),
    "rotors": (*(f"w{i}" for i in range(1, 5)), *(f"w{i}_cmd" for i in range(1, 5))),
}
SCENARIO_KINDS = tuple(KIND_COLUMNS)
KIND_COLUMNS["measured"] = (*STATE, *(f"{q}_meas" for q in STATE))  # one run's, with sensors


@dataclass
class FigureTask:
    kind: str
    stem: Path
    title: str
    runs: list[FigureRun]
    formats: tuple[str, ...] = ("png", "pdf")
    label: str = ""  # what progress names: "scenario1 states"
    rows: list[dict] = field(default_factory=list)


def build(task: FigureTask) -> Any:
    """The Figure of one task."""
    from quadrobust.plots import controls, diagnostics, figures, weather

    builders: dict[str, Callable[[], Any]] = {
        "states": lambda: figures.states(task.runs, task.title),
        "inputs": lambda: controls.inputs(task.runs, task.title),
        "chattering": lambda: controls.chattering(task.runs, task.title),
        "trajectory3d": lambda: figures.trajectory_3d(task.runs, task.title),
        "errors": lambda: figures.tracking_errors(task.runs, task.title),
        "sliding": lambda: diagnostics.sliding_variables(task.runs, task.title),
        "metrics": lambda: diagnostics.metrics_bars(task.rows, task.title),
        "rotors": lambda: controls.rotors(task.runs, task.title),
        "measured": lambda: weather.measured_overlay(task.runs[0], task.title),
    }
    return builders[task.kind]()


def write_one(task: FigureTask) -> list[Path]:
    """Build and save one figure (the function a worker runs)."""
    from quadrobust.plots.saving import save

    return save(build(task), task.stem, task.formats)


def _slim(r: FigureRun, kind: str) -> FigureRun:
    keep = KIND_COLUMNS[kind]
    return replace(r, columns={c: r.columns[c] for c in keep if c in r.columns}, summary={})


def scenario_tasks(runs: list[Any], rows: list[dict], folder: Path, title: str,
                   stem_prefix: str = "", formats: tuple[str, ...] = ("png", "pdf"),
                   kinds: tuple[str, ...] = SCENARIO_KINDS) -> list[FigureTask]:
    """The figures of one scenario's runs: `{prefix}_{kind}` with prefix the scenario's name
    (a name from a file never chooses the path) unless one is given ('scenario1_tuned')."""
    runs = as_runs(runs)
    prefix = safe_name(stem_prefix or runs[0].scenario)
    return [FigureTask(kind, folder / f"{prefix}_{kind}", title, [_slim(r, kind) for r in runs],
                       formats, f"{prefix} {kind}", rows if kind == "metrics" else [])
            for kind in kinds]


def measured_tasks(runs: list[Any], folder: Path, title: str,
                   formats: tuple[str, ...] = ("png", "pdf")) -> list[FigureTask]:
    """The true-against-measured overlay of each run that logs what its sensors gave."""
    tasks = []
    for r in as_runs(runs):
        if r.has("x_meas"):
            stem = f"{safe_name(r.scenario)}_{safe_name(r.controller)}_measured"
            tasks.append(FigureTask("measured", folder / stem, title, [_slim(r, "measured")],
                                    formats, stem.replace("_measured", " measured")))
    return tasks


WORKERS_ENV = "QUADROBUST_FIGURE_WORKERS"
MAX_WORKERS = 256


def workers_setting() -> int | None:
    """QUADROBUST_FIGURE_WORKERS as a number of workers, None when unset or empty; anything
    else is refused (the commands check it before they fly anything)."""
    from quadrobust.errors import ConfigError

    text = os.environ.get(WORKERS_ENV, "").strip()
    if not text:
        return None
    if not (text.isascii() and text.isdigit()) or not 1 <= int(text) <= MAX_WORKERS:
        raise ConfigError(WORKERS_ENV, f"expected a whole number of figure workers from 1 to "
                          f"{MAX_WORKERS} (1: in this process), or unset for one per idle "
                          f"core; got {text[:40]!r}")
    return int(text)


def default_workers(n_tasks: int) -> int:
    """One worker per idle core, at most one per task: the cores less the 1-minute load
    average, this process's own share (the runs before the figures) not counted; a worker
    costs a second or two to start, so on a busy machine the figures are written in this
    process (measured in docs/benchmarks.md), the same files either way.
    QUADROBUST_FIGURE_WORKERS overrides (1: serial, in this process)."""
    n = workers_setting()
    if n is None:
        cores = os.cpu_count() or 1
        try:
            busy = max(0, int(round(os.getloadavg()[0])) - 1)
        except (AttributeError, OSError):  # no load average (Windows)
            busy = 0
        n = max(1, cores - busy)
    return max(1, min(n, n_tasks))


def write_tasks(tasks: list[FigureTask], workers: int | None = None,
                progress: Progress | None = None) -> list[Path]:
    """Every task's files, in task order (write_each, flattened)."""
    return [p for paths in write_each(tasks, workers, progress) for p in paths]


def write_each(tasks: list[FigureTask], workers: int | None = None,
               progress: Progress | None = None) -> list[list[Path]]:
    """The files of each task, in task order; progress(done, total, 'figures: <label>') after
    each figure. workers 1 writes in this process; more use a spawn process pool."""
    total = len(tasks)
    n = default_workers(total) if workers is None else max(1, min(workers, total or 1))
    out: list[list[Path]] = [[] for _ in tasks]
    if progress and total:
        progress(0, total, f"figures: {tasks[0].label}")
    if n <= 1 or total <= 1:
        for k, task in enumerate(tasks):
            out[k] = write_one(task)
            if progress:
                progress(k + 1, total, f"figures: {task.label}")
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool

        ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
        done = 0
        try:
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
                futures = {pool.submit(write_one, task): k for k, task in enumerate(tasks)}
                for fut in as_completed(futures):
                    k = futures[fut]
                    out[k] = fut.result()
                    done += 1
                    if progress:
                        progress(done, total, f"figures: {tasks[k].label}")
        except BrokenProcessPool:
            # a worker could not start (a script without `if __name__ == "__main__":` that
            # spawn re-imports, or no memory): the rest in this process, the same files
            for k, task in enumerate(tasks):
                if not out[k]:
                    out[k] = write_one(task)
                    done += 1
                    if progress:
                        progress(done, total, f"figures: {task.label}")
    return out


def scenario_figures(runs: list[Any], rows: list[dict], folder: Path, title: str,
                     stem_prefix: str = "", formats: tuple[str, ...] = ("png", "pdf"),
                     workers: int | None = 1, progress: Progress | None = None) -> list[Path]:
    """Every figure of one scenario's runs (serial by default: a study gathers the tasks of
    all its scenarios and writes them together with write_tasks)."""
    tasks = scenario_tasks(runs, rows, folder, title, stem_prefix, formats)
    return write_tasks(tasks, workers, progress)
