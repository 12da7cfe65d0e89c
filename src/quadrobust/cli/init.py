"""`quadrobust init KIND FILE`: commented starting files that load as they are.

The templates ship with the package (templates/*.toml, control/gains/*.toml, examples/*.py), so
a newcomer needs neither the repository nor the docs to write a scenario, a study, a gains file,
a tuning objective, a cluster file or a controller plugin of their own. tests/test_init.py loads
every one with the loader the commands use.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from quadrobust.cli import guard as G
from quadrobust.cli.common import app
from quadrobust.cli.guard import out
from quadrobust.errors import ConfigError
from quadrobust.io.folder import rename_noreplace
from quadrobust.io.new_file import check_name_length, temporary_beside

PACKAGE = Path(__file__).resolve().parents[1]
KINDS = {
    "scenario": ("templates/scenario.toml", "a scenario: reference, disturbances, vehicle, wind"),
    "study": ("templates/study.toml", "a Monte Carlo study: spreads of the vehicle and the state"),
    "gains": ("control/gains/{controller}.toml", "a controller's default gains (--controller)"),
    "objective": ("templates/objective.toml", "a tuning objective: the weights of its terms"),
    "cluster": ("templates/cluster.toml", "a SLURM/PBS/SGE/LSF cluster for --cluster"),
    "plugin": ("examples/pd_controller.py", "a controller of your own: a PD law as a plugin"),
    "python-control": ("examples/python_control_design.py",
                       "a gain designed in python-control, flown as lqr"),
}


def template_path(kind: str, controller: str | None) -> Path:
    """The shipped file behind KIND; bad input names the argument and lists the choices."""
    if kind not in KINDS:
        raise ConfigError("KIND", f"unknown kind {kind!r}; choose from {', '.join(KINDS)}")
    if controller is not None and kind != "gains":
        raise ConfigError("--controller", "only `init gains` takes a controller")
    rel = KINDS[kind][0]
    if kind == "gains":
        shipped = sorted(p.stem for p in (PACKAGE / "control" / "gains").glob("*.toml"))
        name = controller or "bsc"
        if name not in shipped:
            raise ConfigError("--controller", f"no shipped gains file for {name!r}; built-in "
                              f"controllers with one: {', '.join(shipped)}")
        rel = rel.format(controller=name)
    return PACKAGE / rel


def _shown(path: Path) -> str:
    """A file name for a message: newlines and control characters escaped, so a name cannot
    fake a line of output or drive the terminal."""
    return G.printable(str(path).replace("\n", "\\n"))


def check_destination(path: Path, overwrite: bool, source: Path | None = None) -> None:
    shown = _shown(path)
    check_name_length(path, "FILE", shown)
    if not path.name or path.is_dir():
        raise ConfigError("FILE", f"{shown} is a folder; give a file name")
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise ConfigError("FILE", f"{shown} is not a regular file (a symbolic link, a device, "
                          "a pipe ...); it is never replaced, --overwrite or not")
    if path.exists() and not overwrite:
        raise ConfigError("FILE", f"{shown} exists; choose another name or pass --overwrite")
    if not path.parent.is_dir():
        raise ConfigError("FILE", f"the folder {_shown(path.parent)} does not exist")
    if source is not None and path.exists():
        try:
            same = path.samefile(source)
        except OSError:
            same = False
        if same:
            raise ConfigError("FILE", f"{shown} is the template shipped in the package; "
                              "write the copy elsewhere")


def write_template(source: Path, path: Path, overwrite: bool = False) -> None:
    """Written beside the destination under a fresh hidden name, then moved to FILE: without
    --overwrite by a rename that never replaces (a file that appeared meanwhile is left as it
    is), with it by a rename over the file checked again just before. Never a half file,
    never a temporary file left."""
    tmp = temporary_beside(path, ".quadrobust-init-", ".tmp", source.read_bytes())
    try:
        if overwrite:
            check_destination(path, overwrite=True, source=source)  # again, just before
            os.replace(tmp, path)
        else:
            try:
                rename_noreplace(tmp, path)
            except FileExistsError:
                raise ConfigError("FILE", f"{_shown(path)} appeared while the template was "
                                  "written; it was left as it is") from None
    finally:
        tmp.unlink(missing_ok=True)


def _help() -> str:
    return "; ".join(f"{k}: {v[1]}" for k, v in KINDS.items())


@app.command()
def init(
    kind: Annotated[str, typer.Argument(help=_help())],
    file: Annotated[Path, typer.Argument(help="the file to write (must not exist)")],
    controller: Annotated[str | None, typer.Option(
        help="init gains: the built-in controller whose default gains to copy (default bsc)")] = None,
    overwrite: Annotated[bool, typer.Option(help="replace FILE if it is a regular file")] = False,
) -> None:
    """Write a commented template to edit: scenario, study, gains, objective, cluster, plugin or
    python-control. Every template loads as it is."""
    with G.guard():
        source = template_path(kind, controller)
        check_destination(file, overwrite, source)
        write_template(source, file, overwrite)
    what = f"the default gains of {controller or 'bsc'}" if kind == "gains" else KINDS[kind][1]
    out.print(f"wrote {_shown(file)} ({what})", highlight=False)
