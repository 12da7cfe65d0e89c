"""`league`: every controller through the versioned suite, scored and ranked."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from quadrobust.cli import guard as G
from quadrobust.cli.common import (
    OVERWRITE_HELP,
    PLUGIN_HELP,
    ClusterOption,
    app,
    command_line,
    executor,
    plugins,
    progress_bar,
)
from quadrobust.cli.guard import out
from quadrobust.cli.tables import fit_table


@app.command()
def league(
    controllers: Annotated[str, typer.Option(
        help="'all' (every registered feedback controller) or a comma-separated list")] = "all",
    tuned: Annotated[bool, typer.Option(
        help="tune every controller first, with the same budget, objective and seed "
             "(the suite's [tuning]); tuned gains are cached in OUT/tuned")] = False,
    runs: Annotated[int | None, typer.Option(
        help="runs of each Monte Carlo entry (default: the suite's)")] = None,
    budget: Annotated[int | None, typer.Option(
        help="tuning evaluations per controller (default: the suite's)")] = None,
    suite: Annotated[str | None, typer.Option(
        help="a suite TOML file (default: the one that ships, league/suite.toml)")] = None,
    threads: Annotated[int | None, typer.Option(help="Numba threads of the batches")] = None,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "quadrobust-league"),
    overwrite: Annotated[bool, typer.Option(help=OVERWRITE_HELP)] = False,
    plugin: Annotated[list[str] | None, typer.Option(help=PLUGIN_HELP)] = None,
    cluster: ClusterOption = None,
) -> None:
    """Fly every chosen controller through the league's suite, score it on the stated metrics,
    rank per entry and overall, and write league.csv, league.json and the report."""
    from quadrobust.errors import ConfigError
    from quadrobust.io.folder import check_target
    from quadrobust.league.job import league_controllers, run_league
    from quadrobust.league.suite import load_suite, suite_inputs

    with G.guard(out_dir):
        connect = executor(cluster, threads, plugin)
        plugins(plugin)
        names = league_controllers(controllers)
        if runs is not None:
            G.whole("--runs", runs, 1, 100_000)
        if budget is not None:
            if not tuned:
                raise ConfigError("--budget", "sets the tuning budget: it needs --tuned")
            G.whole("--budget", budget, 2, 10_000_000)
        threads = G.threads(threads)
        parsed, _ = load_suite(suite)
        inputs = G.input_files(suite, *suite_inputs(parsed)) if suite else \
            G.input_files(*suite_inputs(parsed))
        check_target(out_dir, overwrite, inputs)
        t0 = time.perf_counter()
        with connect() as run_on:
            bar, update = progress_bar()
            with bar:
                summary = run_league(out_dir, names, tuned=tuned, runs=runs, suite_path=suite,
                                     overwrite=overwrite, budget=budget, progress=update,
                                     threads=threads, inputs=inputs,
                                     command=command_line(portable=True), executor=run_on)
        rows = []
        for r in summary["ranking"]:
            share = summary["sensitivity"].get("first_share", {}).get(r["controller"])
            rows.append([str(r["place"]), G.printable(r["controller"]), f"{r['score']:.3f}",
                         "-" if share is None else f"{100 * share:.0f} %"])
        out.print(fit_table(f"League {G.printable(summary['suite']['name'])} v"
                            f"{summary['suite']['version']} ({'tuned' if tuned else 'default'} "
                            "gains)", ["place", "controller", "score", "first places"], rows,
                            keys=2))
        out.print(f"wrote {G.printable(out_dir)} (report: {G.printable(out_dir / 'report.html')}) in "
                  f"{time.perf_counter() - t0:.1f} s")
