"""Scenarios: TOML config models, the expression parser/differentiator, compilation to arrays."""

from quadrobust.scenario.config import LoadedScenario, builtin_scenarios, load_scenario

__all__ = ["LoadedScenario", "builtin_scenarios", "load_scenario"]
