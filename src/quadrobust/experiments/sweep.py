"""`quadrobust sweep`: a grid over one or two parameters (vehicle parameters, the disturbance
scale, an initial state, a gain), flown as one batch plan per controller and written with the
Monte Carlo machinery (experiments/montecarlo.py: run_plan, resumable chunks)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ConfigDict, Field, model_validator

from quadrobust.config import StrictModel
from quadrobust.control.contract import get_controller
from quadrobust.errors import ConfigError
from quadrobust.experiments.montecarlo import (
    CHUNK,
    BatchPlan,
    JobPrecision,
    _unique_controllers,
    _write_nominal,
    check_plan_precision,
    engine_table,
    run_metrics_names,
    run_plan,
)
from quadrobust.experiments.progress import phase
from quadrobust.io import tomlw
from quadrobust.io.resumable import ResumableJob
from quadrobust.io.run_folder import load_saved_scenario, save_scenario, versions
from quadrobust.io.tables import write_rows, write_rows_parquet
from quadrobust.limits import MAX_GRID
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import LoadedScenario


def parse_axis(text: str) -> tuple[str, np.ndarray]:
    """'NAME=START:STOP:N' -> (name, N values from START to STOP inclusive)."""
    if "=" not in text or text.count(":") != 2:
        raise ConfigError("--param", f"expected NAME=START:STOP:N, got '{text}'")
    name, spec = text.split("=", 1)
    try:
        a, b, n = spec.split(":")
        start, stop, count = float(a), float(b), int(n)
    except ValueError:
        raise ConfigError("--param", f"expected numbers in NAME=START:STOP:N, got '{text}'") from None
    if not 1 <= count <= MAX_GRID or not (math.isfinite(start) and math.isfinite(stop)):
        raise ConfigError("--param", f"need 1 <= N <= {MAX_GRID} and finite bounds, got '{text}'")
    return name.strip(), np.linspace(start, stop, count)


def _apply_gain(gm: Any, path: list[str], value: float, name: str) -> Any:
    from quadrobust.config import validate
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
    # re-check positivity and the theory's constraints, with the option's name in the message
    return validate(type(gm), new.model_dump(), f"--param gains.{'.'.join(path)}={value:g}")


def sweep_plan(loaded: LoadedScenario, controllers: list[str],
               axes: list[tuple[str, np.ndarray]]) -> BatchPlan:
    from quadrobust.analysis.study_config import MUST_BE_POSITIVE, VEHICLE_PARAMETERS
    from quadrobust.model import layout as L
    from quadrobust.model.vehicle import derive
    from quadrobust.scenario.config import motor_tau_problem

    if not 1 <= len(axes) <= 2:
        raise ConfigError("--param", "give one or two --param axes")
    if len({name for name, _ in axes}) != len(axes):
        raise ConfigError("--param", f"parameter '{axes[0][0]}' is given twice")
    size = math.prod(v.size for _, v in axes)
    if size > MAX_GRID or size < 1:  # before the grid is built
        raise ConfigError("--param", f"{size} grid points; give 1 to {MAX_GRID}")
    grid = list(np.array(np.meshgrid(*[v for _, v in axes], indexing="ij")).reshape(len(axes), -1).T)
    comp = compile_scenario(loaded)
    n = len(grid)
    plants = np.tile(loaded.vehicle.pack(), (n, 1))
    x0 = np.tile(comp.x0, (n, 1))
    scales = np.ones((n, 6))
    motor_tau = None
    labels = [{name: float(pt[k]) for k, (name, _) in enumerate(axes)} for pt in grid]
    gains: dict[str, list[Any]] = {}
    for k, (name, _) in enumerate(axes):
        values = [float(pt[k]) for pt in grid]
        low = min(values)
        # the same physical limits a study file is held to (study_config.check_physical)
        if name in VEHICLE_PARAMETERS:
            if low <= 0 and name in MUST_BE_POSITIVE:
                raise ConfigError("--param", f"{name} must stay positive, got {low:g}")
            if low < 0:
                raise ConfigError("--param", f"{name} must not be negative, got {low:g}")
            plants[:, VEHICLE_PARAMETERS[name]] = values
        elif name == "motor_time_constant":  # each point's motors, in place of the scenario's
            why = motor_tau_problem(np.unique(values), loaded.config, item=None)
            if why is not None:
                raise ConfigError("--param", f"motor_time_constant = {why}")
            motor_tau = np.array(values)
        elif name == "disturbance_scale":
            if low < 0:
                raise ConfigError("--param", f"disturbance_scale must not be negative, got "
                                  f"{low:g}")
            scales[:] = np.array(values)[:, None]
        elif name.startswith("x0_") and name[3:] in L.STATE_NAMES:
            if name[3:] in ("phi", "theta") and max(abs(v) for v in values) >= math.pi / 2:
                raise ConfigError("--param", f"{name} must stay below pi/2 in magnitude (the "
                                  "Euler-angle singularity)")
            x0[:, L.STATE_NAMES.index(name[3:])] = values
        elif name.startswith("gains."):
            path = name.split(".")[1:]
            for c in controllers:
                ctrl = get_controller(c)
                base = gains.get(c) or [ctrl.default_gains] * n
                gains[c] = [_apply_gain(g, path, v, c) for g, v in zip(base, values, strict=True)]
        else:
            raise ConfigError("--param", f"unknown parameter '{name}'; use a vehicle parameter "
                              f"({', '.join(VEHICLE_PARAMETERS)}), motor_time_constant, "
                              "disturbance_scale, "
                              "x0_<state>, gains.<name> or gains.<channel>.<name>")
    derive(plants)
    return BatchPlan(plants, x0, scales, labels, gains or None, motor_tau=motor_tau)


class SweepJob(StrictModel):
    """job.json of a sweep job (validated before a resume uses it; JSON has no tuples)."""

    model_config = ConfigDict(**{**StrictModel.model_config, "strict": False})

    controllers: list[str] = Field(min_length=1)
    metric: str
    command: str
    axes: list[tuple[str, list[float]]] = Field(min_length=1, max_length=2)
    parquet: bool
    overwrite: bool
    inputs: dict[str, str] = {}
    sealed: str = ""
    precision: JobPrecision = "float64"  # absent in jobs from before

    _unique = model_validator(mode="after")(lambda self: _unique_controllers(self))


def run_sweep(loaded: LoadedScenario | None, controllers: list[str],
              axes: list[tuple[str, np.ndarray]], metric: str, out_dir: Path,
              overwrite: bool = False, threads: int | None = None, progress: Any = None,
              command: str = "", resume: bool = False, parquet: bool = False,
              inputs: tuple[str, ...] = (), executor: Any = None,
              precision: str = "float64") -> list[dict]:
    from quadrobust.report.montecarlo_report import write_sweep_report

    known = run_metrics_names()
    if metric not in known:
        raise ConfigError("--metric", f"unknown metric '{metric}'; metrics: {', '.join(known)}")
    if resume:
        job = ResumableJob(out_dir, None, resume=True, kind="sweep", schema=SweepJob)
    else:
        assert loaded is not None
        plan = sweep_plan(loaded, controllers, axes)
        check_plan_precision(loaded, controllers, plan, precision)
        spec = {"kind": "sweep", "controllers": controllers, "metric": metric,
                "precision": precision,
                "command": command, "axes": [(n, [float(x) for x in v]) for n, v in axes],
                "parquet": parquet}
        job = ResumableJob(out_dir, spec, overwrite, inputs=inputs)
    with job:
        if resume:
            spec = job.job
            loaded = load_saved_scenario(job.partial)
            controllers, metric, command = spec["controllers"], spec["metric"], spec["command"]
            parquet = spec["parquet"]
            precision = spec.get("precision", "float64")  # jobs from before: float64
            axes = [(n, np.array(v)) for n, v in spec["axes"]]
            if metric not in known:
                raise ConfigError(str(job.partial / "job.json"), f"unknown metric '{metric}'",
                                  key="metric")
            plan = sweep_plan(loaded, controllers, axes)
        else:
            save_scenario(job.partial, loaded)
            job.record_inputs(["scenario.toml", "vehicle.toml"])
        assert loaded is not None
        engines: dict[str, str] = {}
        rows = run_plan(loaded, controllers, plan, loaded.vehicle.pack(), CHUNK, threads,
                        progress, job, executor, engines, precision)
        tmp = job.result_folder()
        write_rows(tmp / "points.csv", rows)
        from quadrobust.io.runs_dataset import write_runs_dataset

        write_runs_dataset(tmp / "points.nc", rows, "quadrobust sweep")
        if parquet:
            write_rows_parquet(tmp / "points.parquet", rows)
        save_scenario(tmp, loaded)
        _write_nominal(tmp, loaded.vehicle)
        (tmp / "run.toml").write_text(tomlw.dumps({"run": {
            **versions(), "command": command, "controllers": controllers,
            "axes": [f"{n}={v[0]}:{v[-1]}:{v.size}" for n, v in axes], "metric": metric,
            "precision": precision,
            "nominal": "nominal.toml: the scenario's vehicle (every grid point's controller "
                       "keeps this nominal model)",
            "engine": engine_table(controllers, engines)}}), encoding="utf-8")
        phase(progress, 0, 1, "report: figures, report.html and report.md")
        write_sweep_report(tmp, loaded, controllers, rows, [n for n, _ in axes], metric,
                           precision)
        phase(progress, 1, 1, "report: written")
        job.finish()
    return rows
