"""Commands on one run: run, rerun, and the listings (scenarios, show, controllers)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.text import Text

from quadrobust.cli import guard as G
from quadrobust.cli.common import (
    PLANT_HELP,
    PLUGIN_HELP,
    app,
    command_line,
    formats_option,
    plant_overrides,
    plugins,
    progress_bar,
)
from quadrobust.cli.guard import err, out
from quadrobust.cli.tables import fit_table


def _metrics_table(rows: list[tuple[str, str, str, dict[str, float]]]):
    headers = ["scenario", "controller", "status", "RMSE x [m]", "RMSE y [m]", "RMSE z [m]",
               "RMSE psi [rad]", "RMSE 3D [m]", "TV u_m [N]", "peak Omega [rad/s]",
               "infeasible [s]"]
    cells = [[*map(G.printable, (scen, ctrl, status)), *(f"{m[k]:.4g}" for k in (
        "rmse_x", "rmse_y", "rmse_z", "rmse_psi", "rmse_pos", "tv_u_m", "peak_omega",
        "infeasible_time"))] for scen, ctrl, status, m in rows]
    return fit_table("Whole-run metrics", headers, cells, keys=2)


DEFAULT_LOG_EVERY = 10  # `run` logs one control sample in 10 unless --log-every says


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="built-in scenario name or scenario TOML path")],
    controller: Annotated[str, typer.Option("--controller", "-c", help="registered controller")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder (must not exist)")],
    gains: Annotated[str | None, typer.Option(help="gains TOML file (overrides defaults)")] = None,
    vehicle: Annotated[str | None, typer.Option(help="plant vehicle preset or file")] = None,
    plant_model: Annotated[str | None, typer.Option("--plant", help=PLANT_HELP)] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    log_every: Annotated[int | None, typer.Option(help=(
        "log one control sample in N (default 10: 100 Hz at the 1 kHz control rate; "
        "scenario1's 80 s write an 8.3 MB timeseries.csv, 83 MB with --log-every 1). The "
        "metrics are accumulated at every control sample whatever N; a run of fewer than "
        "10 samples logs every one by default"))] = None,
    fmt: Annotated[str, typer.Option("--format", help="csv,netcdf,mat (comma-separated)")] = "csv",
    overwrite: Annotated[bool, typer.Option(
        help="replace an existing output folder that quadrobust wrote (never any other)")] = False,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
) -> None:
    """Fly one controller through one scenario and write its results folder."""
    from quadrobust.control.contract import get_controller
    from quadrobust.engine.simulate import simulate
    from quadrobust.io.folder import check_target, output_lock
    from quadrobust.io.run_folder import write_run
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import load_scenario

    with G.guard(out_dir):
        plugins(plugin)
        if log_every is not None:
            G.whole("--log-every", log_every, 1, G.MAX_EVERY)
        G.positive_duration(duration)
        formats = formats_option(fmt)
        loaded = load_scenario(scenario, duration=duration, overrides=plant_overrides(plant_model))
        n_steps = max(1, loaded.config.simulation.n_steps)
        if log_every is None:  # the default: 100 Hz at a 1 kHz control rate
            log_every = DEFAULT_LOG_EVERY if n_steps >= DEFAULT_LOG_EVERY else 1
        G.whole("--log-every", log_every, 1, n_steps)
        ctrl = get_controller(controller)
        gain_model = ctrl.load_gains(gains) if gains and ctrl.load_gains else gains
        plant = load_vehicle(vehicle, source="--vehicle") if vehicle else None
        inputs = G.input_files(scenario, gains, vehicle, plugin, *G.scenario_inputs(loaded))
        check_target(out_dir, overwrite, inputs)
        with output_lock(out_dir):  # one writer per output, from the run to its publication
            t0 = time.perf_counter()
            result = simulate(loaded, ctrl, gain_model, plant=plant, log_every=log_every)
            elapsed = time.perf_counter() - t0
            write_run(result, out_dir, formats, overwrite, command_line(), inputs=inputs,
                      locked=True)
        out.print(_metrics_table([(result.scenario, result.controller, result.status,
                                   result.metrics)]))
        out.print(f"wrote {G.printable(out_dir)} ({elapsed:.2f} s simulation)")
        infeasible = result.metrics["infeasible_time"]
        if infeasible > 0.0:
            err.print(Text("warning: ", style="bold yellow") + Text(
                f"the controller commanded infeasible rotor speeds (Omega^2 < 0 or beyond the "
                f"vehicle's limits) for {infeasible:.3g} s of the run "
                f"({result.metrics['negative_omega_sq_time']:.3g} s with Omega^2 < 0); see "
                "infeasible_time in metrics.json"))
    if not result.ok:
        err.print(Text("run diverged: ", style="bold red") + Text(G.printable(result.status)))
        raise typer.Exit(G.EXIT_DIVERGED)


@app.command()
def scenarios() -> None:
    """List the built-in scenarios."""
    from quadrobust.scenario.config import builtin_scenarios, load_scenario

    rows = []
    for name in builtin_scenarios():
        s = load_scenario(name)
        rows.append([name, f"{s.config.simulation.duration:g}", s.config.scenario.title])
    out.print(fit_table("Built-in scenarios", ["name", "duration [s]", "title"], rows))


@app.command()
def show(name: Annotated[str, typer.Argument(help="built-in scenario name or path")]) -> None:
    """Print a scenario fully resolved (every default filled in), with units as comments and its
    vehicle as comments: the output loads back as the same scenario."""
    from quadrobust.io import tomlw
    from quadrobust.io.config_units import scenario_unit
    from quadrobust.scenario.config import load_scenario

    with G.guard():
        s = load_scenario(name)
    typer.echo(tomlw.dumps(s.resolved(), comment=scenario_unit))
    vehicle = tomlw.dumps({"vehicle": s.vehicle.resolved()}, comment=scenario_unit)
    typer.echo("# the resolved vehicle (from [scenario] vehicle and [vehicle_overrides]):\n"
               + "\n".join(f"# {line}" if line else "#" for line in vehicle.splitlines()))


@app.command()
def controllers() -> None:
    """List the registered controllers."""
    from quadrobust.control.contract import controller_names, get_controller

    rows = [[name, get_controller(name).title] for name in controller_names()]
    out.print(fit_table("Registered controllers", ["name", "title"], rows))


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
        plugins(plugin)
        if runs is not None:
            G.whole("--runs", runs, 1, G.MAX_RUNS)
        bar, update = progress_bar()
        with bar:
            report = check(folder, DEFAULT_RUNS if runs is None else runs, progress=update)
    for line in report.lines():
        out.print(G.printable(line), soft_wrap=True, highlight=False)
    if report.code:
        raise typer.Exit(report.code)
