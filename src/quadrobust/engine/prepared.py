"""A batch packed for the kernel: what every run shares (`BatchSetup`) and the per-run arrays
(`RunArrays`). `engine/simulate.py: prepare_batch` builds them from Python objects (gains
models, vehicles); `run_prepared` flies them. A cluster task (cluster/tasks.py) carries exactly
these: the setup once per worker, the packed arrays of its chunk, no Python object per run.

A setup pickles its controller, plant and measurement model by their registered names and
resolves them again where it is unpickled, so a worker flies the same registered code (a
plugin's included, once the worker has loaded it: cluster/connect.py).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from quadrobust.control.contract import Controller
from quadrobust.engine.result import BatchResult
from quadrobust.errors import ConfigError
from quadrobust.model.parts import Measurement, Plant
from quadrobust.scenario.compile import CompiledScenario


@dataclass
class BatchSetup:
    """What every run of a batch shares: the compiled scenario and the parts that fly it."""

    scenario: str
    duration: float
    controller: Controller
    plant: Plant
    sensing: Measurement
    comp: CompiledScenario | None  # None only while a setup travels (cluster/executor.py)
    columns: tuple[str, ...]
    log_every: int
    precision: str = "float64"  # the lane batch's arithmetic (engine/precision.py)

    def result(self, status: np.ndarray, acc: np.ndarray, logs: np.ndarray | None,
               engine: str = "") -> BatchResult:
        """The BatchResult of this batch's kernel outputs (flown here or on a worker); engine
        says which batch kernel flew it (engine/lanes.py)."""
        return BatchResult(scenario=self.scenario, controller=self.controller.name,
                           status=status, accumulators=acc, duration=self.duration,
                           columns=self.columns, logs=logs, plant_model=self.plant.name,
                           engine=engine)

    def __getstate__(self) -> dict[str, Any]:
        from quadrobust.control.contract import get_controller
        from quadrobust.model.parts import get_measurement, get_plant

        state = dict(self.__dict__)
        for key, lookup in (("controller", get_controller), ("plant", get_plant),
                            ("sensing", get_measurement)):
            part = state[key]
            try:
                registered = lookup(part.name)
            except ConfigError:
                registered = None
            if registered is not part:
                raise ConfigError(key, f"'{part.name}' is not the registered {key} of that "
                                  "name; a batch sent to another process must name registered "
                                  "parts (register it, or load it with --plugin)")
            state[key] = part.name
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        from quadrobust.control.contract import get_controller
        from quadrobust.model.parts import get_measurement, get_plant

        state = dict(state)
        state["controller"] = get_controller(state["controller"])
        state["plant"] = get_plant(state["plant"])
        state["sensing"] = get_measurement(state["sensing"])
        self.__dict__.update(state)


@dataclass
class RunArrays:
    """The packed per-run inputs of a batch, one row per run (float64, C order)."""

    x0: np.ndarray  # (n, plant state): the plant's initial state
    plants: np.ndarray  # (n, N_PARAMS) with the scenario's actuators applied
    nominals: np.ndarray  # (n, N_PARAMS): what the controller believes
    gains: np.ndarray  # (n, G) packed for each run's nominal
    memory: np.ndarray  # (n, M): the law's initial memory
    sensors: np.ndarray  # (n, SENSORS.size)
    sensing_state: np.ndarray  # (n, S)
    dist_scale: np.ndarray  # (n, 6)
    weather: np.ndarray  # (n, N_WEATHER)

    @property
    def n(self) -> int:
        return int(self.x0.shape[0])

    def take(self, index: np.ndarray | slice) -> RunArrays:
        """The runs at `index`, in its order (copies; an index may repeat)."""
        return RunArrays(*(np.ascontiguousarray(getattr(self, f.name)[index])
                           for f in fields(self)))

    def rows(self, a: int, b: int) -> RunArrays:
        """Runs a..b-1 (copies, so a task carries only its own rows)."""
        return self.take(slice(a, b))
