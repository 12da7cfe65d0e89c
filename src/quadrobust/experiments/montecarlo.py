"""`quadrobust montecarlo` and `quadrobust sweep`: batches of runs with in-kernel metrics."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust import __version__
from quadrobust.analysis.statistics import summarise
from quadrobust.analysis.study_config import Study, check_physical, sample_runs
from quadrobust.control.contract import get_controller
from quadrobust.engine.result import status_text
from quadrobust.engine.simulate import simulate_batch
from quadrobust.io import tomlw
from quadrobust.io.folder import write_json
from quadrobust.io.resumable import ResumableJob
from quadrobust.io.tables import write_rows, write_rows_parquet
from quadrobust.scenario.compile import check_memory, compile_scenario
from quadrobust.scenario.config import LoadedScenario

CHUNK = 256
ROW_BYTES = 8192  # generous size of one run's row of metrics in memory


@dataclass
class BatchPlan:
    """Per-run inputs shared by every controller (common random numbers)."""

    plants: np.ndarray
    x0: np.ndarray
    scales: np.ndarray
    labels: list[dict[str, float]]
    gains: dict[str, list[Any]] | None = None  # per controller, per run (sweeps over gains)


def run_plan(loaded: LoadedScenario, controllers: list[str], plan: BatchPlan, nominal: np.ndarray,
             chunk: int = CHUNK, threads: int | None = None, progress: Any = None,
             job: ResumableJob | None = None) -> list[dict]:
    """Fly every controller over every run of the plan in chunks; one row per run. With a job,
    each finished chunk is saved at once and chunks already saved are read back, not re-run."""
    n = plan.plants.shape[0]
    rows: list[dict] = []
    total = n * len(controllers)
    done = 0
    t0 = time.perf_counter()
    for name in controllers:
        for a in range(0, n, chunk):
            b = min(n, a + chunk)
            key = f"{name}__{a:09d}"
            if job is not None and job.done(key):
                rows.extend(job.load(key))
                done += b - a
                continue
            first = len(rows)
            gains = plan.gains[name][a:b] if plan.gains and name in plan.gains else None
            res = simulate_batch(loaded, name, plants=plan.plants[a:b],
                                 nominals=np.tile(nominal, (b - a, 1)), x0=plan.x0[a:b],
                                 dist_scale=plan.scales[a:b], gains=gains, threads=threads)
            for i in range(b - a):
                st = res.status[i]
                rows.append({"run": a + i, "controller": name, **plan.labels[a + i],
                             "status": "ok" if st[0] == 0 else status_text(int(st[0]), st[2]),
                             "t_stop": float(st[2]), **res.metrics(i)})
            if job is not None:
                job.save(key, rows[first:])
            done += b - a
            if progress is not None:
                rate = done / max(time.perf_counter() - t0, 1e-9)
                progress(done, total, f"{name}: {rate:.0f} runs/s")
    return rows


def _clean(rows: list[dict]) -> list[dict]:
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in rows]


def run_montecarlo(loaded: LoadedScenario | None, controllers: list[str], runs: int, seed: int,
                   study: Study | None, study_source: str, out_dir: Path,
                   overwrite: bool = False, threads: int | None = None, chunk: int = CHUNK,
                   progress: Any = None, command: str = "", gains: dict[str, Any] | None = None,
                   resume: bool = False, parquet: bool = False) -> tuple[list[dict], list[dict]]:
    """The Monte Carlo job. resume=True continues the interrupted job kept next to out_dir
    (everything else is then read from its job.json)."""
    from quadrobust.config import validate
    from quadrobust.scenario.config import load_scenario

    if resume:
        job = ResumableJob(out_dir, None, resume=True, kind="montecarlo")
        spec = job.job
        loaded = load_scenario(str(job.partial / "scenario.toml"))
        controllers, runs, seed, chunk = (spec["controllers"], spec["runs"], spec["seed"],
                                          spec["chunk"])
        study_source, command = spec["study_source"], spec["command"]
        parquet = spec.get("parquet", False)
        study = validate(Study, spec["study"], str(job.partial / "job.json"))
        gains = {c: get_controller(c).gains_model.model_validate(d)
                 for c, d in spec["gains"].items()}
    else:
        for c in controllers:
            get_controller(c)
        assert loaded is not None and study is not None
        check_physical(study, loaded.vehicle, study_source)
        check_memory(runs * (ROW_BYTES * len(controllers) + 8 * 64), "--runs", "runs",
                     f"{runs} runs x {len(controllers)} controllers (per-run rows and plants)")
        spec = {"kind": "montecarlo", "controllers": controllers, "runs": runs, "seed": seed,
                "chunk": chunk, "study": study.model_dump(), "study_source": study_source,
                "command": command, "parquet": parquet,
                "gains": {c: g.model_dump() for c, g in (gains or {}).items()}}
        job = ResumableJob(out_dir, spec, overwrite)
        (job.partial / "scenario.toml").write_text(tomlw.dumps(loaded.resolved()),
                                                   encoding="utf-8")
    comp = compile_scenario(loaded)
    plants, x0s, scales, labels, base = sample_runs(study, loaded.vehicle, comp.x0, runs, seed)
    plan = BatchPlan(plants, x0s, scales, labels,
                     {c: [g] * runs for c, g in gains.items()} if gains else None)
    rows = run_plan(loaded, controllers, plan, base.pack(), chunk, threads, progress, job)
    summary = summarise(rows, controllers, study.failure.max_rmse_pos)
    tmp = job.result_folder()
    write_rows(tmp / "runs.csv", rows)
    if parquet:
        write_rows_parquet(tmp / "runs.parquet", rows)
    write_rows(tmp / "summary.csv", summary)
    write_json(tmp / "summary.json", _clean(summary))
    (tmp / "study.toml").write_text(tomlw.dumps(study.model_dump()), encoding="utf-8")
    (tmp / "scenario.toml").write_text(tomlw.dumps(loaded.resolved()), encoding="utf-8")
    (tmp / "run.toml").write_text(tomlw.dumps({"run": {
        "quadrobust_version": __version__, "command": command, "seed": seed, "runs": runs,
        "controllers": controllers, "scenario": loaded.name, "chunk": chunk,
        "failure": f"diverged, or whole-run 3-D position RMSE > "
                   f"{study.failure.max_rmse_pos} m",
        "nominal": "the scenario's vehicle (the controller keeps its nominal model)",
        "gains": {c: g.model_dump() for c, g in (gains or {}).items()}}}),
        encoding="utf-8")
    from quadrobust.report.montecarlo_report import write_montecarlo_report

    write_montecarlo_report(tmp, loaded, controllers, rows, summary, study, plan, base, seed)
    job.finish(overwrite)
    return rows, summary


MAX_GRID = 100_000


def run_metrics_names() -> list[str]:
    """The whole-run metrics every batch run reports."""
    from quadrobust.engine import layout as E
    from quadrobust.engine.result import metrics_from_accumulators

    return list(metrics_from_accumulators(np.zeros(E.N_ACCUMULATORS), 1.0))


def parse_axis(text: str) -> tuple[str, np.ndarray]:
    """'NAME=START:STOP:N' -> (name, N values from START to STOP inclusive)."""
    from quadrobust.errors import ConfigError

    if "=" not in text or text.count(":") != 2:
        raise ConfigError("--param", f"expected NAME=START:STOP:N, got '{text}'")
    name, spec = text.split("=", 1)
    try:
        a, b, n = spec.split(":")
        start, stop, count = float(a), float(b), int(n)
    except ValueError:
        raise ConfigError("--param", f"expected numbers in NAME=START:STOP:N, got '{text}'") from None
    if count < 1 or not (math.isfinite(start) and math.isfinite(stop)):
        raise ConfigError("--param", f"need N >= 1 and finite bounds, got '{text}'")
    return name.strip(), np.linspace(start, stop, count)


def _apply_gain(gm: Any, path: list[str], value: float, name: str) -> Any:
    from quadrobust.errors import ConfigError
    from quadrobust.model import layout as L

    if not hasattr(gm, "gains"):
        raise ConfigError("--param", f"controller '{name}' has no per-channel gains")
    channels = list(L.CHANNELS) if len(path) == 1 else [path[0]]
    key = path[-1]
    updates = {}
    for ch in channels:
        if ch not in L.CHANNELS:
            raise ConfigError("--param", f"unknown channel '{ch}'; channels: {', '.join(L.CHANNELS)}")
        block = getattr(gm.gains, ch)
        if key not in type(block).model_fields:
            raise ConfigError("--param", f"controller '{name}' has no gain '{key}'; its gains: "
                              f"{', '.join(type(block).model_fields)}")
        updates[ch] = block.model_copy(update={key: value})
    new = gm.model_copy(update={"gains": gm.gains.model_copy(update=updates)})
    return type(gm).model_validate(new.model_dump())  # re-check positivity and constraints


def sweep_plan(loaded: LoadedScenario, controllers: list[str],
               axes: list[tuple[str, np.ndarray]]) -> BatchPlan:
    from quadrobust.analysis.study_config import VEHICLE_PARAMETERS
    from quadrobust.errors import ConfigError
    from quadrobust.model import layout as L
    from quadrobust.model.vehicle import derive

    if not 1 <= len(axes) <= 2:
        raise ConfigError("--param", "give one or two --param axes")
    grid = list(np.array(np.meshgrid(*[v for _, v in axes], indexing="ij")).reshape(len(axes), -1).T)
    if len(grid) > MAX_GRID:
        raise ConfigError("--param", f"{len(grid)} grid points, more than {MAX_GRID}")
    comp = compile_scenario(loaded)
    n = len(grid)
    plants = np.tile(loaded.vehicle.pack(), (n, 1))
    x0 = np.tile(comp.x0, (n, 1))
    scales = np.ones((n, 6))
    labels = [{name: float(pt[k]) for k, (name, _) in enumerate(axes)} for pt in grid]
    gains: dict[str, list[Any]] = {}
    for k, (name, _) in enumerate(axes):
        values = [float(pt[k]) for pt in grid]
        if name in VEHICLE_PARAMETERS:
            if min(values) <= 0 and name in ("mass", "Ixx", "Iyy", "Izz", "thrust_factor",
                                             "drag_factor"):
                raise ConfigError("--param", f"{name} must stay positive, got {min(values)}")
            plants[:, VEHICLE_PARAMETERS[name]] = values
        elif name == "disturbance_scale":
            scales[:] = np.array(values)[:, None]
        elif name.startswith("x0_") and name[3:] in L.STATE_NAMES:
            x0[:, L.STATE_NAMES.index(name[3:])] = values
        elif name.startswith("gains."):
            path = name.split(".")[1:]
            for c in controllers:
                ctrl = get_controller(c)
                base = gains.get(c) or [ctrl.default_gains] * n
                gains[c] = [_apply_gain(g, path, v, c) for g, v in zip(base, values, strict=True)]
        else:
            raise ConfigError("--param", f"unknown parameter '{name}'; use a vehicle parameter "
                              f"({', '.join(VEHICLE_PARAMETERS)}), disturbance_scale, "
                              "x0_<state>, gains.<name> or gains.<channel>.<name>")
    derive(plants)
    return BatchPlan(plants, x0, scales, labels, gains or None)


def run_sweep(loaded: LoadedScenario | None, controllers: list[str],
              axes: list[tuple[str, np.ndarray]], metric: str, out_dir: Path,
              overwrite: bool = False, threads: int | None = None, progress: Any = None,
              command: str = "", resume: bool = False, parquet: bool = False) -> list[dict]:
    from quadrobust.errors import ConfigError
    from quadrobust.report.montecarlo_report import write_sweep_report
    from quadrobust.scenario.config import load_scenario

    known = run_metrics_names()
    if metric not in known:
        raise ConfigError("--metric", f"unknown metric '{metric}'; metrics: {', '.join(known)}")
    if resume:
        job = ResumableJob(out_dir, None, resume=True, kind="sweep")
        spec = job.job
        loaded = load_scenario(str(job.partial / "scenario.toml"))
        controllers, metric, command = spec["controllers"], spec["metric"], spec["command"]
        parquet = spec.get("parquet", False)
        axes = [(n, np.array(v)) for n, v in spec["axes"]]
        plan = sweep_plan(loaded, controllers, axes)
    else:
        assert loaded is not None
        plan = sweep_plan(loaded, controllers, axes)
        spec = {"kind": "sweep", "controllers": controllers, "metric": metric,
                "command": command, "axes": [(n, [float(x) for x in v]) for n, v in axes],
                "parquet": parquet}
        job = ResumableJob(out_dir, spec, overwrite)
        (job.partial / "scenario.toml").write_text(tomlw.dumps(loaded.resolved()),
                                                   encoding="utf-8")
    rows = run_plan(loaded, controllers, plan, loaded.vehicle.pack(), CHUNK, threads, progress,
                    job)
    tmp = job.result_folder()
    write_rows(tmp / "points.csv", rows)
    if parquet:
        write_rows_parquet(tmp / "points.parquet", rows)
    (tmp / "scenario.toml").write_text(tomlw.dumps(loaded.resolved()), encoding="utf-8")
    (tmp / "run.toml").write_text(tomlw.dumps({"run": {
        "quadrobust_version": __version__, "command": command, "controllers": controllers,
        "axes": [f"{n}={v[0]}:{v[-1]}:{v.size}" for n, v in axes], "metric": metric}}),
        encoding="utf-8")
    write_sweep_report(tmp, loaded, controllers, rows, [n for n, _ in axes], metric)
    job.finish(overwrite)
    return rows
