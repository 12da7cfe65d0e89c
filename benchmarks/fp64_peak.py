"""The lane batch's share of the machine's FP64 peak.

Run:  python benchmarks/fp64_peak.py [--controllers bsc,smc,pidsmc] [--runs 1000]

- Peak: the measured rate of NumPy's DGEMM (OpenBLAS, all cores, n = 4096, best of 3). DGEMM
  runs near the arithmetic limit (fused multiply-adds on full-width registers), so this is a
  slightly low estimate of the peak; this VM exposes no clock or performance counters to compute
  the nominal one from (its /proc/cpuinfo says 2600 MHz, its turbo clock is higher).
- Work: the floating-point operations of one vehicle-step, counted in the machine code of a
  fresh compile of the law's `step_lanes` (for SMC and PIDSMC the loop of their default
  switching kind, the one their batches run) and the plant's `advance_lanes` (the caches hold no
  assembly): every packed double add, subtract, multiply, divide and square root on the widest
  registers in the code counts one operation per lane, a fused multiply-add two, and one pass of
  the vector body advances as many vehicles as it has lanes. The lane loops have no branches, so
  what is in the body is what runs; the engine's own per-sample work (sensing, the actuators,
  the accumulators, the checks) and the rare exact redo of a sub-step are not counted, so the
  fraction is a lower bound.
- Rate: vehicle-steps/s of a batch of --runs x 80 s scenario-1 runs in the lane batch (best of
  --repeats), as benchmarks/engine_throughput.py measures it.
"""

from __future__ import annotations

import argparse
import re
import time

import numba
import numpy as np
from engine_throughput import batch  # same folder: one copy of the timing loop
from numba import njit

from quadrobust import vector_width
from quadrobust.control.contract import get_controller
from quadrobust.model.lane_block import LANE_ADVANCE_SIGNATURE, LANE_STEP_SIGNATURE
from quadrobust.model.parts import get_plant

ONE = re.compile(r"\bv(?:add|sub|mul|div|sqrt)pd\s[^\n]*%(zmm|ymm|xmm)")
TWO = re.compile(r"\bvf(?:n?m(?:add|sub)|maddsub|msubadd)\d{3}pd\s[^\n]*%(zmm|ymm|xmm)")
WIDTH = {"zmm": 8, "ymm": 4, "xmm": 2}


def dgemm_rate(n: int = 4096, repeats: int = 3) -> float:
    """FLOP/s of an n x n float64 matrix product (2 n^3 operations), best of `repeats`."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    a @ b
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best


def flops_per_vehicle(asm: str) -> tuple[float, str]:
    """Operations per vehicle of one pass of the widest vector body in `asm`, and its register."""
    widest = max((m.group(1) for m in ONE.finditer(asm)), key=WIDTH.get, default="xmm")
    ones = sum(1 for m in ONE.finditer(asm) if m.group(1) == widest)
    twos = sum(1 for m in TWO.finditer(asm) if m.group(1) == widest)
    return float(ones + 2 * twos), widest  # per lane of one pass = per vehicle


def fresh_asm(func, signature) -> str:  # noqa: ANN001
    copy = njit(signature, error_model="numpy", _nrt=False)(func.py_func)
    return next(iter(copy.inspect_asm().values()))


def step_asm(name: str) -> tuple[str, str]:
    """The machine code of the lane loop that a batch of the controller's default gains runs:
    for a law with a switching kind (control/chapter.py: cascade_lanes_switched holds one loop
    per kind), the loop of its default kind alone."""
    import importlib

    from quadrobust.control import chapter
    from quadrobust.control.cascade import SWITCH_NAMES

    ctrl = get_controller(name)
    options = getattr(ctrl.default_gains, "options", None)
    if not hasattr(options, "switching"):
        return fresh_asm(ctrl.step_lanes, LANE_STEP_SIGNATURE), ""
    law = importlib.import_module(ctrl.step_lanes.py_func.__module__)
    feedback = law.feedback
    update = getattr(law, "update_memory", chapter.no_memory)
    kind = SWITCH_NAMES.index(options.switching)
    lanes_of_kind, first = chapter._lanes_of_kind, chapter._nothing_first

    @njit(LANE_STEP_SIGNATURE, error_model="numpy", _nrt=False)
    def one_kind(t, dt, blk, lanes):  # noqa: ANN001, ANN202
        lanes_of_kind(first, feedback, update, kind, t, dt, blk, 0, lanes)

    return next(iter(one_kind.inspect_asm().values())), f", {options.switching} loop"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--controllers", default="bsc,smc,pidsmc")
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    peak = dgemm_rate()
    print(f"{numba.config.NUMBA_NUM_THREADS} threads; vector width: {vector_width.setting}; "
          f"peak (DGEMM, n = 4096): {peak / 1e9:.1f} GFLOP/s")
    plant_flops, reg = flops_per_vehicle(fresh_asm(get_plant("chapter").advance_lanes,
                                                   LANE_ADVANCE_SIGNATURE))
    print(f"chapter plant, four RK4 stages: {plant_flops:.0f} flops per vehicle-step ({reg})")
    for name in args.controllers.split(","):
        asm, which = step_asm(name)
        law_flops, reg = flops_per_vehicle(asm)
        vps, _ = batch(name, args.runs, args.repeats, lanes=True)
        flops = law_flops + plant_flops
        print(f"{name:7s} step {law_flops:.0f} flops ({reg}{which}) + plant {plant_flops:.0f} = "
              f"{flops:.0f} per vehicle-step; {vps / 1e6:.2f} M vehicle-steps/s = "
              f"{vps * flops / 1e9:.1f} GFLOP/s = {100 * vps * flops / peak:.1f} % of the peak",
              flush=True)


if __name__ == "__main__":
    main()
