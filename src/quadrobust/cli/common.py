"""What the commands share: the Typer app, option texts, plugins, progress, resumable jobs."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from quadrobust.cli import guard as G
from quadrobust.cli.guard import err
from quadrobust.errors import ConfigError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Design, compare and stress-test robust trajectory-tracking controllers for "
                       "quadrotors.")


def _version(value: bool) -> None:
    if value:
        import platform

        import numba
        import numpy

        from quadrobust import __version__

        typer.echo(f"quadrobust {__version__} (Python {platform.python_version()}, NumPy "
                   f"{numpy.__version__}, Numba {numba.__version__})")
        raise typer.Exit()


@app.callback()
def _options(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="print the version (and those of Python, NumPy, Numba) and exit")] = False) -> None:
    """Design, compare and stress-test robust trajectory-tracking controllers for quadrotors."""

def plugins(paths: list[str] | None) -> None:
    from quadrobust.control.contract import load_plugin

    for p in paths or []:
        load_plugin(p)


PLUGIN_HELP = ("Python file registering a controller of your own (repeatable). It is imported "
               "and RUNS AS PYTHON CODE with your permissions: load only files you trust")
ParquetFlag = Annotated[bool, typer.Option(
    help="also write the per-run table as Parquet (needs the parquet extra: pyarrow)")]


def command_line(portable: bool = False) -> str:
    """The command as typed; `portable`: without the options that say only where and how a
    job runs (--cluster, --threads, --chunk, --out, --overwrite), which never change a result,
    so a study's folder is the same on any cluster (cluster/spec.py)."""
    from quadrobust.cluster.spec import strip_cluster_option

    words = sys.argv[1:]
    return "quadrobust " + shlex.join(strip_cluster_option(words) if portable else words)


CLUSTER_HELP = ("run the batches on a Dask cluster: local:N (N worker processes here), "
                "tcp://HOST:PORT (a running scheduler) or a cluster TOML file (SLURM/PBS, "
                "docs/cluster.md); needs the cluster extra. Results are the same as without it")
ClusterOption = Annotated[str | None, typer.Option(help=CLUSTER_HELP)]


def job(out_dir: Path, prepare, cluster: str | None = None, threads: int | None = None,
        plugin_files: list[str] | None = None):
    """Run a resumable job: prepare() validates everything (raising before anything is written)
    and returns work(progress, executor) -> result, which runs under a progress bar, on the
    cluster --cluster names or in this process. Ctrl-C and SIGTERM end it with a message saying
    what was kept; bad input, and a cluster that cannot be started or reached, exit 2."""
    with G.guard(out_dir, resumable=True):
        connect = executor(cluster, threads, plugin_files)
        work = prepare()
        with connect() as run_on:
            bar, update = progress_bar()
            with bar:
                return work(update, run_on)


def executor(cluster: str | None, threads: int | None, plugin_files: list[str] | None):
    """--cluster checked now (before the inputs are read); the returned function opens the
    executor (cluster/connect.py): called after the inputs are checked and before the job
    writes anything."""
    from quadrobust.cluster.connect import open_executor
    from quadrobust.cluster.spec import parse_cluster

    spec = parse_cluster(cluster)
    if spec is not None and threads is not None:
        raise ConfigError("--threads", "sets this process's Numba threads; with --cluster each "
                          "worker uses its own (its Dask threads): leave --threads out")
    return lambda: open_executor(spec, threads, tuple(plugin_files or ()))


def formats_option(text: str) -> tuple[str, ...]:
    from quadrobust.io.writers import FORMATS

    fmts = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ConfigError("--format", f"unknown format {bad or text!r}; choose from "
                          f"{', '.join(FORMATS)} (comma-separated)")
    if len(set(fmts)) != len(fmts):
        raise ConfigError("--format", f"a format is named twice: {text!r}")
    return fmts


def kernels_compiled() -> bool:
    """Whether Numba's cache holds the engine's kernel (kernel_cache.py: where it may be)."""
    from quadrobust.kernel_cache import PACKAGE_ROOT, cache_locations

    return any(any((place / "engine" / "__pycache__").glob("kernel.simulate_one-*.nbi"))
               for place in cache_locations(PACKAGE_ROOT))


def lane_forms_compiled() -> bool:
    """Whether Numba's cache holds the lane plant (engine/lanes.py compiles the lane forms at
    the first lane batch, not at import; design-notes 55)."""
    from quadrobust.kernel_cache import PACKAGE_ROOT, cache_locations

    return any(any((place / "model" / "plants" / "__pycache__").glob(
        "chapter_lanes.advance_lanes-*.nbi")) for place in cache_locations(PACKAGE_ROOT))


BATCH_COMMANDS = {"montecarlo", "sweep", "tune", "league"}


def compile_notice(command: str = "") -> None:
    """Say so before the first run compiles the kernels: minutes of silence otherwise, piped
    output included. A command that flies batches also says when its first lane batch will
    compile the lane forms."""
    if not kernels_compiled():
        err.print("quadrobust: compiling the simulation kernels (once after an install or an "
                  "upgrade; about 1 minute on 2 cores) ...", highlight=False)
    if command in BATCH_COMMANDS and not lane_forms_compiled():
        err.print("quadrobust: the first lane batch compiles the lane forms (once after an "
                  "install or an upgrade; about 1 minute, and half a minute for each further "
                  "controller) ...", highlight=False)


PHASES = ("runs", "analysis", "tables", "figures", "report", "frames", "flights", "tuning")


def _phase(what: str, current: str) -> str:
    word = what.split(":", 1)[0].strip() if ":" in what else ""
    return word if word in PHASES else current


class PlainProgress:
    """Progress for output that is not a terminal (a log file, a pipe, CI): a plain line when a
    phase starts, every `every` seconds and when a phase ends, with elapsed and remaining time."""

    def __init__(self, every: float = 10.0, clock=None):
        import time

        self.clock = clock or time.monotonic
        self.every = every
        self.t0 = self.clock()
        self.phase = "runs"
        self.phase_t0 = self.t0
        self.last = -1e300

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, done: int, total: int, what: str) -> None:
        now = self.clock()
        phase = _phase(what, self.phase)
        start = phase != self.phase
        if start:
            self.phase, self.phase_t0 = phase, now
        if not (start or done >= total or now - self.last >= self.every):
            return
        self.last = now
        spent = now - self.phase_t0
        eta = (f", about {spent / done * (total - done):.0f} s left" if 0 < done < total
               else "")
        err.print(f"[{now - self.t0:7.1f} s] {what} ({done}/{total}{eta})", highlight=False,
                  soft_wrap=True)


def progress_bar():
    """(context, update(done, total, what)): a bar with elapsed and remaining time on a
    terminal, plain periodic lines otherwise. A `what` that starts with a phase word ("figures:
    ...") starts that phase: the count and the time remaining restart."""
    if not err.is_terminal:
        plain = PlainProgress()
        return plain, plain.update
    return _rich_bar()


def _rich_bar():
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=err,
                   transient=True)
    task = bar.add_task("runs", total=1)
    phase = ["runs"]

    def update(done: int, total: int, what: str) -> None:
        now = _phase(what, phase[0])
        if now != phase[0]:  # a new phase: its own count, and its own rate for the ETA
            phase[0] = now
            bar.reset(task, total=total, completed=done, description=what)
        else:
            bar.update(task, completed=done, total=total, description=what)

    return bar, update


OVERWRITE_HELP = "replace an existing output folder that quadrobust wrote (never any other)"


def resume_check(ctx: typer.Context, kind: str, resume: Path, values: dict) -> None:
    """Options typed beside --resume must agree with the job (experiments/resume_args.py)."""
    from quadrobust.experiments.resume_args import check_agreement

    typed = G.given_options(ctx)
    check_agreement(kind, resume, {k: v() for k, v in values.items() if k in typed})


def job_controllers(resume: Path) -> list[str]:
    from quadrobust.experiments.resume_args import recorded_job

    names = recorded_job(resume).get("controllers")
    return [str(n) for n in names] if isinstance(names, list) else []


PLANT_HELP = ("plant model: chapter (the chapter's Euler-angle equations) or rigid_body "
              "(Newton-Euler with a unit quaternion); default: the scenario's [plant] model")


def plant_overrides(name: str | None) -> dict:
    """The scenario override that selects --plant (checked against the registered plants)."""
    if name is None:
        return {}
    from quadrobust.model.parts import get_plant

    get_plant(name, "--plant")
    return {"plant": {"model": name}}
