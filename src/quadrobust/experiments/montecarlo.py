"""`quadrobust montecarlo` and `quadrobust sweep`: batches of runs with in-kernel metrics."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from quadrobust.analysis.intervals import method_note
from quadrobust.analysis.statistics import summarise
from quadrobust.analysis.study_config import Study, check_physical, sample_runs
from quadrobust.config import StrictModel
from quadrobust.control.contract import get_controller
from quadrobust.engine.result import status_text
from quadrobust.errors import ConfigError
from quadrobust.experiments.progress import phase
from quadrobust.io import tomlw
from quadrobust.io.folder import write_json
from quadrobust.io.names import safe_name
from quadrobust.io.resumable import ResumableJob
from quadrobust.io.run_folder import load_saved_scenario, save_scenario, versions
from quadrobust.io.tables import write_rows, write_rows_parquet
from quadrobust.limits import MAX_CHUNK, MAX_RUNS, MAX_SEED, PRECISIONS
from quadrobust.scenario.compile import check_memory, compile_scenario
from quadrobust.scenario.config import LoadedScenario

JobPrecision = Literal[PRECISIONS]  # a job file's precision: one of limits.PRECISIONS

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
    weather: np.ndarray | None = None  # (n, N_WEATHER) per run; None: the scenario's
    sensors: np.ndarray | None = None  # (n, SENSORS.size) per run; None: the scenario's
    motor_tau: np.ndarray | None = None  # (n,) motor time constants, s; None: the scenario's

    def subset(self, ids: list[int]) -> BatchPlan:
        """The plan of runs `ids` (each keeps its own streams)."""
        gains = {c: [g[i] for i in ids] for c, g in self.gains.items()} if self.gains else None
        return BatchPlan(self.plants[ids], self.x0[ids], self.scales[ids],
                         [self.labels[i] for i in ids], gains, **self.streams(ids))

    def streams(self, index: Any = slice(None)) -> dict[str, np.ndarray | None]:
        """The per-run inputs beyond plants, x0, scales and gains, of the runs at `index`, as
        simulate_batch's keywords (each run's own wind and sensor streams, its motors; None:
        the scenario's): every place that flies a plan's runs takes them from here, so that a
        run flown again (a chunk, a report's worst run) is the run the study flew."""
        return {name: None if v is None else v[index] for name, v in
                (("weather", self.weather), ("sensors", self.sensors),
                 ("motor_tau", self.motor_tau))}


def study_plan(study: Study, loaded: LoadedScenario, runs: int, seed: int,
               gains: dict[str, Any] | None, source: str = "study"
               ) -> tuple[BatchPlan, Any]:
    """The plan of a Monte Carlo study: sampled plants, initial states and disturbance scales,
    and each run's own wind and sensor streams (analysis/study_weather.py); and the base
    vehicle. The same for a first run, a resumed one and `rerun`."""
    from quadrobust.analysis.study_weather import check_weather, study_weather

    comp = compile_scenario(loaded)
    check_weather(study, comp, source)
    plants, x0s, scales, labels, base = sample_runs(study, loaded.vehicle, comp.x0, runs, seed)
    weather, sensors = study_weather(study, comp, labels, seed)
    plan = BatchPlan(plants, x0s, scales, labels,
                     {c: [g] * runs for c, g in gains.items()} if gains else None,
                     weather, sensors, _motor_taus(study, loaded, labels, source))
    return plan, base


def _motor_taus(study: Study, loaded: LoadedScenario, labels: list[dict[str, float]],
                source: str) -> np.ndarray | None:
    """Each run's drawn motor time constant, where the study draws one."""
    if study.actuators.motor_time_constant is None:
        return None
    check_motor_range(study, loaded, source)
    return np.array([s["motor_time_constant"] for s in labels])


def check_motor_range(study: Study, loaded: LoadedScenario, source: str) -> None:
    """Both ends of a study's motor time constant range held to the scenario's bounds (a range
    from 0 to above 0 would draw constants shorter than the RK sub-step)."""
    from quadrobust.scenario.config import motor_tau_problem

    r = study.actuators.motor_time_constant
    if r is None:
        return
    why = motor_tau_problem(np.array([r.min, r.max]), loaded.config, item=None)
    if why is None and r.min == 0.0 < r.max:
        h = loaded.config.simulation.control_period / loaded.config.simulation.substeps
        why = (f"a range from 0 s draws time constants shorter than the RK sub-step {h:g} s "
               f"of scenario '{loaded.name}'; start it at {h:g} s or above (min = max = 0: "
               "rotors without dynamics)")
    if why is not None:
        raise ConfigError(source, why, key="actuators.motor_time_constant")


def _status_ok(status: object) -> bool:
    """'ok' or a divergence status as status_text writes it (text, then ' at t = ... s')."""
    from quadrobust.engine import layout as E

    if status == "ok":
        return True
    if not isinstance(status, str) or len(status) > 200 or not status.isprintable():
        return False
    return any(status.startswith(text + " at t = ") for text in E.STATUS_TEXT.values())


def _chunk_check(name: str, a: int, b: int, plan: BatchPlan, metrics: list[str]):
    """A saved chunk must be the rows this job would write: runs a..b-1 of `name`, the same
    columns and sampled values as the plan, numbers where numbers belong."""
    def check(rows: object) -> None:
        if not isinstance(rows, list) or len(rows) != b - a:
            raise ValueError(f"expected a list of {b - a} run rows")
        for i, r in enumerate(rows):
            labels = plan.labels[a + i]
            want = {"run", "controller", "status", "t_stop", *labels, *metrics}
            if not isinstance(r, dict) or set(r) != want:
                raise ValueError(f"row {i} does not have the columns of a run row")
            if r["run"] != a + i or r["controller"] != name:
                raise ValueError(f"row {i} is not run {a + i} of controller '{name}'")
            if type(r["run"]) is not int or any(type(r[k]) is not float or r[k] != v
                                                 for k, v in labels.items()):
                raise ValueError(f"row {i}: its run id or sampled values differ from the job's")
            if not _status_ok(r["status"]):
                raise ValueError(f"row {i}: 'status' is not a status quadrobust writes")
            for k in ("t_stop", *metrics):
                if type(r[k]) is not float:  # JSON floats read back as float, NaN included
                    raise ValueError(f"row {i}: '{k}' is not a floating-point number")
    return check


def run_plan(loaded: LoadedScenario, controllers: list[str], plan: BatchPlan, nominal: np.ndarray,
             chunk: int = CHUNK, threads: int | None = None, progress: Any = None,
             job: ResumableJob | None = None, executor: Any = None,
             engines: dict[str, str] | None = None, precision: str = "float64") -> list[dict]:
    """Fly every controller over every run of the plan in chunks; one row per run, in the
    order controllers x runs whatever order the chunks finish in. With a job, each finished
    chunk is saved as it arrives and chunks already saved are read back (validated), not
    re-run. `executor` (cluster/executor.py) is where the chunks fly: this process by
    default, with `threads` Numba threads. `engines` receives, per controller, which batch
    kernel flew its chunks (engine/lanes.py: the lanes, or per-vehicle and why). precision:
    the lane batch's arithmetic (engine/precision.py; float32_plan_refusal checks a plan)."""
    from quadrobust.cluster.executor import InProcess
    from quadrobust.engine.simulate import prepare_batch

    ex = executor if executor is not None else InProcess(threads)
    n = plan.plants.shape[0]
    total = n * len(controllers)
    metrics = run_metrics_names()
    comp = compile_scenario(loaded)
    chunks: dict[str, list[dict]] = {}
    spans: dict[str, tuple[str, int, int]] = {}
    for name in controllers:
        for a in range(0, n, chunk):
            b = min(n, a + chunk)
            key = f"{safe_name(name)}__{a:09d}"  # a plugin's name never chooses the path
            spans[key] = (name, a, b)
            if job is not None and job.done(key):
                chunks[key] = job.load(key, _chunk_check(name, a, b, plan, metrics))
    done = [sum(b - a for key, (_, a, b) in spans.items() if key in chunks)]
    t0 = time.perf_counter()
    count = [0]

    def tasks():
        for key, (name, a, b) in spans.items():
            if key in chunks:
                continue
            gains = plan.gains[name][a:b] if plan.gains and name in plan.gains else None
            yield key, *prepare_batch(
                loaded, name, plants=plan.plants[a:b], nominals=np.tile(nominal, (b - a, 1)),
                x0=plan.x0[a:b], dist_scale=plan.scales[a:b], gains=gains, comp=comp,
                precision=precision, **plan.streams(slice(a, b)))

    def finished(key: str, res: Any) -> None:
        name, a, b = spans[key]
        if engines is not None and res.engine:
            seen = engines.get(name)
            engines[name] = res.engine if seen in (None, res.engine) else f"{seen}; {res.engine}"
        rows = []
        for i in range(b - a):
            st = res.status[i]
            rows.append({"run": a + i, "controller": name, **plan.labels[a + i],
                         "status": "ok" if st[0] == 0 else status_text(int(st[0]), st[2]),
                         "t_stop": float(st[2]), **res.metrics(i)})
        if job is not None:
            job.save(key, rows)
        chunks[key] = rows
        done[0] += b - a
        count[0] += b - a
        if progress is not None:
            rate = count[0] / max(time.perf_counter() - t0, 1e-9)
            left = len(spans) - len(chunks)
            progress(done[0], total, f"runs: {name}: {rate:.0f} runs/s, {left} chunks left"
                     + ("" if ex.where == "this process" else f" on {ex.where}"))

    ex.stream(tasks(), finished)
    return [row for key in spans for row in chunks[key]]


def _clean(rows: list[dict]) -> list[dict]:
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in rows]


def plugin_digests(paths: tuple[str, ...]) -> list[str]:
    """SHA-256 of the plugin files a job flies (sorted): a resume must load the same code."""
    from quadrobust.io.folder import sha256

    return sorted(sha256(Path(p)) for p in paths)


def check_plugins(recorded: list[str], given: tuple[str, ...], where: str) -> None:
    for p in given:
        if not Path(p).is_file():
            raise ConfigError("--plugin", f"{p}: expected an existing Python file (.py)")
    if plugin_digests(given) != sorted(str(r) for r in recorded):
        raise ConfigError("--plugin", f"the plugin files given ({len(given)}) are not the ones "
                          f"the job was started with ({len(recorded)}, recorded by SHA-256 in "
                          f"{where}); a resumed job must fly the same controller code: give "
                          "the same --plugin files, unchanged")


def _unique_controllers(job: Any) -> Any:
    if len(set(job.controllers)) != len(job.controllers):
        raise ValueError("a controller is named twice")
    return job


class MonteCarloJob(StrictModel):
    """job.json of a Monte Carlo job (validated before a resume uses it)."""

    controllers: list[str] = Field(min_length=1)
    runs: int = Field(ge=1, le=MAX_RUNS)
    seed: int = Field(ge=0, le=MAX_SEED)
    chunk: int = Field(ge=1, le=MAX_CHUNK)
    study: dict[str, Any]
    study_source: str
    command: str
    parquet: bool
    gains: dict[str, dict[str, Any]]
    overwrite: bool
    inputs: dict[str, str] = {}
    plugins: list[str] = []
    precision: JobPrecision = "float64"  # absent in jobs from before
    # the study's [study] sampling after --sampling (what a resume's --sampling must agree with)
    sampling: Literal["random", "latin_hypercube", "sobol"] = "random"
    sealed: str = ""

    _unique = model_validator(mode="after")(lambda self: _unique_controllers(self))


def check_study(study: Study, loaded: LoadedScenario, runs: int, source: str | None) -> list[str]:
    """Everything a new Monte Carlo job checks of its study before anything is written: the
    physical limits, a motor time constant range, the sampling method against the number of
    runs, and that something varies between the runs (analysis/study_variation.py). Returns
    what varies."""
    from quadrobust.analysis.sampling import check_sampling
    from quadrobust.analysis.study_variation import refuse_if_nothing_varies

    check_physical(study, loaded.vehicle, source or "study")
    check_motor_range(study, loaded, source or "study")
    check_sampling(study.study.sampling, runs)
    return refuse_if_nothing_varies(study, loaded.vehicle, compile_scenario(loaded), runs,
                                    source)


def _write_nominal(folder: Path, base: Any) -> None:
    (folder / "nominal.toml").write_text(
        "# resolved nominal vehicle (what every controller believes)\n"
        + tomlw.dumps({"vehicle": base.resolved()}), encoding="utf-8")


def run_montecarlo(loaded: LoadedScenario | None, controllers: list[str], runs: int, seed: int,
                   study: Study | None, study_source: str, out_dir: Path,
                   overwrite: bool = False, threads: int | None = None, chunk: int = CHUNK,
                   progress: Any = None, command: str = "", gains: dict[str, Any] | None = None,
                   resume: bool = False, parquet: bool = False,
                   inputs: tuple[str, ...] = (), plugins: tuple[str, ...] = (),
                   executor: Any = None, precision: str = "float64"
                   ) -> tuple[list[dict], list[dict]]:
    """The Monte Carlo job. resume=True continues the interrupted job kept next to out_dir
    (everything else is then read from its partial folder, nothing from elsewhere).
    `executor` (cluster/executor.py): where the chunks fly (default: here). precision: the
    lane batch's arithmetic, checked against the plan before anything is written."""
    from quadrobust.config import validate
    from quadrobust.engine.simulate import check_precision

    planned = None
    if resume:
        job = ResumableJob(out_dir, None, resume=True, kind="montecarlo", schema=MonteCarloJob)
    else:
        for c in controllers:
            get_controller(c)
        assert loaded is not None and study is not None
        check_study(study, loaded, runs, study_source or None)
        check_memory(runs * (ROW_BYTES * len(controllers) + 8 * 64), "--runs", "runs",
                     f"{runs} runs x {len(controllers)} controllers (per-run rows and plants)")
        check_precision("precision", precision)
        if precision != "float64":  # the plan checked here is the one flown below
            planned = study_plan(study, loaded, runs, seed, gains, study_source or "study")
            check_plan_precision(loaded, controllers, planned[0], precision)
        spec = {"kind": "montecarlo", "controllers": controllers, "runs": runs, "seed": seed,
                "precision": precision,
                "chunk": chunk, "study": study.model_dump(), "study_source": study_source,
                "command": command, "parquet": parquet, "plugins": plugin_digests(plugins),
                "sampling": study.study.sampling,
                "gains": {c: g.model_dump() for c, g in (gains or {}).items()}}
        job = ResumableJob(out_dir, spec, overwrite, inputs=inputs)
    with job:
        if resume:
            spec = job.job
            where = str(job.partial / "job.json")
            loaded = load_saved_scenario(job.partial)
            controllers, runs, seed, chunk = (spec["controllers"], spec["runs"], spec["seed"],
                                              spec["chunk"])
            study_source, command, parquet = spec["study_source"], spec["command"], spec["parquet"]
            precision = spec.get("precision", "float64")  # jobs from before: float64
            study = validate(Study, spec["study"], where, prefix="study")
            gains = {c: validate(get_controller(c).gains_model, d, where, prefix=f"gains.{c}")
                     for c, d in spec["gains"].items()}
            check_plugins(job.job.get("plugins", []), plugins, where)
        else:
            save_scenario(job.partial, loaded)
            job.record_inputs(["scenario.toml", "vehicle.toml"])
        assert loaded is not None and study is not None
        plan, base = planned or study_plan(study, loaded, runs, seed, gains,
                                           study_source or "study")
        engines: dict[str, str] = {}
        rows = run_plan(loaded, controllers, plan, base.pack(), chunk, threads, progress, job,
                        executor, engines, precision)
        summary = summarise(rows, controllers, study.failure.max_rmse_pos, seed=seed,
                            confidence=study.statistics.confidence, progress=progress)
        phase(progress, 1, 1, "analysis: intervals done")
        phase(progress, 0, 2, "tables: runs.csv, runs.nc, summary")
        tmp = job.result_folder()
        write_rows(tmp / "runs.csv", rows)
        from quadrobust.io.runs_dataset import write_runs_dataset
        write_runs_dataset(tmp / "runs.nc", rows, f"quadrobust Monte Carlo study: {loaded.name}")
        if parquet:
            write_rows_parquet(tmp / "runs.parquet", rows)
        write_rows(tmp / "summary.csv", summary)
        write_json(tmp / "summary.json", _clean(summary))
        (tmp / "study.toml").write_text(tomlw.dumps(study.model_dump()), encoding="utf-8")
        save_scenario(tmp, loaded)
        _write_nominal(tmp, base)
        (tmp / "run.toml").write_text(tomlw.dumps({"run": {
            **versions(), "command": command, "seed": seed, "runs": runs,
            "controllers": controllers, "scenario": loaded.name, "precision": precision,
            "sampling": study.study.sampling, "intervals": method_note(study.statistics.confidence),
            "failure": f"diverged, or whole-run 3-D position RMSE > "
                       f"{study.failure.max_rmse_pos} m",
            "nominal": "nominal.toml: the scenario's vehicle with the study's rotor limits (the "
                       "controller keeps this nominal model)",
            "gains": {c: g.model_dump() for c, g in (gains or {}).items()},
            "engine": engine_table(controllers, engines)}}), encoding="utf-8")
        from quadrobust.report.montecarlo_report import write_montecarlo_report

        phase(progress, 0, 1, "report: figures, report.html and report.md")
        write_montecarlo_report(tmp, loaded, controllers, rows, summary, study, plan, base, seed,
                                precision)
        phase(progress, 1, 1, "report: written")
        job.finish()
    return rows, summary



def check_plan_precision(loaded: LoadedScenario, controllers: list[str], plan: BatchPlan,
                         precision: str, name: str = "--precision") -> None:
    """A ConfigError (naming `name`) where some run of the plan cannot fly in `precision`
    (engine/lanes.py: float32_refusal): each controller on the plan's first run, then the
    draws that vary per run (turbulence, motor time constants)."""
    from quadrobust.engine.simulate import check_precision, prepare_batch
    from quadrobust.model.weather import WX

    check_precision(name, precision)
    if precision == "float64":
        return
    why = None
    if plan.weather is not None and np.any(plan.weather[:, WX.turbulence_on] != 0.0):
        why = "float32 covers mean wind and gusts, not turbulence (some run here has it)"
    elif plan.motor_tau is not None and np.any(plan.motor_tau != 0.0):
        why = ("float32 covers the chapter plant without motor dynamics (some run here has a "
               "motor time constant)")
    if why is not None:
        raise ConfigError(name, f"{why}: leave {name} out (float64)")
    for c in controllers:
        gains = plan.gains[c][:1] if plan.gains and c in plan.gains else None
        check_batch_float32(*prepare_batch(loaded, c, plants=plan.plants[:1], x0=plan.x0[:1],
                                           dist_scale=plan.scales[:1], gains=gains,
                                           **plan.streams(slice(0, 1))), name)


def check_batch_float32(setup: Any, runs: Any, name: str, where: str = "") -> None:
    """A ConfigError (naming `name`, the batch's origin `where` in its message) where the
    prepared batch cannot fly in float32 (engine/lanes.py: float32_refusal)."""
    from quadrobust.engine.lanes import float32_refusal
    from quadrobust.engine.simulate import tableau_array

    why = float32_refusal(setup, runs, tableau_array(setup.comp))
    if why is not None:
        raise ConfigError(name, f"{why}{where}: leave {name} out (float64)")


def engine_table(controllers: list[str], engines: dict[str, str]) -> dict[str, str]:
    """run.toml's [run.engine]: the batch kernel that flew each controller's runs here (the
    same bits either way; engine/lanes.py), or that its runs were read back from the job."""
    return {c: engines.get(c, "read back from the interrupted job") for c in controllers}


def run_metrics_names() -> list[str]:
    """The whole-run metrics every batch run reports."""
    from quadrobust.engine import layout as E
    from quadrobust.engine.result import metrics_from_accumulators

    return list(metrics_from_accumulators(np.zeros(E.N_ACCUMULATORS), 1.0))
