"""The resumable jobs: `montecarlo`, `sweep` and `tune`."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from quadrobust.cli import guard as G
from quadrobust.cli.common import (
    OVERWRITE_HELP,
    PLANT_HELP,
    PLUGIN_HELP,
    ClusterOption,
    ParquetFlag,
    app,
    command_line,
    job,
    job_controllers,
    plant_overrides,
    plugins,
    resume_check,
)
from quadrobust.cli.guard import out
from quadrobust.errors import ConfigError

PRECISION_HELP = ("float64 (default: every run the bits of a single run) or float32: the lane "
                  "batch in float32 arithmetic, 1.5-1.8x as fast, within the errors "
                  "docs/lanes.md states (BsC, SMC and PIDSMC on the chapter plant without motor "
                  "dynamics, perfect sensing, no turbulence)")
PrecisionOption = Annotated[str, typer.Option(help=PRECISION_HELP)]


def check_precision(option: str, precision: str) -> None:
    from quadrobust.engine.simulate import check_precision as check

    check(option, precision)


@app.command()
def montecarlo(
    ctx: typer.Context,
    scenario: Annotated[str | None, typer.Argument(
        help="built-in scenario name or scenario TOML path (not with --resume)")] = None,
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    runs: Annotated[int, typer.Option(help="number of sampled plants")] = 100,
    seed: Annotated[int, typer.Option(help="root seed; per-run seeds are spawned from it")] = 0,
    study: Annotated[str | None, typer.Option(
        help="study TOML file (what varies and how); without one only the scenario's own "
             "turbulence and sensor noise vary, and a scenario without them needs --runs 1")
    ] = None,
    sampling: Annotated[str | None, typer.Option(
        help="random, latin_hypercube or sobol (a power-of-two --runs); default: the study's "
             "[study] sampling, else random")] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    plant_model: Annotated[str | None, typer.Option(
        "--plant", help=PLANT_HELP + " (not with --resume)")] = None,
    threads: Annotated[int | None, typer.Option(help="Numba threads (default: all)")] = None,
    chunk: Annotated[int, typer.Option(
        help="runs per kernel call and per saved chunk (results do not depend on it)")] = 256,
    gains: Annotated[list[str] | None, typer.Option(
        help="CONTROLLER=FILE gains override (repeatable)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-montecarlo"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted study whose output folder this is; any other option "
             "given with it must agree with the study")] = None,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
    parquet: ParquetFlag = False,
    cluster: ClusterOption = None,
    precision: PrecisionOption = "float64",
) -> None:
    """Monte Carlo robustness study: sampled plants, common random numbers, statistics with
    confidence intervals. Refused when nothing varies between the runs (unless --runs 1)."""
    from quadrobust.analysis.intervals import method_note
    from quadrobust.analysis.study_config import load_study, with_sampling
    from quadrobust.experiments.montecarlo import check_study, run_montecarlo
    from quadrobust.experiments.study import parse_controllers, parse_gains
    from quadrobust.io.tables import require_parquet
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir
    varied: list[str] = []
    sampled: list[str] = []

    def prepare():
        if resume is not None and plant_model is not None:
            raise ConfigError("--plant", "not with --resume: the job's saved scenario records its "
                              "plant model")
        if resume is not None:  # the plugin code must be the job's before it is run
            from quadrobust.experiments.montecarlo import check_plugins
            from quadrobust.experiments.resume_args import recorded_job

            recorded = recorded_job(resume).get("plugins", [])
            check_plugins(recorded if isinstance(recorded, list) else [], tuple(plugin or ()),
                          f"the job of {resume}")
        plugins(plugin)
        G.threads(threads)
        check_precision("--precision", precision)
        if resume is not None:
            resume_check(ctx, "montecarlo", resume, {
                "precision": lambda: precision,
                "scenario": lambda: scenario, "duration": lambda: duration,
                "controllers": lambda: parse_controllers(controllers), "runs": lambda: runs,
                "seed": lambda: seed, "chunk": lambda: chunk, "parquet": lambda: parquet,
                "study": lambda: with_sampling(load_study(study), sampling).model_dump(),
                "sampling": lambda: with_sampling(load_study(None), sampling).study.sampling,
                "overwrite": lambda: overwrite,
                "gains": lambda: {c: g.model_dump() for c, g in parse_gains(
                    gains, job_controllers(resume)).items()},
                "out_dir": lambda: out_dir})
            return lambda update, ex: run_montecarlo(None, [], 0, 0, None, "", resume,
                                                     threads=threads, progress=update,
                                                     resume=True, plugins=tuple(plugin or ()),
                                                     executor=ex)
        if scenario is None:
            raise ConfigError("SCENARIO", "give a scenario, or --resume DIR")
        names = parse_controllers(controllers)
        gain_models = parse_gains(gains, names)
        G.whole("--runs", runs, 1, G.MAX_RUNS)
        G.whole("--chunk", chunk, 1, G.MAX_CHUNK)
        G.seed("--seed", seed)
        G.positive_duration(duration)
        if parquet:
            require_parquet()
        loaded = load_scenario(scenario, duration=duration,
                               overrides=plant_overrides(plant_model))
        st = with_sampling(load_study(study), sampling)
        if sampling is None and study is not None:  # say where the method came from
            from quadrobust.analysis.sampling import check_sampling

            check_sampling(st.study.sampling, runs, f"--runs (with [study] sampling = "
                           f"\"{st.study.sampling}\" of {study})")
        varied.extend(check_study(st, loaded, runs, study))
        if precision != "float64":  # before a cluster starts (run_montecarlo checks it too)
            from quadrobust.experiments.montecarlo import check_plan_precision, study_plan

            check_plan_precision(loaded, names, study_plan(st, loaded, runs, seed, gain_models,
                                                           study or "study")[0], precision)
        sampled.append(st.study.sampling)
        inputs = G.input_files(scenario, study, gains, plugin, *G.scenario_inputs(loaded))
        return lambda update, ex: run_montecarlo(
            loaded, names, runs, seed, st, study or "", out_dir, overwrite, threads,
            chunk=chunk, progress=update, command=command_line(portable=True),
            gains=gain_models, parquet=parquet, inputs=inputs, plugins=tuple(plugin or ()),
            executor=ex, precision=precision)

    t0 = time.perf_counter()
    rows, summary = job(target, prepare, cluster, threads, plugin)
    elapsed = time.perf_counter() - t0
    names = list(dict.fromkeys(r["controller"] for r in rows))
    n = len(rows) // max(len(names), 1)
    if varied:
        _say(f"varied between the runs ({sampled[0]} sampling): {', '.join(varied)}")
    elif resume is None:
        _say("nothing varies: one nominal run per controller (no statistics to speak of)")
    for part in montecarlo_tables(summary, n, len(names)):
        out.print(part)
    if summary:
        _say(f"intervals: {method_note(summary[0]['confidence'])}")
    diverged = sum(r["status"] != "ok" for r in rows)
    out.print(f"wrote {G.printable(target)} ({len(rows)} runs in {elapsed:.1f} s; {diverged} "
              "diverged)")


TABLE_METRICS = ("rmse_pos", "tv_u_m", "peak_omega", "infeasible_time")


def _say(text: str) -> None:
    """A line of text, wrapped to the width the tables fit (cli/tables.py)."""
    import textwrap

    from quadrobust.cli.tables import table_width

    out.print(textwrap.fill(text, table_width(), break_long_words=False,
                            break_on_hyphens=False), highlight=False)


def _interval(low: float, high: float, fmt: str = ".4g") -> str:
    """'[low,high]': one word, so a table never wraps it."""
    if low != low or high != high:  # NaN: fewer than two values
        return "n/a"
    return f"[{low:{fmt}},{high:{fmt}}]"


def montecarlo_tables(summary: list[dict], runs: int, controllers: int) -> list:
    """The terminal summary: counts and failure rates per controller, then the key metrics'
    means, p95 and CVaR10 with their intervals, each fitted to the terminal (cli/tables.py)."""
    from quadrobust.cli.tables import fit_table
    from quadrobust.report.metric_units import header

    if not summary:
        return []
    level = f"{summary[0]['confidence']:.0%}"
    firsts = [r for r in summary if r["metric"] == summary[0]["metric"]]
    counts = [[G.printable(r["controller"]), str(r["runs"]), str(r["completed"]),
               str(r["diverged"]), str(r["failed"]), f"{r['failure_rate'] * 100:.1f}",
               _interval(r["failure_rate_low"] * 100, r["failure_rate_high"] * 100, ".1f")]
              for r in firsts]
    tables = [fit_table(f"Monte Carlo: {runs} plants x {controllers} controllers", [
        "controller", "runs", "completed", "diverged", "failed", "failure rate [%]",
        f"{level} CI (Wilson)"], counts)]
    for m in TABLE_METRICS:  # one table per metric: its unit in the title
        rows = [[G.printable(r["controller"]), str(r["n"]), str(r["excluded"]),
                 f"{r['mean']:.4g}", _interval(r["mean_low"], r["mean_high"]),
                 f"{r['p95']:.4g}", _interval(r["p95_low"], r["p95_high"]),
                 f"{r['cvar10']:.4g}", _interval(r["cvar10_low"], r["cvar10_high"])]
                for r in summary if r["metric"] == m]
        if rows:
            tables.append(fit_table(f"{header(m)} over the completed runs", [
                "controller", "n", "excluded", "mean", f"mean {level} CI", "p95",
                f"p95 {level} CI", "CVaR10", f"CVaR10 {level} CI"], rows))
    return tables


@app.command()
def sweep(
    ctx: typer.Context,
    scenario: Annotated[str | None, typer.Argument(
        help="built-in scenario name or scenario TOML path (not with --resume)")] = None,
    param: Annotated[list[str] | None, typer.Option(help="NAME=START:STOP:N (one or two)")] = None,
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    metric: Annotated[str, typer.Option(help="metric mapped in the figures")] = "rmse_pos",
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    plant_model: Annotated[str | None, typer.Option(
        "--plant", help=PLANT_HELP + " (not with --resume)")] = None,
    threads: Annotated[int | None, typer.Option(help="Numba threads (default: all)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-sweep"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted sweep whose output folder this is; any other option "
             "given with it must agree with the sweep")] = None,
    parquet: ParquetFlag = False,
    cluster: ClusterOption = None,
    precision: PrecisionOption = "float64",
) -> None:
    """Grid over one or two parameters (vehicle, motor_time_constant, disturbance_scale,
    x0_<state>, gains.<name>)."""
    from quadrobust.experiments.study import parse_controllers
    from quadrobust.experiments.sweep import parse_axis, run_sweep, sweep_plan
    from quadrobust.io.tables import require_parquet
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        if resume is not None and plant_model is not None:
            raise ConfigError("--plant", "not with --resume: the job's saved scenario records its "
                              "plant model")
        G.threads(threads)
        check_precision("--precision", precision)
        if resume is not None:
            resume_check(ctx, "sweep", resume, {
                "precision": lambda: precision,
                "scenario": lambda: scenario, "duration": lambda: duration,
                "controllers": lambda: parse_controllers(controllers),
                "param": lambda: [(n, [float(x) for x in v]) for n, v in
                                  (parse_axis(p) for p in param or [])],
                "metric": lambda: metric, "parquet": lambda: parquet,
                "overwrite": lambda: overwrite, "out_dir": lambda: out_dir})
            return lambda update, ex: run_sweep(None, [], [], metric, resume, threads=threads,
                                                progress=update, resume=True, executor=ex)
        if scenario is None or not param:
            raise ConfigError("SCENARIO", "give a scenario and --param, or --resume DIR")
        names = parse_controllers(controllers)
        axes = [parse_axis(p) for p in param]
        G.positive_duration(duration)
        if parquet:
            require_parquet()
        loaded = load_scenario(scenario, duration=duration,
                               overrides=plant_overrides(plant_model))
        plan = sweep_plan(loaded, names, axes)  # validate before anything is written
        from quadrobust.experiments.montecarlo import check_plan_precision

        check_plan_precision(loaded, names, plan, precision)
        inputs = G.input_files(scenario, *G.scenario_inputs(loaded))
        return lambda update, ex: run_sweep(loaded, names, axes, metric, out_dir, overwrite,
                                            threads, update, command_line(portable=True),
                                            parquet=parquet, inputs=inputs, executor=ex,
                                            precision=precision)

    rows = job(target, prepare, cluster, threads)
    out_dir = target
    diverged = sum(r["status"] != "ok" for r in rows)
    out.print(f"wrote {G.printable(out_dir)} ({len(rows)} points; {diverged} diverged)")


@app.command()
def tune(
    ctx: typer.Context,
    controller: Annotated[str | None, typer.Argument(
        help="controller to tune (bsc, smc, pidsmc); not with --resume")] = None,
    scenario: Annotated[list[str] | None, typer.Option(
        help="scenario name or file (repeatable)")] = None,
    objective: Annotated[str | None, typer.Option(help="objective weights TOML file")] = None,
    budget: Annotated[int, typer.Option(help="objective evaluations")] = 200,
    seed: Annotated[int, typer.Option(help="seed of CMA-ES and of the plant sample")] = 0,
    plants: Annotated[int, typer.Option(help="plants per scenario (robust tuning if > 1)")] = 1,
    study: Annotated[str | None, typer.Option(help="study TOML for the plant sample")] = None,
    popsize: Annotated[int | None, typer.Option(help="CMA-ES population (default 4+3 ln n)")] = None,
    duration: Annotated[float | None, typer.Option(help="override the scenario duration")] = None,
    plant_model: Annotated[str | None, typer.Option(
        "--plant", help=PLANT_HELP + " (not with --resume)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-tune"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted tuning whose output folder this is; any other option "
             "given with it must agree with the tuning")] = None,
    cluster: ClusterOption = None,
    precision: Annotated[str, typer.Option(help=PRECISION_HELP + "; the search's batches only: "
                                           "the objectives reported stay float64")] = "float64",
) -> None:
    """Tune a controller's gains by CMA-ES on a weighted objective; writes a gains file."""
    from quadrobust.analysis.study_config import load_study
    from quadrobust.analysis.tuning import load_objective
    from quadrobust.experiments.study import parse_controllers
    from quadrobust.experiments.tune import (
        check_tune_options,
        check_tune_precision,
        check_tune_study,
        run_tune,
        tune_cases,
    )
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        if resume is not None and plant_model is not None:
            raise ConfigError("--plant", "not with --resume: the job's saved scenario records its "
                              "plant model")
        check_precision("--precision", precision)  # a bad value is named as such, resume or not
        if resume is not None:
            resume_check(ctx, "tune", resume, {
                "controller": lambda: controller, "scenario": lambda: list(scenario or []),
                "duration": lambda: duration,
                "objective": lambda: load_objective(objective).model_dump(),
                "budget": lambda: budget, "seed": lambda: seed, "plants": lambda: plants,
                "study": lambda: load_study(study).model_dump(), "popsize": lambda: popsize,
                "overwrite": lambda: overwrite, "out_dir": lambda: out_dir,
                "precision": lambda: precision})
            return lambda update, ex: run_tune("", [], load_objective(None), 2, 0,
                                               load_study(None), 1, resume, progress=update,
                                               resume=True, executor=ex)
        if controller is None or not scenario:
            raise ConfigError("CONTROLLER", "give a controller and --scenario, or --resume DIR")
        parse_controllers(controller)
        G.whole("--budget", budget, 2, G.MAX_BUDGET)
        G.whole("--plants", plants, 1, G.MAX_PLANTS)
        G.seed("--seed", seed)
        G.positive_duration(duration)
        check_tune_options(controller, budget, popsize, plants)
        if plants == 1 and study:
            raise ConfigError("--study", "a study needs --plants > 1 (robust tuning)")
        loaded = [load_scenario(s, duration=duration, overrides=plant_overrides(plant_model))
                  for s in scenario]
        obj = load_objective(objective)
        st = load_study(study) if study else load_study(None)
        check_tune_study(st, study or "study")
        if precision != "float64":  # before a cluster starts (run_tune checks it too)
            check_tune_precision(controller, tune_cases(loaded, st, plants, seed), precision)
        inputs = G.input_files(scenario, objective, study, *G.scenario_inputs(*loaded))
        return lambda update, ex: run_tune(controller, loaded, obj, budget, seed, st, plants,
                                           out_dir, overwrite, update,
                                           command_line(portable=True), popsize,
                                           inputs=inputs, executor=ex, precision=precision)

    summary = job(target, prepare, cluster)
    out_dir = target
    out.print(f"objective: default gains {summary['objective_default']:.4g} -> tuned "
              f"{summary['objective_tuned']:.4g} ({summary['evaluations']} evaluations)")
    out.print(f"wrote {out_dir / 'tuned_gains.toml'} (use it with --gains)")
