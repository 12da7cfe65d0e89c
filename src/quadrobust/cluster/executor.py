"""Where a job's batches fly: in this process (`InProcess`, no --cluster) or on Dask workers
(`DaskExecutor`). Both take the same packed chunks and hand back the same BatchResults, so a
job's code is one path; the results are assembled by the caller in its own chunk order, so they
do not depend on which worker finished first.

- `stream(tasks, on_result)`: chunks (key, setup, runs) flown in any order, `on_result(key,
  result)` called as each arrives (a resumable job saves it at once). Submission is bounded (a
  few chunks per worker thread in flight), so a study of a million runs is packed as it goes,
  never all at once.
- `fly(setup, runs)`: one batch, split across the workers and joined in run order.
- `call(fn, items)`: whole tasks (a league's tunings), results in the items' order.
"""

from __future__ import annotations

import dataclasses
import math
import time
import uuid
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from quadrobust.engine.prepared import BatchSetup, RunArrays
from quadrobust.engine.result import BatchResult

Task = tuple[str, BatchSetup, RunArrays]
IN_FLIGHT_PER_THREAD = 2
MAX_PIECE = 256  # runs per task when one batch is split across workers


class InProcess:
    """No cluster: each batch in one kernel call here, with `threads` Numba threads."""

    where = "this process"

    def __init__(self, threads: int | None = None):
        self.threads = threads

    def fly(self, setup: BatchSetup, runs: RunArrays) -> BatchResult:
        from quadrobust.engine.simulate import run_prepared

        return run_prepared(setup, runs, self.threads)

    def stream(self, tasks: Iterable[Task], on_result: Callable[[str, BatchResult], None]
               ) -> None:
        for key, setup, runs in tasks:
            on_result(key, self.fly(setup, runs))

    def call(self, fn: Callable[..., Any], items: list[tuple[Any, ...]]) -> list[Any]:
        return [fn(*args) for args in items]


class DaskExecutor:
    """Chunks as Dask tasks on `client`'s workers (cluster/tasks.py runs them)."""

    def __init__(self, client: Any, where: str):
        self.client = client
        self.where = where
        self._scenarios: dict[int, tuple[Any, Any]] = {}
        self._job = uuid.uuid4().hex[:12]
        self._count = 0

    def threads(self) -> int:
        """Dask threads of the workers connected now (at least 1: workers may be starting)."""
        return max(1, sum(self.client.nthreads().values()))

    def _key(self, what: str) -> str:
        self._count += 1
        return f"quadrobust-{what}-{self._job}-{self._count}"

    def _scenario_future(self, setup: BatchSetup) -> Any:
        """The compiled scenario on the workers, sent once per job and scenario (its arrays, 26
        MiB for 80 s at 1 kHz, would be the bulk of every task otherwise)."""
        key = id(setup.comp)
        if key not in self._scenarios:
            future = self.client.scatter(setup.comp, broadcast=True, hash=False)
            self._scenarios[key] = (setup.comp, future)  # keeps comp alive: id() stays unique
        return self._scenarios[key][1]

    def stream(self, tasks: Iterable[Task], on_result: Callable[[str, BatchResult], None]
               ) -> None:
        from distributed import as_completed

        from quadrobust.cluster import tasks as T

        source = iter(tasks)
        meta: dict[Any, tuple[str, BatchSetup]] = {}
        queue = as_completed(loop=self.client.loop)  # this client: it is not the default

        def submit_one() -> bool:
            item = next(source, None)
            if item is None:
                return False
            key, setup, runs = item
            fut = self.client.submit(T.fly, self._scenario_future(setup),
                                     dataclasses.replace(setup, comp=None), runs, pure=False,
                                     key=self._key("fly"))
            meta[fut] = (key, setup)
            queue.add(fut)
            return True

        limit = [IN_FLIGHT_PER_THREAD * self.threads(), time.monotonic()]

        def top_up() -> None:
            if time.monotonic() - limit[1] > 2.0:  # workers join and leave: ask now and then
                limit[:] = [IN_FLIGHT_PER_THREAD * self.threads(), time.monotonic()]
            while len(meta) < limit[0] and submit_one():
                pass

        top_up()
        try:
            for fut in queue:
                key, setup = meta.pop(fut)
                status, acc, logs, engine = fut.result()
                fut.release()
                on_result(key, setup.result(status, acc, logs, engine))
                top_up()
        finally:
            for fut in meta:
                fut.cancel()

    def fly(self, setup: BatchSetup, runs: RunArrays) -> BatchResult:
        n = runs.n
        piece = max(1, min(MAX_PIECE, math.ceil(n / (IN_FLIGHT_PER_THREAD * self.threads()))))
        bounds = [(a, min(n, a + piece)) for a in range(0, n, piece)]
        parts: dict[str, BatchResult] = {}
        self.stream(((str(k), setup, runs.rows(a, b)) for k, (a, b) in enumerate(bounds)),
                    parts.__setitem__)
        ordered = [parts[str(k)] for k in range(len(bounds))]
        logs = None if ordered[0].logs is None else np.concatenate([p.logs for p in ordered])
        engines = list(dict.fromkeys(p.engine for p in ordered))  # in order, each once
        return setup.result(np.concatenate([p.status for p in ordered]),
                            np.concatenate([p.accumulators for p in ordered]), logs,
                            "; ".join(engines))

    def call(self, fn: Callable[..., Any], items: list[tuple[Any, ...]]) -> list[Any]:
        from quadrobust.cluster import tasks as T

        futures = [self.client.submit(T.call, fn, *args, pure=False, key=self._key("call"))
                   for args in items]
        try:
            return [f.result() for f in futures]
        finally:
            for f in futures:
                f.cancel()
