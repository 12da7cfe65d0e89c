"""What a Dask worker runs. Each task flies one packed chunk (engine/prepared.py) and returns
the kernel's arrays; nothing per run crosses the wire but numbers.

A worker process flies one kernel at a time, with as many Numba threads as the worker has
Dask threads: the batch kernel is a parallel region (not re-entrant from several threads), and
one kernel using every thread is as fast as several sharing them. A whole-job task (a league's
tuning, `call`) also holds the lock: it seeds NumPy's global generator (cma), which another
task in the same process must not draw from meanwhile.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from quadrobust.engine.prepared import BatchSetup, RunArrays
from quadrobust.scenario.compile import CompiledScenario

_ONE_AT_A_TIME = threading.Lock()


def worker_threads() -> int:
    """The Numba threads a task uses: the worker's Dask threads (1 outside a worker)."""
    import numba

    try:
        from distributed import get_worker

        n = int(get_worker().state.nthreads)
    except (ImportError, ValueError):
        n = 1
    return max(1, min(n, numba.config.NUMBA_NUM_THREADS))


def fly(comp: CompiledScenario, setup: BatchSetup, runs: RunArrays
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, str]:
    """One chunk: (status, accumulators, logs or None, engine) of engine/simulate.py:
    run_prepared. The setup travels without its compiled scenario, which each worker holds
    once (`comp`)."""
    from quadrobust.engine.simulate import run_prepared

    with _ONE_AT_A_TIME:
        res = run_prepared(dataclasses.replace(setup, comp=comp), runs, worker_threads())
    return res.status, res.accumulators, res.logs, res.engine


def call(fn: Callable[..., Any], *args: Any) -> Any:
    """A whole task of the job's own (module-level fn, pickled by reference), one at a time."""
    import numba

    with _ONE_AT_A_TIME:
        old = numba.get_num_threads()
        numba.set_num_threads(worker_threads())
        try:
            return fn(*args)
        finally:
            numba.set_num_threads(old)
