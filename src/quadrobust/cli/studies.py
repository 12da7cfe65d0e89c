"""`reproduce` and `compare`: sets of runs with figures, tables and the report."""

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
    app,
    formats_option,
    plant_overrides,
    plugins,
    progress_bar,
)
from quadrobust.cli.guard import out
from quadrobust.cli.single import DEFAULT_LOG_EVERY
from quadrobust.cli.tables import fit_table
from quadrobust.plots.writer import workers_setting


def _study_table(records):
    headers = ["scenario", "variant", "controller", "status", "3-D RMSE [m]", "RMSE psi [rad]",
               "TV u_m [N]", "CI u_phi [N m]", "peak Omega [rad/s]", "infeasible [s]"]
    rows = [[*(G.printable(r.summary[k]) for k in ("scenario", "variant", "controller", "status")),
             *(f"{r.summary[k]:.4g}" for k in ("rmse_pos", "rmse_psi", "tv_u_m", "ci_u_phi",
                                               "peak_omega", "infeasible_time"))]
            for r in records]
    return fit_table("Summary (whole run)", headers, rows, keys=3)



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
        workers_setting()  # QUADROBUST_FIGURE_WORKERS checked before anything flies
        formats = formats_option(fmt)
        G.whole("--export-every", export_every, 1, G.MAX_EVERY)
        gain_models = parse_gains(gains, CONTROLLERS)
        inputs = G.input_files(gains)
        check_target(out_dir, overwrite, inputs)
        bar, update = progress_bar()
        t0 = time.perf_counter()
        with bar:
            records = run_reproduce(out_dir, overwrite, formats, progress=update,
                                    export_every=export_every, tuned=tuned, gains=gain_models,
                                    inputs=inputs)
        out.print(_study_table(records))
        out.print(f"wrote {G.printable(out_dir)} (report: {out_dir / 'report.html'}) in "
                  f"{time.perf_counter() - t0:.1f} s")


@app.command()
def compare(
    scenario: Annotated[str, typer.Argument(help="built-in scenario name or scenario TOML path")],
    controllers: Annotated[str, typer.Option(help="comma-separated controllers")] = "bsc,smc,pidsmc",
    gains: Annotated[list[str] | None, typer.Option(
        help="CONTROLLER=FILE gains override (repeatable)")] = None,
    vehicle: Annotated[str | None, typer.Option(help="plant vehicle preset or file")] = None,
    plant_model: Annotated[str | None, typer.Option("--plant", help=PLANT_HELP)] = None,
    duration: Annotated[float | None, typer.Option(help="override the duration (s)")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-compare"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    fmt: Annotated[str, typer.Option("--format", help="csv,netcdf,mat")] = "csv",
    export_every: Annotated[int | None, typer.Option(
        help="write every N-th 1 ms sample of each run's time series (metrics and figures use "
             "all; the default 10 writes 8.3 MB of CSV per 80 s run, 1 writes 83 MB; a run of "
             "fewer than 10 samples writes every one)")] = None,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
    measured: Annotated[bool, typer.Option(
        help="with \\[sensors]: a figure per controller of the true and measured signals")] = False,
    figures: Annotated[bool, typer.Option(
        help="write the figures (--no-figures: the runs, tables, metrics and report "
             "only)")] = True,
) -> None:
    """Compare controllers on one scenario: runs, figures, metrics and report."""
    from quadrobust.errors import ConfigError
    from quadrobust.experiments.reproduce import run_compare
    from quadrobust.experiments.study import parse_controllers, parse_gains
    from quadrobust.io.folder import check_target
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.compile import compile_scenario
    from quadrobust.scenario.config import load_scenario

    with G.guard(out_dir):
        workers_setting()  # QUADROBUST_FIGURE_WORKERS checked before anything flies
        plugins(plugin)
        formats = formats_option(fmt)
        if export_every is not None:
            G.whole("--export-every", export_every, 1, G.MAX_EVERY)
        G.positive_duration(duration)
        names = parse_controllers(controllers)
        gain_models = parse_gains(gains, names)
        plant = load_vehicle(vehicle, source="--vehicle") if vehicle else None
        overrides = plant_overrides(plant_model)
        loaded = load_scenario(scenario, duration=duration, overrides=overrides)
        n_steps = max(1, loaded.config.simulation.n_steps)
        if export_every is None:  # as `run`: every 10th sample, or all of a shorter run
            export_every = DEFAULT_LOG_EVERY if n_steps >= DEFAULT_LOG_EVERY else 1
        G.whole("--export-every", export_every, 1, n_steps)
        inputs = G.input_files(scenario, gains, vehicle, plugin, *G.scenario_inputs(loaded))
        if measured and not figures:
            raise ConfigError("--measured", "asks for a figure of the measured signals; "
                              "expected it without --no-figures")
        check_target(out_dir, overwrite, inputs)
        if measured and not compile_scenario(loaded).weather.sensing_on:
            out.print("note: --measured: the scenario's sensors are perfect (no [sensors] "
                      "settings), so the controllers see the true state; no measured figure")
        bar, update = progress_bar()
        with bar:
            records = run_compare(scenario, names, out_dir, gain_models, plant, duration,
                                  overwrite, formats, update, export_every, inputs=inputs,
                                  overrides=overrides, measured=measured,
                                  with_figures=figures)
        out.print(_study_table(records))
        out.print(f"wrote {G.printable(out_dir)} (report: {out_dir / 'report.html'})")
