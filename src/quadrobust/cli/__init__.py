"""The command line: `quadrobust COMMAND`. Each module registers its commands on one Typer app
(`common.py`); `guard.py` holds the exit codes and the checks every command shares."""

from importlib import import_module

from quadrobust.cli.common import app

# single: run, scenarios, show, controllers, rerun; studies: reproduce, compare; jobs:
# montecarlo, sweep, tune; league: league. Imported in this order, the order of the commands in --help.
for _module in ("single", "studies", "jobs", "league"):
    import_module(f"quadrobust.cli.{_module}")

__all__ = ["app", "main"]


def main() -> None:
    app()
