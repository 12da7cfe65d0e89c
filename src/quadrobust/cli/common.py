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
                  help="Robust trajectory-tracking control of quadrotors: BsC, SMC, PIDSMC.")

def plugins(paths: list[str] | None) -> None:
    from quadrobust.control.contract import load_plugin

    for p in paths or []:
        load_plugin(p)


PLUGIN_HELP = ("Python file registering a controller of your own (repeatable). It is imported "
               "and RUNS AS PYTHON CODE with your permissions: load only files you trust")
ParquetFlag = Annotated[bool, typer.Option(
    help="also write the per-run table as Parquet (needs the parquet extra: pyarrow)")]


def command_line() -> str:
    return "quadrobust " + shlex.join(sys.argv[1:])


def job(out_dir: Path, prepare):
    """Run a resumable job: prepare() validates everything (raising before anything is written)
    and returns work(progress) -> result, which runs under a progress bar. Ctrl-C and SIGTERM
    end it with a message saying what was kept; bad input exits 2."""
    with G.guard(out_dir, resumable=True):
        work = prepare()
        bar, update = progress_bar()
        with bar:
            return work(update)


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


def progress_bar():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), console=err, transient=True)
    task = bar.add_task("runs", total=1)

    def update(done: int, total: int, what: str) -> None:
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
