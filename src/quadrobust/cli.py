"""The command line: parse, call the library, print; exit codes in `cli_guard.py`."""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from rich.text import Text

from quadrobust import cli_guard as G
from quadrobust.cli_guard import err, out
from quadrobust.errors import ConfigError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Robust trajectory-tracking control of quadrotors: BsC, SMC, PIDSMC.")

EXIT_DIVERGED = G.EXIT_DIVERGED
EXIT_BAD_INPUT = G.EXIT_BAD_INPUT
_fail = G.fail


def _plugins(paths: list[str] | None) -> None:
    from quadrobust.control.contract import load_plugin

    for p in paths or []:
        load_plugin(p)


PLUGIN_HELP = ("Python file registering a controller of your own (repeatable). It is imported "
               "and RUNS AS PYTHON CODE with your permissions: load only files you trust")
ParquetFlag = Annotated[bool, typer.Option(
    help="also write the per-run table as Parquet (needs the parquet extra: pyarrow)")]


def _command() -> str:
    return "quadrobust " + shlex.join(sys.argv[1:])


def _job(out_dir: Path, prepare):
    """Run a resumable job: prepare() validates everything (raising before anything is written)
    and returns work(progress) -> result, which runs under a progress bar. Ctrl-C and SIGTERM
    end it with a message saying what was kept; bad input exits 2."""
    with G.guard(out_dir, resumable=True):
        work = prepare()
        bar, update = _progress()
        with bar:
            return work(update)


def _formats(text: str) -> tuple[str, ...]:
    from quadrobust.io.writers import FORMATS

    fmts = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ConfigError("--format", f"unknown format {bad or text!r}; choose from "
                          f"{', '.join(FORMATS)} (comma-separated)")
    if len(set(fmts)) != len(fmts):
        raise ConfigError("--format", f"a format is named twice: {text!r}")
    return fmts


def _metrics_table(rows: list[tuple[str, str, str, dict[str, float]]]) -> Table:
    table = Table(title="Whole-run metrics")
    for col in ("scenario", "controller", "status", "RMSE x [m]", "RMSE y [m]", "RMSE z [m]",
                "RMSE psi [rad]", "RMSE 3D [m]", "TV u_m [N]", "peak Omega [rad/s]"):
        table.add_column(col, justify="right" if "[" in col else "left")
    for scen, ctrl, status, m in rows:
        table.add_row(scen, ctrl, status, *(f"{m[k]:.4g}" for k in (
            "rmse_x", "rmse_y", "rmse_z", "rmse_psi", "rmse_pos", "tv_u_m", "peak_omega")))
    return table


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="built-in scenario name or scenario TOML path")],
    controller: Annotated[str, typer.Option("--controller", "-c", help="registered controller")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder (must not exist)")],
    gains: Annotated[str | None, typer.Option(help="gains TOML file (overrides defaults)")] = None,
    vehicle: Annotated[str | None, typer.Option(help="plant vehicle preset or file")] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    log_every: Annotated[int, typer.Option(help="log one control sample in N")] = 1,
    fmt: Annotated[str, typer.Option("--format", help="csv,netcdf,mat (comma-separated)")] = "csv",
    overwrite: Annotated[bool, typer.Option(
        help="replace an existing output folder that quadrobust wrote (never any other)")] = False,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
) -> None:
    """Fly one controller through one scenario and write its results folder."""
    from quadrobust.engine.simulate import simulate
    from quadrobust.io.folder import check_target, output_lock
    from quadrobust.io.run_folder import write_run
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import load_scenario

    with G.guard(out_dir):
        _plugins(plugin)
        G.whole("--log-every", log_every, 1, G.MAX_EVERY)
        G.positive_duration(duration)
        formats = _formats(fmt)
        inputs = G.input_files(scenario, gains, vehicle, plugin)
        check_target(out_dir, overwrite, inputs)
        loaded = load_scenario(scenario, duration=duration)
        G.whole("--log-every", log_every, 1, max(1, loaded.config.simulation.n_steps))
        plant = load_vehicle(vehicle, source="--vehicle") if vehicle else None
        with output_lock(out_dir):  # one writer per output, from the run to its publication
            t0 = time.perf_counter()
            result = simulate(loaded, controller, gains, plant=plant, log_every=log_every)
            elapsed = time.perf_counter() - t0
            write_run(result, out_dir, formats, overwrite, _command(), inputs=inputs,
                      locked=True)
    out.print(_metrics_table([(result.scenario, result.controller, result.status, result.metrics)]))
    out.print(f"wrote {out_dir} ({elapsed:.2f} s simulation)")
    if not result.ok:
        err.print(Text("run diverged: ", style="bold red") + Text(str(result.status)))
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    from quadrobust.scenario.config import builtin_scenarios, load_scenario

    table = Table(title="Built-in scenarios")
    table.add_column("name")
    table.add_column("duration [s]", justify="right")
    table.add_column("title")
    for name in builtin_scenarios():
        s = load_scenario(name)
        table.add_row(name, f"{s.config.simulation.duration:g}", s.config.scenario.title)
    out.print(table)


@app.command()
def show(name: Annotated[str, typer.Argument(help="built-in scenario name or path")]) -> None:
    """Print a scenario fully resolved (every default filled in), with its vehicle."""
    from quadrobust.io import tomlw
    from quadrobust.scenario.config import load_scenario

    with G.guard():
        s = load_scenario(name)
    typer.echo(tomlw.dumps(s.resolved()))
    typer.echo("# resolved vehicle\n" + tomlw.dumps({"vehicle": s.vehicle.resolved()}))


@app.command()
def controllers() -> None:
    """List the registered controllers."""
    from quadrobust.control.contract import controller_names, get_controller

    for name in controller_names():
        out.print(f"{name:10s} {get_controller(name).title}")


def _progress():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), console=err, transient=True)
    task = bar.add_task("runs", total=1)

    def update(done: int, total: int, what: str) -> None:
        bar.update(task, completed=done, total=total, description=what)

    return bar, update


def _study_table(records) -> Table:
    table = Table(title="Summary (whole run)")
    for col in ("scenario", "variant", "controller", "status", "3-D RMSE [m]", "RMSE psi [rad]",
                "TV u_m [N]", "CI u_phi [N m]", "peak Omega [rad/s]"):
        table.add_column(col)
    for r in records:
        s = r.summary
        table.add_row(s["scenario"], s["variant"], s["controller"], s["status"],
                      *(f"{s[k]:.4g}" for k in ("rmse_pos", "rmse_psi", "tv_u_m", "ci_u_phi",
                                                "peak_omega")))
    return table


OVERWRITE_HELP = "replace an existing output folder that quadrobust wrote (never any other)"


@app.command()
def reproduce(
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-reproduce"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    fmt: Annotated[str, typer.Option("--format", help="csv,netcdf,mat")] = "csv",
    export_every: Annotated[int, typer.Option(
        help="write every N-th 1 ms sample of each run's time series (metrics use all)")] = 10,
    tuned: Annotated[bool, typer.Option(
        help="also fly every controller at its shipped tuned gains and compare")] = False,
    gains: Annotated[list[str] | None, typer.Option(
        help="CONTROLLER=FILE gains used instead of the defaults (repeatable)")] = None,
) -> None:
    """Re-run the chapter: both scenarios x BsC, SMC, PIDSMC, the sensitivity variants, figures,
    metrics tables and the report with the findings."""
    from quadrobust.experiments.reproduce import CONTROLLERS, run_reproduce
    from quadrobust.experiments.study import parse_gains
    from quadrobust.io.folder import check_target

    with G.guard(out_dir):
        formats = _formats(fmt)
        G.whole("--export-every", export_every, 1, G.MAX_EVERY)
        gain_models = parse_gains(gains, CONTROLLERS)
        inputs = G.input_files(gains)
        check_target(out_dir, overwrite, inputs)
        bar, update = _progress()
        t0 = time.perf_counter()
        with bar:
            records = run_reproduce(out_dir, overwrite, formats, progress=update,
                                    export_every=export_every, tuned=tuned, gains=gain_models,
                                    inputs=inputs)
    out.print(_study_table(records))
    out.print(f"wrote {out_dir} (report: {out_dir / 'report.html'}) in "
              f"{time.perf_counter() - t0:.1f} s")


@app.command()
def compare(
    scenario: Annotated[str, typer.Argument(help="built-in scenario name or scenario TOML path")],
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    gains: Annotated[list[str] | None, typer.Option(
        help="CONTROLLER=FILE gains override (repeatable)")] = None,
    vehicle: Annotated[str | None, typer.Option(help="plant vehicle preset or file")] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-compare"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    fmt: Annotated[str, typer.Option("--format", help="csv,netcdf,mat")] = "csv",
    export_every: Annotated[int, typer.Option(
        help="write every N-th 1 ms sample of each run's time series (metrics use all)")] = 1,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
) -> None:
    """Compare controllers on one scenario: runs, figures, metrics and report."""
    from quadrobust.experiments.reproduce import run_compare
    from quadrobust.experiments.study import parse_controllers, parse_gains
    from quadrobust.io.folder import check_target
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import load_scenario

    with G.guard(out_dir):
        _plugins(plugin)
        formats = _formats(fmt)
        G.whole("--export-every", export_every, 1, G.MAX_EVERY)
        G.positive_duration(duration)
        names = parse_controllers(controllers)
        gain_models = parse_gains(gains, names)
        plant = load_vehicle(vehicle, source="--vehicle") if vehicle else None
        load_scenario(scenario, duration=duration)
        inputs = G.input_files(scenario, gains, vehicle, plugin)
        check_target(out_dir, overwrite, inputs)
        bar, update = _progress()
        with bar:
            records = run_compare(scenario, names, out_dir, gain_models, plant, duration,
                                  overwrite, formats, update, export_every, inputs=inputs)
    out.print(_study_table(records))
    out.print(f"wrote {out_dir} (report: {out_dir / 'report.html'})")


def _resume_check(ctx: typer.Context, kind: str, resume: Path, values: dict) -> None:
    """Options typed beside --resume must agree with the job (experiments/resume_args.py)."""
    from quadrobust.experiments.resume_args import check_agreement

    typed = G.given_options(ctx)
    check_agreement(kind, resume, {k: v() for k, v in values.items() if k in typed})


@app.command()
def montecarlo(
    ctx: typer.Context,
    scenario: Annotated[str | None, typer.Argument(
        help="built-in scenario name or scenario TOML path (not with --resume)")] = None,
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    runs: Annotated[int, typer.Option(help="number of sampled plants")] = 100,
    seed: Annotated[int, typer.Option(help="root seed; per-run seeds are spawned from it")] = 0,
    study: Annotated[str | None, typer.Option(help="study TOML file (what varies and how)")] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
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
) -> None:
    """Monte Carlo robustness study: sampled plants, common random numbers, statistics."""
    from quadrobust.analysis.study_config import check_physical, load_study
    from quadrobust.experiments.montecarlo import run_montecarlo
    from quadrobust.experiments.study import parse_controllers, parse_gains
    from quadrobust.io.tables import require_parquet
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        _plugins(plugin)
        G.threads(threads)
        if resume is not None:
            _resume_check(ctx, "montecarlo", resume, {
                "scenario": lambda: scenario, "duration": lambda: duration,
                "controllers": lambda: parse_controllers(controllers), "runs": lambda: runs,
                "seed": lambda: seed, "chunk": lambda: chunk, "parquet": lambda: parquet,
                "study": lambda: load_study(study).model_dump(), "overwrite": lambda: overwrite,
                "gains": lambda: {c: g.model_dump() for c, g in parse_gains(
                    gains, _job_controllers(resume)).items()},
                "out_dir": lambda: out_dir})
            return lambda update: run_montecarlo(None, [], 0, 0, None, "", resume,
                                                 threads=threads, progress=update, resume=True)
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
        loaded = load_scenario(scenario, duration=duration)
        st = load_study(study)
        check_physical(st, loaded.vehicle, study or "study")
        inputs = G.input_files(scenario, study, gains, plugin)
        return lambda update: run_montecarlo(
            loaded, names, runs, seed, st, study or "study", out_dir, overwrite, threads,
            chunk=chunk, progress=update, command=_command(), gains=gain_models,
            parquet=parquet, inputs=inputs)

    t0 = time.perf_counter()
    rows, summary = _job(target, prepare)
    out_dir = target
    names = list(dict.fromkeys(r["controller"] for r in rows))
    runs = len(rows) // max(len(names), 1)
    elapsed = time.perf_counter() - t0
    table = Table(title=f"Monte Carlo: {runs} plants x {len(names)} controllers "
                  "(statistics over the completed runs)")
    for col in ("controller", "completed", "diverged", "metric", "mean", "median", "p95",
                "CVaR10", "failure rate"):
        table.add_column(col)
    for r in summary:
        if r["metric"] in ("rmse_pos", "tv_u_m", "peak_omega"):
            table.add_row(r["controller"], str(r["completed"]), str(r["diverged"]),
                          r["metric"], *(f"{r[k]:.4g}" for k in ("mean", "median", "p95",
                                                                 "cvar10")),
                          f"{r['failure_rate']:.1%}")
    out.print(table)
    diverged = sum(r["status"] != "ok" for r in rows)
    out.print(f"wrote {out_dir} ({len(rows)} runs in {elapsed:.1f} s; {diverged} diverged)")


def _job_controllers(resume: Path) -> list[str]:
    from quadrobust.experiments.resume_args import recorded_job

    names = recorded_job(resume).get("controllers")
    return [str(n) for n in names] if isinstance(names, list) else []


@app.command()
def sweep(
    ctx: typer.Context,
    scenario: Annotated[str | None, typer.Argument(
        help="built-in scenario name or scenario TOML path (not with --resume)")] = None,
    param: Annotated[list[str] | None, typer.Option(help="NAME=START:STOP:N (one or two)")] = None,
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    metric: Annotated[str, typer.Option(help="metric mapped in the figures")] = "rmse_pos",
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    threads: Annotated[int | None, typer.Option(help="Numba threads (default: all)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-sweep"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted sweep whose output folder this is; any other option "
             "given with it must agree with the sweep")] = None,
    parquet: ParquetFlag = False,
) -> None:
    """Grid over one or two parameters (vehicle, disturbance_scale, x0_<state>, gains.<name>)."""
    from quadrobust.experiments.montecarlo import parse_axis, run_sweep, sweep_plan
    from quadrobust.experiments.study import parse_controllers
    from quadrobust.io.tables import require_parquet
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        G.threads(threads)
        if resume is not None:
            _resume_check(ctx, "sweep", resume, {
                "scenario": lambda: scenario, "duration": lambda: duration,
                "controllers": lambda: parse_controllers(controllers),
                "param": lambda: [(n, [float(x) for x in v]) for n, v in
                                  (parse_axis(p) for p in param or [])],
                "metric": lambda: metric, "parquet": lambda: parquet,
                "overwrite": lambda: overwrite, "out_dir": lambda: out_dir})
            return lambda update: run_sweep(None, [], [], metric, resume, threads=threads,
                                            progress=update, resume=True)
        if scenario is None or not param:
            raise ConfigError("SCENARIO", "give a scenario and --param, or --resume DIR")
        names = parse_controllers(controllers)
        axes = [parse_axis(p) for p in param]
        G.positive_duration(duration)
        if parquet:
            require_parquet()
        loaded = load_scenario(scenario, duration=duration)
        sweep_plan(loaded, names, axes)  # validate before anything is written
        inputs = G.input_files(scenario)
        return lambda update: run_sweep(loaded, names, axes, metric, out_dir, overwrite,
                                        threads, update, _command(), parquet=parquet,
                                        inputs=inputs)

    rows = _job(target, prepare)
    out_dir = target
    diverged = sum(r["status"] != "ok" for r in rows)
    out.print(f"wrote {out_dir} ({len(rows)} points; {diverged} diverged)")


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
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-tune"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted tuning whose output folder this is; any other option "
             "given with it must agree with the tuning")] = None,
) -> None:
    """Tune a controller's gains by CMA-ES on a weighted objective; writes a gains file."""
    from quadrobust.analysis.study_config import load_study
    from quadrobust.analysis.tuning import load_objective
    from quadrobust.experiments.study import parse_controllers
    from quadrobust.experiments.tune import check_tune_options, run_tune
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        if resume is not None:
            _resume_check(ctx, "tune", resume, {
                "controller": lambda: controller, "scenario": lambda: list(scenario or []),
                "duration": lambda: duration,
                "objective": lambda: load_objective(objective).model_dump(),
                "budget": lambda: budget, "seed": lambda: seed, "plants": lambda: plants,
                "study": lambda: load_study(study).model_dump(), "popsize": lambda: popsize,
                "overwrite": lambda: overwrite, "out_dir": lambda: out_dir})
            return lambda update: run_tune("", [], load_objective(None), 2, 0, load_study(None),
                                           1, resume, progress=update, resume=True)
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
        loaded = [load_scenario(s, duration=duration) for s in scenario]
        obj = load_objective(objective)
        st = load_study(study) if study else load_study(None)
        inputs = G.input_files(scenario, objective, study)
        return lambda update: run_tune(controller, loaded, obj, budget, seed, st, plants,
                                       out_dir, overwrite, update, _command(), popsize,
                                       inputs=inputs)

    summary = _job(target, prepare)
    out_dir = target
    out.print(f"objective: default gains {summary['objective_default']:.4g} -> tuned "
              f"{summary['objective_tuned']:.4g} ({summary['evaluations']} evaluations)")
    out.print(f"wrote {out_dir / 'tuned_gains.toml'} (use it with --gains)")


@app.command()
def rerun(
    folder: Annotated[Path, typer.Argument(
        help="a results folder written by run, compare, reproduce, montecarlo or sweep")],
    runs: Annotated[int | None, typer.Option(
        help="Monte Carlo and sweep folders: runs (grid points) re-run per controller, spread "
             "evenly over the run ids, the first and last always among them; every run when "
             ">= their number (default 10)")] = None,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
) -> None:
    """Re-run a results folder from what it holds and compare every numeric artefact with the
    fresh numbers, bit for bit: time series (CSV, NetCDF, .mat), metrics, statuses, tables,
    summaries, Parquet, MANIFEST.json. One line per file, then the verdict. Exit 0 identical,
    1 differs, 3 not fully checked (a file unreadable, missing or unknown), 2 bad input.
    Figures and reports are not compared."""
    from quadrobust.experiments.rerun import DEFAULT_RUNS, check

    with G.guard():
        _plugins(plugin)
        if runs is not None:
            G.whole("--runs", runs, 1, G.MAX_RUNS)
        bar, update = _progress()
        with bar:
            report = check(folder, DEFAULT_RUNS if runs is None else runs, progress=update)
    for line in report.lines():
        out.print(line, soft_wrap=True, highlight=False)
    if report.code:
        raise typer.Exit(report.code)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
