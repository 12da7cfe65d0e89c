"""The league's suite file: schema, loading and the scenarios it names (league/suite.toml)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from quadrobust.analysis.study_config import Study
from quadrobust.config import StrictModel, read_toml, validate
from quadrobust.errors import ConfigError
from quadrobust.limits import MAX_BUDGET, MAX_SEED

DEFAULT_SUITE = Path(str(resources.files("quadrobust.league") / "suite.toml"))
METRICS = ("rmse", "worst", "cvar", "energy", "input_tv", "infeasible", "failure")
MAX_ENTRIES = 200
MAX_RUNS = 100_000


class SuiteHeader(StrictModel):
    name: str = Field(min_length=1, max_length=100)
    version: int = Field(ge=1)
    description: str = ""
    seed: int = Field(0, ge=0, le=MAX_SEED)


class Weights(StrictModel):
    rmse: float = Field(2.0, ge=0.0)
    worst: float = Field(1.0, ge=0.0)
    cvar: float = Field(1.0, ge=0.0)
    energy: float = Field(1.0, ge=0.0)
    input_tv: float = Field(1.0, ge=0.0)
    infeasible: float = Field(1.0, ge=0.0)
    failure: float = Field(2.0, ge=0.0)

    @model_validator(mode="after")
    def _some(self) -> Weights:
        if sum(getattr(self, m) for m in METRICS) <= 0.0:
            raise ValueError("at least one weight must be positive")
        return self

    def vector(self) -> list[float]:
        return [float(getattr(self, m)) for m in METRICS]


class Scoring(StrictModel):
    cvar_level: float = Field(0.95, gt=0.0, lt=1.0)
    skip_initial: float = Field(3.0, ge=0.0)  # s: worst and CVaR leave out the first seconds
    log_every: int = Field(10, ge=1, le=10_000)
    weight_draws: int = Field(2000, ge=0, le=1_000_000)
    weights: Weights = Weights()


class Entry(StrictModel):
    name: str = Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")
    scenario: str = Field(min_length=1, max_length=4096)
    description: str = ""
    overrides: dict[str, Any] = {}
    runs: int = Field(1, ge=1, le=MAX_RUNS)
    study: Study | None = None

    @model_validator(mode="after")
    def _study(self) -> Entry:
        if self.runs > 1 and self.study is None:
            raise ValueError(f"entry '{self.name}': runs = {self.runs} needs a [entry.study] "
                             "table (the same runs would repeat otherwise)")
        return self


class Tuning(StrictModel):
    scenarios: list[str] = Field(["scenario1", "scenario2"], min_length=1, max_length=20)
    duration: float | None = Field(20.0, gt=0.0)
    budget: int = Field(120, ge=2, le=MAX_BUDGET)
    seed: int = Field(7, ge=0, le=MAX_SEED)


class Suite(StrictModel):
    suite: SuiteHeader
    scoring: Scoring = Scoring()
    entry: list[Entry] = Field(min_length=1, max_length=MAX_ENTRIES)
    tuning: Tuning = Tuning()

    @field_validator("entry")
    @classmethod
    def _unique(cls, v: list[Entry]) -> list[Entry]:
        names = [e.name for e in v]
        if len(set(names)) != len(names):
            raise ValueError(f"entry names repeat: {sorted({n for n in names if names.count(n) > 1})}")
        return v


def load_suite(path: str | Path | None = None) -> tuple[Suite, str]:
    """The validated suite (default: the one that ships) and its source path. Relative scenario
    paths in a user's suite are read next to the suite file."""
    source = Path(path) if path is not None else DEFAULT_SUITE
    suite = validate(Suite, read_toml(source), str(source))
    for e in suite.entry:
        p = Path(e.scenario)
        if p.suffix == ".toml" and not p.is_absolute():
            e.scenario = str(source.parent / p)
    return suite, str(source)


def load_entries(suite: Suite, source: str, runs: int | None = None) -> list[tuple[Entry, Any]]:
    """Each entry with its LoadedScenario, all validated before anything flies; `runs` replaces
    the run count of the entries that have a study (--runs)."""
    from quadrobust.scenario.config import load_scenario

    out = []
    for k, e in enumerate(suite.entry):
        try:
            loaded = load_scenario(e.scenario, overrides=e.overrides or None)
        except ConfigError as exc:
            raise ConfigError(source, f"entry '{e.name}': {exc}", key=f"entry[{k}]") from None
        if runs is not None and e.study is not None:
            e = e.model_copy(update={"runs": runs})
        out.append((e, loaded))
    return out
