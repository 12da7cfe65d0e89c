"""Engine throughput: one warm 80 s run of scenario 1 at 1 kHz, and batches with both cores.

Run:  python benchmarks/engine_throughput.py [--runs 1000]
Prints steps per second (single run, best of 20) and vehicle-steps per second (batch, best of
--repeats) and the batch's peak resident memory, for each of the three chapter controllers. Not
part of the test suite.
"""

from __future__ import annotations

import argparse
import platform
import resource
import time

import numba
import numpy as np

from quadrobust.control.contract import get_controller
from quadrobust.engine import kernel
from quadrobust.engine import layout as E
from quadrobust.engine.simulate import simulate_batch
from quadrobust.model.vehicle import load_vehicle
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario


def single(name: str, repeats: int = 20, duration: float = 80.0) -> float:
    """Best-of-`repeats` steps per second of one warm run of scenario 1."""
    loaded = load_scenario("scenario1", duration=duration)
    c = compile_scenario(loaded)
    ctrl = get_controller(name)
    g = ctrl.pack(ctrl.default_gains)
    p = loaded.vehicle.pack()
    a, b, cc = (np.ascontiguousarray(x) for x in (c.tableau.a, c.tableau.b, c.tableau.c))
    log = np.zeros((0, E.N_LOG_BASE + len(ctrl.diagnostics)))
    acc, st, work = np.zeros(E.N_ACCUMULATORS), np.zeros(E.N_STATUS), np.zeros(kernel.work_size(4))
    best = np.inf
    for _ in range(repeats):
        mem = ctrl.init_memory(ctrl.default_gains, c.t)
        t0 = time.perf_counter()
        kernel.simulate_one(ctrl.step, c.x0.copy(), p, p, g, mem, c.reference,
                            c.disturbance_stages, c.disturbance_samples, np.ones(6),
                            c.control_period, 1, a, b, cc, 1e4, 1e3, 1, log, acc, st, work)
        best = min(best, time.perf_counter() - t0)
        if st[0] != E.STATUS_OK or st[1] != c.n_steps:  # a stopped run would time too little
            raise RuntimeError(f"{name}: the benchmark run stopped early: {st}")
    return c.n_steps / best


def batch(name: str, runs: int, repeats: int = 3) -> tuple[float, float]:
    """Best-of-`repeats` vehicle-steps per second of a batch of `runs` flights of scenario 1
    (sampled masses, metrics only, all threads); the minimum time, as for the single run, since
    this shared VM's noise only ever adds time."""
    loaded = load_scenario("scenario1")
    rng = np.random.default_rng(0)
    plants = [load_vehicle("A", {"mass": float(m)}) for m in rng.uniform(0.44, 0.53, runs)]
    simulate_batch(loaded, name, plants=plants[:2], nominals=[loaded.vehicle] * 2)  # warm
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate_batch(loaded, name, plants=plants, nominals=[loaded.vehicle] * runs)
        best = min(best, time.perf_counter() - t0)
        assert np.all(res.status[:, 0] == 0)
    return runs * 80_000 / best, best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3, help="batches timed per controller (best)")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {numba.config.NUMBA_NUM_THREADS}"
          f" threads, numba {numba.__version__}, python {platform.python_version()}")
    for name in ("bsc", "smc", "pidsmc"):
        sps = single(name)
        vps, dt = batch(name, args.runs, args.repeats)
        print(f"{name:7s} single run: {sps / 1e6:6.2f} M steps/s ({80_000 / sps * 1e3:5.1f} ms per"
              f" 80 s run); batch of {args.runs}: {vps / 1e6:6.2f} M vehicle-steps/s ({dt:.1f} s)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this process: {peak:.0f} MiB (metrics only, no logs)")


if __name__ == "__main__":
    main()
