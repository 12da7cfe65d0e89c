"""The command line: parse, call the library, print, exit codes (0 ok, 1 diverged, 2 bad input)."""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from quadrobust.errors import ConfigError, OutputExistsError, QuadrobustError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Robust trajectory-tracking control of quadrotors: BsC, SMC, PIDSMC.")
# markup off: messages carry paths, TOML table names and extras like "quadrobust[parquet]"
out = Console(width=None if sys.stdout.isatty() else 150, markup=False)
err = Console(stderr=True, markup=False)

EXIT_DIVERGED = 1
EXIT_BAD_INPUT = 2


def _fail(exc: Exception) -> None:
    err.print(Text("error: ", style="bold red") + Text(str(exc)), highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_BAD_INPUT)


EXIT_INTERRUPTED = 130


def _install_sigterm() -> None:
    """SIGTERM ends a job like Ctrl-C: finished chunks are kept for --resume."""
    import signal

    def handler(signum, frame):  # noqa: ARG001
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def _interrupted(out_dir: Path) -> None:
    from quadrobust.io.resumable import partial_folder

    part = partial_folder(out_dir)
    kept = len(list((part / "chunks").glob("*.json"))) if (part / "chunks").is_dir() else 0
    err.print(f"interrupted: {kept} finished chunk(s) kept in {part}; continue with "
              f"--resume {out_dir}")
    raise typer.Exit(EXIT_INTERRUPTED)


def _plugins(paths: list[str] | None) -> None:
    from quadrobust.control.contract import load_plugin

    for p in paths or []:
        load_plugin(p)


PLUGIN_HELP = "Python file registering a controller of your own (repeatable)"
ParquetFlag = Annotated[bool, typer.Option(
    help="also write the per-run table as Parquet (needs the parquet extra: pyarrow)")]


def _job(out_dir: Path, prepare):
    """Run a resumable job: prepare() validates everything (raising before anything is written)
    and returns work(progress) -> result, which runs under a progress bar. Ctrl-C and SIGTERM
    end it with a message saying what was kept; bad input exits 2."""
    try:
        _install_sigterm()
        work = prepare()
        bar, update = _progress()
        with bar:
            return work(update)
    except KeyboardInterrupt:
        _interrupted(out_dir)
    except (QuadrobustError, OutputExistsError) as exc:
        _fail(exc)


def _at_least_one(option: str, value: int) -> None:
    if value < 1:
        raise ConfigError(option, f"must be a whole number >= 1, got {value}")


def _formats(text: str) -> tuple[str, ...]:
    from quadrobust.io.writers import FORMATS

    fmts = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ConfigError("--format", f"unknown format {bad or text!r}; choose from "
                          f"{', '.join(FORMATS)} (comma-separated)")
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
    overwrite: Annotated[bool, typer.Option(help="replace an existing output folder")] = False,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
) -> None:
    """Fly one controller through one scenario and write its results folder."""
    from quadrobust.engine.simulate import simulate
    from quadrobust.io.folder import check_target
    from quadrobust.io.run_folder import write_run
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import load_scenario

    try:
        _plugins(plugin)
        _at_least_one("--log-every", log_every)
        if duration is not None and not duration > 0:
            raise ConfigError("--duration", f"must be positive, got {duration}")
        formats = _formats(fmt)
        check_target(out_dir, overwrite)
        loaded = load_scenario(scenario, duration=duration)
        plant = load_vehicle(vehicle, source="--vehicle") if vehicle else None
        t0 = time.perf_counter()
        result = simulate(loaded, controller, gains, plant=plant, log_every=log_every)
        elapsed = time.perf_counter() - t0
        command = "quadrobust " + shlex.join(sys.argv[1:])
        write_run(result, out_dir, formats, overwrite, command)
    except (QuadrobustError, OutputExistsError) as exc:
        _fail(exc)
        return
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

    try:
        s = load_scenario(name)
    except QuadrobustError as exc:
        _fail(exc)
        return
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


@app.command()
def reproduce(
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-reproduce"),
    overwrite: Annotated[bool, typer.Option(help="replace an existing output folder")] = False,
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
    from quadrobust.experiments.reproduce import run_reproduce
    from quadrobust.io.folder import check_target

    try:
        from quadrobust.experiments.reproduce import CONTROLLERS
        from quadrobust.experiments.study import parse_gains

        formats = _formats(fmt)
        _at_least_one("--export-every", export_every)
        gain_models = parse_gains(gains, CONTROLLERS)
        check_target(out_dir, overwrite)
        bar, update = _progress()
        t0 = time.perf_counter()
        with bar:
            records = run_reproduce(out_dir, overwrite, formats, progress=update,
                                    export_every=export_every, tuned=tuned, gains=gain_models)
    except (QuadrobustError, OutputExistsError) as exc:
        _fail(exc)
        return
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
    overwrite: Annotated[bool, typer.Option(help="replace an existing output folder")] = False,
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

    try:
        _plugins(plugin)
        formats = _formats(fmt)
        _at_least_one("--export-every", export_every)
        if duration is not None and not duration > 0:
            raise ConfigError("--duration", f"must be positive, got {duration}")
        names = parse_controllers(controllers)
        gain_models = parse_gains(gains, names)
        plant = load_vehicle(vehicle, source="--vehicle") if vehicle else None
        load_scenario(scenario, duration=duration)
        check_target(out_dir, overwrite)
        bar, update = _progress()
        with bar:
            records = run_compare(scenario, names, out_dir, gain_models, plant, duration,
                                  overwrite, formats, update, export_every)
    except (QuadrobustError, OutputExistsError) as exc:
        _fail(exc)
        return
    out.print(_study_table(records))
    out.print(f"wrote {out_dir} (report: {out_dir / 'report.html'})")


@app.command()
def montecarlo(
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
    overwrite: Annotated[bool, typer.Option(help="replace an existing output folder")] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted study whose output folder this is")] = None,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
    parquet: ParquetFlag = False,
) -> None:
    """Monte Carlo robustness study: sampled plants, common random numbers, statistics."""
    from quadrobust.analysis.study_config import check_physical, load_study
    from quadrobust.experiments.montecarlo import run_montecarlo
    from quadrobust.experiments.study import parse_controllers, parse_gains
    from quadrobust.io.folder import check_target
    from quadrobust.io.tables import require_parquet
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        _plugins(plugin)
        if resume is not None:
            return lambda update: run_montecarlo(None, [], 0, 0, None, "", resume,
                                                 threads=threads, progress=update, resume=True)
        if scenario is None:
            raise ConfigError("SCENARIO", "give a scenario, or --resume DIR")
        names = parse_controllers(controllers)
        gain_models = parse_gains(gains, names)
        _at_least_one("--runs", runs)
        _at_least_one("--chunk", chunk)
        if threads is not None:
            _at_least_one("--threads", threads)
        if parquet:
            require_parquet()
        loaded = load_scenario(scenario, duration=duration)
        st = load_study(study)
        check_physical(st, loaded.vehicle, study or "study")
        check_target(out_dir, overwrite)
        return lambda update: run_montecarlo(
            loaded, names, runs, seed, st, study or "study", out_dir, overwrite, threads,
            chunk=chunk, progress=update, command="quadrobust " + shlex.join(sys.argv[1:]),
            gains=gain_models, parquet=parquet)

    t0 = time.perf_counter()
    rows, summary = _job(target, prepare)
    out_dir = target
    names = list(dict.fromkeys(r["controller"] for r in rows))
    runs = len(rows) // max(len(names), 1)
    elapsed = time.perf_counter() - t0
    table = Table(title=f"Monte Carlo: {runs} plants x {len(names)} controllers")
    for col in ("controller", "metric", "mean", "median", "p95", "CVaR10", "failure rate"):
        table.add_column(col)
    for r in summary:
        if r["metric"] in ("rmse_pos", "tv_u_m", "peak_omega"):
            table.add_row(r["controller"], r["metric"], *(f"{r[k]:.4g}" for k in (
                "mean", "median", "p95", "cvar10")), f"{r['failure_rate']:.1%}")
    out.print(table)
    diverged = sum(r["status"] != "ok" for r in rows)
    out.print(f"wrote {out_dir} ({len(rows)} runs in {elapsed:.1f} s; {diverged} diverged)")


@app.command()
def sweep(
    scenario: Annotated[str | None, typer.Argument(
        help="built-in scenario name or scenario TOML path (not with --resume)")] = None,
    param: Annotated[list[str] | None, typer.Option(help="NAME=START:STOP:N (one or two)")] = None,
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    metric: Annotated[str, typer.Option(help="metric mapped in the figures")] = "rmse_pos",
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    threads: Annotated[int | None, typer.Option(help="Numba threads (default: all)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-sweep"),
    overwrite: Annotated[bool, typer.Option(help="replace an existing output folder")] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted sweep whose output folder this is")] = None,
    parquet: ParquetFlag = False,
) -> None:
    """Grid over one or two parameters (vehicle, disturbance_scale, x0_<state>, gains.<name>)."""
    from quadrobust.experiments.montecarlo import parse_axis, run_sweep, sweep_plan
    from quadrobust.experiments.study import parse_controllers
    from quadrobust.io.folder import check_target
    from quadrobust.io.tables import require_parquet
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        if resume is not None:
            return lambda update: run_sweep(None, [], [], metric, resume, threads=threads,
                                            progress=update, resume=True)
        if scenario is None or not param:
            raise ConfigError("SCENARIO", "give a scenario and --param, or --resume DIR")
        names = parse_controllers(controllers)
        axes = [parse_axis(p) for p in param]
        if parquet:
            require_parquet()
        loaded = load_scenario(scenario, duration=duration)
        sweep_plan(loaded, names, axes)  # validate before anything is written
        check_target(out_dir, overwrite)
        return lambda update: run_sweep(loaded, names, axes, metric, out_dir, overwrite,
                                        threads, update, "quadrobust " + shlex.join(sys.argv[1:]),
                                        parquet=parquet)

    rows = _job(target, prepare)
    out_dir = target
    diverged = sum(r["status"] != "ok" for r in rows)
    out.print(f"wrote {out_dir} ({len(rows)} points; {diverged} diverged)")


@app.command()
def tune(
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
    overwrite: Annotated[bool, typer.Option(help="replace an existing output folder")] = False,
    resume: Annotated[Path | None, typer.Option(
        help="continue the interrupted tuning whose output folder this is")] = None,
) -> None:
    """Tune a controller's gains by CMA-ES on a weighted objective; writes a gains file."""
    from quadrobust.analysis.study_config import load_study
    from quadrobust.analysis.tuning import load_objective
    from quadrobust.experiments.study import parse_controllers
    from quadrobust.experiments.tune import run_tune
    from quadrobust.io.folder import check_target
    from quadrobust.scenario.config import load_scenario

    target = resume or out_dir

    def prepare():
        if resume is not None:
            return lambda update: run_tune("", [], load_objective(None), 2, 0, load_study(None),
                                           1, resume, progress=update, resume=True)
        if controller is None or not scenario:
            raise ConfigError("CONTROLLER", "give a controller and --scenario, or --resume DIR")
        parse_controllers(controller)
        _at_least_one("--budget", budget)
        _at_least_one("--plants", plants)
        if popsize is not None:
            _at_least_one("--popsize", popsize)
        loaded = [load_scenario(s, duration=duration) for s in scenario]
        obj = load_objective(objective)
        st = load_study(study) if study else load_study(None)
        if plants == 1 and study:
            raise ConfigError("--study", "a study needs --plants > 1 (robust tuning)")
        check_target(out_dir, overwrite)
        return lambda update: run_tune(controller, loaded, obj, budget, seed, st, plants,
                                       out_dir, overwrite, update,
                                       "quadrobust " + shlex.join(sys.argv[1:]), popsize)

    summary = _job(target, prepare)
    out_dir = target
    out.print(f"objective: default gains {summary['objective_default']:.4g} -> tuned "
              f"{summary['objective_tuned']:.4g} ({summary['evaluations']} evaluations)")
    out.print(f"wrote {out_dir / 'tuned_gains.toml'} (use it with --gains)")


@app.command()
def rerun(
    folder: Annotated[Path, typer.Argument(help="a results folder written by `run`")],
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
) -> None:
    """Re-run a results folder from its resolved configuration; exit 0 if bit-identical."""
    from quadrobust.experiments.rerun import rerun as do_rerun

    try:
        _plugins(plugin)
        same, message = do_rerun(folder)
    except QuadrobustError as exc:
        _fail(exc)
        return
    out.print(message)
    if not same:
        raise typer.Exit(EXIT_DIVERGED)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
