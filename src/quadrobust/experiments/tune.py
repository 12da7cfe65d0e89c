"""`quadrobust tune`: CMA-ES over a controller's gains on the batch engine; outputs and report."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from quadrobust import __version__
from quadrobust.analysis.study_config import (
    WEATHER_FACTORS,
    Study,
    check_physical,
    sample_runs,
)
from quadrobust.analysis.tuning import (
    Objective,
    Space,
    cmaes,
    gains_at,
    make_space,
    score,
    terms,
)
from quadrobust.config import StrictModel
from quadrobust.control.contract import get_controller
from quadrobust.engine.simulate import prepare_batch
from quadrobust.errors import ConfigError
from quadrobust.experiments.montecarlo import JobPrecision
from quadrobust.io import tomlw
from quadrobust.io.folder import write_json
from quadrobust.io.resumable import ResumableJob
from quadrobust.io.run_folder import load_saved_scenario, save_scenario, versions
from quadrobust.limits import MAX_BUDGET, MAX_PLANTS, MAX_SCENARIOS, MAX_SEED
from quadrobust.model import layout as L
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import LoadedScenario


def check_tune_study(study: Study, source: str) -> None:
    """Tuning samples the study's plants, initial states and disturbance scales; it does not
    draw the weather factors, latencies or motor time constants of a study (each plant flies
    the scenario's own wind, noise and motors), so a study that asks for them is refused rather
    than tuned over something else than it describes."""
    w = study.weather
    drawn = [f"weather.{f}" for f in WEATHER_FACTORS
             if getattr(w, f).spread is not None or getattr(w, f).nominal != 1.0]
    drawn += ["weather.latency"] if w.latency is not None else []
    drawn += ["actuators.motor_time_constant"] if study.actuators.motor_time_constant else []
    if drawn:
        raise ConfigError(source, f"tune does not draw {', '.join(drawn)} per plant (each plant "
                          "flies the scenario's own wind, sensor noise and motors); remove "
                          "them from the study, or set them in the scenario", key=drawn[0])


def tune_cases(scenarios: list[LoadedScenario], study: Study, plants: int,
               seed: int) -> list[tuple[Any, ...]]:
    """(scenario, plants, x0, disturbance scales, packed nominal, compiled scenario) of each
    scenario: the plants every evaluation flies, sampled once (seed + the scenario's index)."""
    check_tune_study(study, "study")
    cases = []
    for k, loaded in enumerate(scenarios):
        check_physical(study, loaded.vehicle, "study")
        comp = compile_scenario(loaded)
        p, x0, scales, _, base = sample_runs(study, loaded.vehicle, comp.x0, plants, seed + k)
        cases.append((loaded, p, x0, scales, base.pack(), comp))
    return cases


def check_tune_precision(controller: str, cases: list[tuple[Any, ...]], precision: str,
                         name: str = "--precision") -> None:
    """A ConfigError (naming `name`) where the tuning's batches cannot fly in `precision`
    (engine/lanes.py: float32_refusal), checked on each scenario's first plant at the default
    gains before anything is written."""
    from quadrobust.engine.simulate import check_precision
    from quadrobust.experiments.montecarlo import check_batch_float32

    check_precision(name, precision)
    if precision == "float64":
        return
    ctrl = get_controller(controller)
    for loaded, p, x0, scales, nominal, comp in cases:
        check_batch_float32(*prepare_batch(
            loaded, ctrl, plants=p[:1], nominals=nominal[None], x0=x0[:1],
            dist_scale=scales[:1], gains=ctrl.pack_for(ctrl.default_gains, nominal)[None],
            comp=comp), name, f" (scenario {loaded.name})")


class Evaluator:
    """J(gains) averaged over scenarios x sampled plants, one batch per scenario and call.
    precision: the arithmetic of the batches (engine/precision.py); cases: tune_cases of these
    arguments where the caller has them already (sampled and compiled once)."""

    def __init__(self, controller: str, scenarios: list[LoadedScenario], objective: Objective,
                 study: Study, plants: int, seed: int, executor: Any = None,
                 precision: str = "float64", cases: list[tuple[Any, ...]] | None = None):
        from quadrobust.cluster.executor import InProcess

        self.executor = executor if executor is not None else InProcess()
        self.ctrl = get_controller(controller)
        self.default = self.ctrl.default_gains
        self.objective = objective
        self.precision = precision
        self.cases = cases if cases is not None else tune_cases(scenarios, study, plants, seed)
        check_tune_precision(controller, self.cases, precision, "precision")
        bound = dict.fromkeys(L.CHANNELS, 0.0)
        for _, _, _, scales, _, comp in self.cases:
            dmax = np.max(np.abs(comp.disturbance_stages), axis=(0, 1)) * float(scales.max())
            for j, c in enumerate(L.CHANNELS):
                bound[c] = max(bound[c], float(dmax[j]))
        self.disturbance_bound = bound
        self.engines: list[str] = []  # the batch kernels that flew this process's batches
        self.space: Space = make_space(controller, self.default, bound)
        self.refs = [self._mean_terms(self._run(case, [self.default])[0]) for case in self.cases]

    def _run(self, case: Any, models: list[Any]) -> list[list[tuple[dict, bool, float]]]:
        loaded, p, x0, scales, nominal, comp = case
        m = p.shape[0]
        packed = np.stack([self.ctrl.pack_for(g, nominal) for g in models])
        setup, runs = prepare_batch(loaded, self.ctrl, plants=np.repeat(p[None], len(models), 0)
                                    .reshape(-1, p.shape[1]),
                                    nominals=np.tile(nominal, (len(models) * m, 1)),
                                    x0=np.tile(x0, (len(models), 1)),
                                    dist_scale=np.tile(scales, (len(models), 1)),
                                    gains=np.repeat(packed, m, axis=0), comp=comp,
                                    precision=self.precision)
        res = self.executor.fly(setup, runs)  # one batch, split across a cluster's workers
        if res.engine and res.engine not in self.engines:
            self.engines.append(res.engine)
        dur = loaded.config.simulation.duration
        out = []
        for c in range(len(models)):
            out.append([(res.metrics(c * m + i), res.status[c * m + i, 0] == 0, dur)
                        for i in range(m)])
        return out

    @staticmethod
    def _mean_terms(runs: list[tuple[dict, bool, float]]) -> dict[str, Any]:
        ts = [terms(m, ok, dur) for m, ok, dur in runs]
        mean = {k: float(np.mean([t[k] for t in ts])) for k in ts[0] if k != "input_tv"}
        mean["input_tv"] = list(np.mean([t["input_tv"] for t in ts], axis=0))
        return mean

    def breakdown(self, model: Any) -> tuple[float, dict[str, float]]:
        totals, parts_all = [], []
        for case, ref in zip(self.cases, self.refs, strict=True):
            for m, ok, dur in self._run(case, [model])[0]:
                total, parts = score(terms(m, ok, dur), ref, self.objective)
                totals.append(total)
                parts_all.append(parts)
        return float(np.mean(totals)), {k: float(np.mean([p[k] for p in parts_all]))
                                         for k in parts_all[0]}

    def __call__(self, pop: np.ndarray) -> np.ndarray:
        models = []
        for x in pop:
            try:
                models.append(gains_at(self.space, self.default, x))
            except Exception:  # noqa: BLE001 - a candidate outside the theory's constraints
                models.append(None)
        ok_models = [g for g in models if g is not None]
        scores = np.zeros(len(models))
        if ok_models:
            acc = np.zeros(len(ok_models))
            count = 0
            for case, ref in zip(self.cases, self.refs, strict=True):
                for c, runs in enumerate(self._run(case, ok_models)):
                    acc[c] += sum(score(terms(m, ok, dur), ref, self.objective)[0]
                                  for m, ok, dur in runs)
                count += len(runs)
            it = iter(acc / count)
            scores = np.array([next(it) if g is not None else math.inf for g in models])
        scores[~np.isfinite(scores)] = self.objective.divergence_penalty * 10
        return scores


class TuneJob(StrictModel):
    """job.json of a tuning job (validated before a resume uses it)."""

    controller: str
    budget: int = Field(ge=2, le=MAX_BUDGET)
    seed: int = Field(ge=0, le=MAX_SEED)
    plants: int = Field(ge=1, le=MAX_PLANTS)
    popsize: int | None = Field(ge=2)
    command: str
    objective: dict[str, Any]
    study: dict[str, Any]
    n_scenarios: int = Field(ge=1, le=MAX_SCENARIOS)
    overwrite: bool
    inputs: dict[str, str] = {}
    sealed: str = ""
    precision: JobPrecision = "float64"  # absent in jobs from before


def check_tune_options(controller: str, budget: int, popsize: int | None, plants: int) -> None:
    """What the tuner needs, checked before anything is written."""
    from quadrobust.analysis.tuning import tunable_controllers

    if controller not in tunable_controllers():
        raise ConfigError("CONTROLLER", f"'{controller}' has no gains to tune; tunable: "
                          f"{', '.join(tunable_controllers())}")
    if budget < 2:
        raise ConfigError("--budget", f"needs at least 2 evaluations, got {budget}")
    if popsize is not None and not 2 <= popsize <= budget:
        raise ConfigError("--popsize", f"must be between 2 and the budget ({budget}), got "
                          f"{popsize}")
    if plants < 1:
        raise ConfigError("--plants", f"must be a whole number >= 1, got {plants}")


def run_tune(controller: str, scenarios: list[LoadedScenario], objective: Objective,
             budget: int, seed: int, study: Study, plants: int, out_dir: Path,
             overwrite: bool = False, progress: Any = None, command: str = "",
             popsize: int | None = None, resume: bool = False,
             inputs: tuple[str, ...] = (), executor: Any = None,
             precision: str = "float64") -> dict[str, Any]:
    """The tuning job; resume=True continues the interrupted one kept next to out_dir.
    `executor` (cluster/executor.py): where each generation's batches fly. precision: the
    arithmetic of the search's batches (float32: the lane batch's, engine/precision.py); the
    objectives reported at the default and the tuned gains, and the choice between them, are
    evaluated in float64 either way."""
    from quadrobust.config import validate

    cases = None  # sampled and compiled once for every evaluator that needs them
    if resume:
        job = ResumableJob(out_dir, None, resume=True, kind="tune", schema=TuneJob)
    else:
        check_tune_options(controller, budget, popsize, plants)
        if precision != "float64":  # before the job's folder exists (the Evaluator checks too)
            cases = tune_cases(scenarios, study, plants, seed)
            check_tune_precision(controller, cases, precision)
        spec = {"kind": "tune", "controller": controller, "budget": budget, "seed": seed,
                "plants": plants, "popsize": popsize, "command": command,
                "objective": objective.model_dump(), "study": study.model_dump(),
                "n_scenarios": len(scenarios), "precision": precision}
        job = ResumableJob(out_dir, spec, overwrite, inputs=inputs)
    with job:
        if resume:
            spec = job.job
            where = str(job.partial / "job.json")
            controller, budget, seed, plants, popsize, command = (
                spec["controller"], spec["budget"], spec["seed"], spec["plants"],
                spec["popsize"], spec["command"])
            precision = spec.get("precision", "float64")  # jobs from before: float64
            check_tune_options(controller, budget, popsize, plants)
            objective = validate(Objective, spec["objective"], where, prefix="objective")
            study = validate(Study, spec["study"], where, prefix="study")
            scenarios = [load_saved_scenario(job.partial, f"case{k}_")
                         for k in range(spec["n_scenarios"])]
        else:
            for k, s in enumerate(scenarios):
                save_scenario(job.partial, s, f"case{k}_")
            job.record_inputs([f"case{k}_{f}" for k in range(len(scenarios))
                               for f in ("scenario.toml", "vehicle.toml")])
        summary = _tune(job, controller, scenarios, objective, budget, seed, study, plants,
                        progress, command, popsize, executor, precision, cases)
        job.finish()
    return summary


def _tune(job: ResumableJob, controller: str, scenarios: list[LoadedScenario],
          objective: Objective, budget: int, seed: int, study: Study, plants: int,
          progress: Any, command: str, popsize: int | None, executor: Any = None,
          precision: str = "float64", cases: list[tuple[Any, ...]] | None = None
          ) -> dict[str, Any]:
    ev = Evaluator(controller, scenarios, objective, study, plants, seed, executor, precision,
                   cases)
    space = ev.space
    result = cmaes(ev, space.x0, space.lower, space.upper, budget, seed, popsize=popsize,
                   progress=progress, checkpoint=job.chunks / "cma_state.pkl")
    # the reported objectives, and whether the tuned gains beat the defaults, in float64
    exact = ev if precision == "float64" else Evaluator(
        controller, scenarios, objective, study, plants, seed, executor, cases=ev.cases)
    j0, parts0 = exact.breakdown(exact.default)
    try:
        tuned = gains_at(space, ev.default, result.best_x)
        j1, parts1 = exact.breakdown(tuned)
    except ValueError:  # every candidate broke a condition of the gains: keep the defaults
        tuned, j1, parts1 = ev.default, j0, parts0
    if j1 > j0:  # never hand back gains worse than the start
        tuned, j1, parts1 = ev.default, j0, parts0
    summary = {"controller": controller, "scenarios": [s.name for s in scenarios],
               "budget": budget, "evaluations": result.evaluations, "seed": seed,
               "plants": plants, "objective_default": j0, "objective_tuned": j1,
               "breakdown_default": parts0, "breakdown_tuned": parts1,
               "constraints": space.notes, "command": command,
               "engine": "; ".join(dict.fromkeys(ev.engines + exact.engines)),
               "precision": precision}
    tmp = job.result_folder()
    header = (f"# tuned by: {command or 'quadrobust tune'}\n# quadrobust {__version__}, seed "
              f"{seed}, budget {budget} ({result.evaluations} evaluations), scenarios "
              f"{', '.join(s.name for s in scenarios)}, plants {plants}\n# objective: "
              f"{objective.model_dump()}\n# objective at the default gains {j0:.6g}, tuned "
              f"{j1:.6g}{_searched(precision)}\n")
    (tmp / "tuned_gains.toml").write_text(header + tomlw.dumps(tuned.model_dump()),
                                          encoding="utf-8")
    _write_history(tmp / "history.csv", result.history, space)
    write_json(tmp / "breakdown.json", summary)
    (tmp / "run.toml").write_text(tomlw.dumps({"run": {
        **versions(), "command": command, "seed": seed,
        "budget": budget, "controller": controller, "plants": plants,
        "scenarios": [s.name for s in scenarios], "engine": summary["engine"],
        "precision": precision}}),
        encoding="utf-8")
    for k, s in enumerate(scenarios):
        save_scenario(tmp, s, f"case{k}_")
    from quadrobust.report.tune_report import write_tune_report

    write_tune_report(tmp, summary, result.history, space, ev.default, tuned)
    return summary


def _searched(precision: str) -> str:
    """The gains file's note of a search flown in another precision than the objectives."""
    if precision == "float64":
        return ""
    return (f" (both in float64; the search flew its batches in {precision}, history.csv's "
            "objectives are those)")


def _write_history(path: Path, history: list[dict], space: Space) -> None:
    import csv

    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        keys = list(history[0]) if history else ["generation"]
        w.writerow(keys)
        for h in history:
            w.writerow([h[k] for k in keys])
