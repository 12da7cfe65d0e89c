"""What every command shares: exit codes, the guard that turns errors and signals into them,
and the checks of command-line values (all made before anything is written).

Exit codes (README, docs/reliability.md):
  0   success
  1   a single run diverged (`run`), or a re-run differs (`rerun`)
  2   bad input or a refused output: the message names the file, key or option; nothing written
  3   `rerun`: the folder could not be checked fully
  74  an output could not be written (disk full, permission denied): nothing was published
  75  the output appeared while the job ran: the result was kept beside it, under a named folder
  130 interrupted by Ctrl-C (SIGINT); 143 stopped by SIGTERM
"""

from __future__ import annotations

import contextlib
import signal
import sys
import unicodedata
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.text import Text

from quadrobust.errors import ConfigError, PublishError, QuadrobustError
from quadrobust.io.folder import PUBLISHED

# markup off: messages carry paths, TOML table names and extras like "quadrobust[parquet]"
out = Console(width=None if sys.stdout.isatty() else 150, markup=False)
err = Console(stderr=True, markup=False)

EXIT_DIVERGED = 1
EXIT_BAD_INPUT = 2
EXIT_NOT_CHECKED = 3
EXIT_WRITE_FAILED = 74
EXIT_PUBLISH_CONFLICT = 75
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

from quadrobust.limits import (  # noqa: E402, F401  (re-exported for the commands)
    MAX_BUDGET,
    MAX_CHUNK,
    MAX_EVERY,
    MAX_PLANTS,
    MAX_RUNS,
    MAX_SEED,
)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Python next runs, so cleanup happens as for Ctrl-C."""


def _on_sigterm(signum: int, frame: Any) -> None:  # noqa: ARG001
    raise Terminated


def printable(text: object) -> str:
    """Text for the terminal: control and format characters (ESC, NUL, newlines inside a name,
    U+2028 ...) shown as escapes, so a name from a file cannot drive the terminal."""
    out = []
    for ch in str(text):
        if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp", "Cs") and ch != "\n":
            out.append(ch.encode("unicode_escape", "backslashreplace").decode("ascii"))
        else:
            out.append(ch)
    return "".join(out)


def say_error(text: str) -> None:
    err.print(Text("error: ", style="bold red") + Text(printable(text)), highlight=False,
              soft_wrap=True)


def fail(exc: Exception) -> None:
    say_error(str(exc))
    raise typer.Exit(EXIT_BAD_INPUT)


def _interrupted(code: int, out_dir: Path | None, resumable: bool) -> None:
    what = "stopped by SIGTERM" if code == EXIT_TERMINATED else "interrupted"
    if resumable and out_dir is not None:
        from quadrobust.io.resumable import partial_folder

        part = partial_folder(out_dir)
        chunks = part / "chunks"
        kept = len(list(chunks.glob("*.json"))) if chunks.is_dir() else 0
        if part.is_dir():
            err.print(f"{what}: {kept} finished chunk(s) kept in {part}; continue with "
                      f"--resume {out_dir}")
        else:
            err.print(f"{what}: nothing was kept")
    elif out_dir is not None and Path(out_dir).absolute() in PUBLISHED:
        err.print(f"{what} after the result was published: {out_dir} is complete")
    else:
        err.print(f"{what}: nothing was written (the unfinished output was removed)")
    raise typer.Exit(code)


@contextlib.contextmanager
def guard(out_dir: Path | None = None, resumable: bool = False) -> Iterator[None]:
    """Run a command body: bad input -> 2, write faults -> 74, a publish conflict -> 75,
    Ctrl-C -> 130, SIGTERM -> 143, each with a message saying what was kept."""
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    except Terminated:
        _interrupted(EXIT_TERMINATED, out_dir, resumable)
    except KeyboardInterrupt:
        _interrupted(EXIT_INTERRUPTED, out_dir, resumable)
    except PublishError as exc:
        say_error(str(exc))
        raise typer.Exit(EXIT_PUBLISH_CONFLICT) from None
    except QuadrobustError as exc:
        fail(exc)
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        kept = ""
        if resumable and out_dir is not None:
            from quadrobust.io.resumable import partial_folder

            with contextlib.suppress(OSError):
                if partial_folder(out_dir).is_dir():
                    kept = f"; finished chunks are kept in {partial_folder(out_dir)}"
        say_error(f"could not write the output{where}: {exc.strerror or exc}; nothing was "
                  f"published{kept}")
        raise typer.Exit(EXIT_WRITE_FAILED) from None
    finally:
        signal.signal(signal.SIGTERM, previous)


def whole(option: str, value: int, low: int, high: int) -> int:
    if not low <= value <= high:
        raise ConfigError(option, f"must be a whole number from {low} to {high}, got {value}")
    return value


def seed(option: str, value: int) -> int:
    return whole(option, value, 0, MAX_SEED)


def threads(value: int | None) -> int | None:
    if value is None:
        return None
    import numba

    return whole("--threads", value, 1, int(numba.config.NUMBA_NUM_THREADS))


def positive_duration(value: float | None) -> float | None:
    import math

    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError("--duration", f"must be a positive finite number of seconds, got "
                          f"{value}")
    return value


def input_files(*items: Any) -> tuple[str, ...]:
    """The existing files among the command's inputs (names, paths, NAME=PATH pairs), which
    the output folder must not hold."""
    found = []
    for item in items:
        for text in (item if isinstance(item, list | tuple) else [item]):
            if not text:
                continue
            path = str(text).split("=", 1)[-1] if "=" in str(text) else str(text)
            if Path(path).exists():
                found.append(path)
    return tuple(found)


def scenario_inputs(*loaded: Any) -> tuple[str, ...]:
    """Files a loaded scenario read besides itself (its vehicle file, when not a preset)."""
    from quadrobust.model.vehicle import vehicle_presets

    return tuple(s.config.scenario.vehicle for s in loaded
                 if s.config.scenario.vehicle not in vehicle_presets())


def given_options(ctx: typer.Context) -> set[str]:
    """Names of the options the user typed (not left at their defaults). Read by the name of
    click's ParameterSource member, which typer may vendor under a private module."""
    typed = set()
    for name in ctx.params:
        source = ctx.get_parameter_source(name)
        if source is not None and getattr(source, "name", "") not in ("DEFAULT", "DEFAULT_MAP"):
            typed.add(name)
    return typed
