"""The command line: `quadrobust COMMAND`. Each module registers its commands on one Typer app
(`common.py`); `guard.py` holds the exit codes and the checks every command shares."""

from importlib import import_module

from quadrobust.cli.common import app

# single: run, scenarios, show, controllers, rerun; studies: reproduce, compare; jobs:
# montecarlo, sweep, tune; league: league; init: init. Imported in this order, the order of the
# commands in --help.
for _module in ("single", "studies", "jobs", "league", "init"):
    import_module(f"quadrobust.cli.{_module}")
import_module("quadrobust.cli.animate")  # animate: an MP4 or GIF of a results folder's flights

__all__ = ["app", "main"]


SIMULATING = {"run", "rerun", "reproduce", "compare", "montecarlo", "sweep", "tune", "league"}


def main() -> None:
    import sys

    from quadrobust.cli.common import compile_notice

    if SIMULATING.intersection(sys.argv[1:2]) and "--help" not in sys.argv:
        compile_notice(sys.argv[1])
    _quiet_numba()
    app()


def _quiet_numba() -> None:
    """Numba warns, while compiling, that the first-class function types the engine uses are
    experimental: a message for developers (docs/design-notes.md), not for a user's terminal."""
    import warnings

    try:
        from numba.core.errors import NumbaExperimentalFeatureWarning
    except ImportError:  # another Numba layout: its warnings stay visible
        return
    warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)
