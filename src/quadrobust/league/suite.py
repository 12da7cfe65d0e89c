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
    weight_draws: int = Field(2000, ge=0, le=100_000)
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
        if self.name == "overall":
            raise ValueError("the entry name 'overall' is reserved for the overall rows")
        if self.runs > 1 and (self.study is None or not study_varies(self.study)):
            raise ValueError(f"entry '{self.name}': runs = {self.runs} needs an [entry.study] "
                             "table that varies something (the same run would repeat otherwise)")
        return self


def study_varies(study: Study) -> bool:
    """Whether a study draws anything: a spread of a parameter, of the initial state, of the
    disturbance scale or of a weather factor, a latency range or a motor time constant range."""
    w = study.weather
    return bool(study.vehicle or study.initial_state or study.disturbance.spread is not None
                or any(getattr(w, f).spread is not None
                       for f in ("turbulence_scale", "gust_scale", "noise_scale"))
                or w.latency is not None or study.actuators.motor_time_constant is not None)


class Tuning(StrictModel):
    scenarios: list[str] = Field(["scenario1", "scenario2", "scenario1_realistic",
                                  "scenario2_realistic"], min_length=1, max_length=20)
    duration: float | None = Field(20.0, gt=0.0)
    budget: int = Field(400, ge=2, le=MAX_BUDGET)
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
    entries = [e.model_copy(update={"scenario": _beside(source, e.scenario)}) for e in suite.entry]
    tuning = suite.tuning.model_copy(update={"scenarios": [_beside(source, s)
                                                           for s in suite.tuning.scenarios]})
    return suite.model_copy(update={"entry": entries, "tuning": tuning}), str(source)


def _beside(source: Path, scenario: str) -> str:
    """A relative scenario path is read next to the suite file; a built-in name as it is."""
    p = Path(scenario)
    if p.suffix == ".toml" and not p.is_absolute():
        return str(source.parent / p)
    return scenario


def suite_inputs(suite: Suite) -> list[str]:
    """The scenario files a suite names (protected from --out like any input)."""
    names = [e.scenario for e in suite.entry] + list(suite.tuning.scenarios)
    return [n for n in names if Path(n).suffix == ".toml"]


def load_entries(suite: Suite, source: str, runs: int | None = None) -> list[tuple[Entry, Any]]:
    """Each entry with its LoadedScenario, all validated before anything flies; `runs` replaces
    the run count of the entries that have a study (--runs)."""
    from quadrobust.analysis.study_config import check_physical
    from quadrobust.engine.simulate import check_log_size
    from quadrobust.experiments.montecarlo import check_motor_range
    from quadrobust.scenario.compile import compile_scenario
    from quadrobust.scenario.config import load_scenario

    out = []
    every = suite.scoring.log_every
    for k, e in enumerate(suite.entry):
        where = f"entry[{k}]"
        try:
            loaded = load_scenario(e.scenario, overrides=e.overrides or None)
            if e.study is not None:
                check_physical(e.study, loaded.vehicle, f"entry '{e.name}': study")
                check_motor_range(e.study, loaded, f"entry '{e.name}': study")
        except ConfigError as exc:
            raise ConfigError(source, f"entry '{e.name}': {exc}", key=where) from None
        if runs is not None and e.study is not None:
            e = e.model_copy(update={"runs": runs})
        sim = loaded.config.simulation
        if every * sim.control_period > 0.5 * sim.duration:
            raise ConfigError(source, f"entry '{e.name}': log_every = {every} samples "
                              f"({every * sim.control_period:g} s) leaves no logged error "
                              f"after skip_initial in a {sim.duration:g} s run; log more often",
                              key="scoring.log_every")
        rows = compile_scenario(loaded).n_steps // every + 1
        try:  # the largest log a controller may write (64 diagnostics)
            check_log_size(e.runs, rows, 120)
        except ConfigError as exc:
            raise ConfigError(source, f"entry '{e.name}': {e.runs} runs: "
                              f"{str(exc).split(': ', 1)[-1]} (fewer --runs, or a larger "
                              "[scoring] log_every)", key=where) from None
        out.append((e, loaded))
    return out


def load_tuning(suite: Suite, source: str) -> list[Any]:
    """The tuning scenarios, validated (with the suite's file and key in any message)."""
    from quadrobust.scenario.config import load_scenario

    out = []
    for k, name in enumerate(suite.tuning.scenarios):
        try:
            out.append(load_scenario(name, duration=suite.tuning.duration))
        except ConfigError as exc:
            raise ConfigError(source, f"tuning.scenarios[{k}] '{name}': {exc}",
                              key="tuning") from None
    return out
