"""What wind and imperfect sensing cost per step: scenario 1 (80 s at 1 kHz) as printed, and
the same with a mean wind, with Dryden / von Karman turbulence, with sensor noise and latency,
and with both; side by side in one process, interleaved rounds, medians of the best-of-5 times.

Run:  python benchmarks/weather_cost.py [--rounds 5] [--controller pidsmc] [--runs 200]
Prints ns per control step for single runs, and vehicle-steps/s for batches of --runs runs on
all cores (each run with its own wind and noise streams), and each ratio to the calm run.
Not part of the test suite.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

from quadrobust.analysis.study_config import Study
from quadrobust.config import validate
from quadrobust.engine.simulate import simulate, simulate_batch
from quadrobust.experiments.montecarlo import study_plan
from quadrobust.scenario.config import load_scenario

TURB = {"mean": {"x": "3"}, "turbulence": {"model": "dryden", "intensity": "moderate"}}
SENS = {"latency": 1, "position": {"noise": 5e-4}, "velocity": {"noise": 0.01},
        "attitude": {"noise": 0.005}, "rate": {"noise": 0.02}}
VARIANTS = {
    "calm (as printed)": {},
    "mean wind 3 m/s": {"wind": {"mean": {"x": "3"}}},
    "Dryden, moderate": {"wind": TURB},
    "von Karman, moderate": {"wind": {**TURB, "turbulence": {**TURB["turbulence"],
                                                             "model": "von_karman"}}},
    "sensors (mocap, 1 period)": {"sensors": SENS},
    "Dryden + sensors": {"wind": TURB, "sensors": SENS},
}


def _single(loaded, controller: str) -> float:
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        simulate(loaded, controller, log_every=0)
        best = min(best, time.perf_counter() - t0)
    return best


def _batch(loaded, controller: str, runs: int) -> float:
    study = validate(Study, {}, "benchmark")
    plan, _ = study_plan(study, loaded, runs, seed=0, gains=None)
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        simulate_batch(loaded, controller, plants=plan.plants, x0=plan.x0,
                       weather=plan.weather, sensors=plan.sensors)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--controller", default="pidsmc")
    ap.add_argument("--runs", type=int, default=200)
    args = ap.parse_args()
    loaded = {k: load_scenario("scenario1", overrides=v) for k, v in VARIANTS.items()}
    steps = loaded["calm (as printed)"].config.simulation.n_steps
    for ld in loaded.values():  # compile and warm every path
        simulate(ld, args.controller, log_every=0)
    single = {k: [] for k in loaded}
    batch = {k: [] for k in loaded}
    for _ in range(args.rounds):
        for k, ld in loaded.items():
            single[k].append(_single(ld, args.controller))
            batch[k].append(_batch(ld, args.controller, args.runs))
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"{args.controller}, scenario 1, {steps} steps; medians of {args.rounds} rounds")
    base_s = statistics.median(single["calm (as printed)"])
    base_b = statistics.median(batch["calm (as printed)"])
    for k in loaded:
        s, b = statistics.median(single[k]), statistics.median(batch[k])
        print(f"{k:28s} single {s / steps * 1e9:7.1f} ns/step ({s / base_s:5.2f}x)   "
              f"batch of {args.runs}: {args.runs * steps / b / 1e6:6.2f} M vehicle-steps/s "
              f"({b / base_b:5.2f}x time)")


if __name__ == "__main__":
    main()
