"""SMC and PIDSMC in the lane batch by switching kind: lanes against the per-vehicle batch.

Run:  python benchmarks/switching_kinds.py [--runs 1000] [--rounds 3]
Scenario 1, 10 s runs with sampled masses, metrics only; for each law a batch of sign laws, one
of tanh laws and one with the kinds in turn (sign, sat, tanh: the batch packs each kind in
blocks of its own, engine/lanes.py: block_order). Prints the median rates of `rounds` rounds,
alternated in this process, their ratio and whether the two batches gave the same bits. Not
part of the test suite.
"""

from __future__ import annotations

import argparse

import numpy as np
from engine_throughput import lanes_against_per_vehicle  # benchmarks/, this script's folder

from quadrobust.control.contract import get_controller
from quadrobust.engine.simulate import simulate_batch
from quadrobust.model import layout as L
from quadrobust.model.vehicle import derive
from quadrobust.scenario.config import load_scenario

DURATION = 10.0


def with_kinds(name: str, kinds: list[str], n: int) -> list:
    g = get_controller(name).default_gains
    return [g.model_copy(update={"options": g.options.model_copy(
        update={"switching": kinds[i % len(kinds)]})}) for i in range(n)]


def main(runs: int, rounds: int) -> None:
    loaded = load_scenario("scenario1", duration=DURATION)
    rng = np.random.default_rng(0)
    p = np.tile(loaded.vehicle.pack(), (runs, 1))
    p[:, L.P.mass] = rng.uniform(0.44, 0.53, runs)
    p = derive(p)
    steps = runs * round(DURATION * 1000)
    for name in ("smc", "pidsmc"):
        for label, kinds in (("sign", ["sign"]), ("tanh", ["tanh"]),
                             ("in turn", ["sign", "sat", "tanh"])):
            gains = with_kinds(name, kinds, runs)
            for lanes in (True, False):  # warm
                simulate_batch(loaded, name, plants=p[:16], gains=gains[:16], lanes=lanes)
            med, _, same, res = lanes_against_per_vehicle(
                lambda lanes, name=name, gains=gains: simulate_batch(
                    loaded, name, plants=p, gains=gains, lanes=lanes), rounds, steps)
            print(f"{name:6s} {label:7s} lanes {med[True] / 1e6:6.2f} M vehicle-steps/s, "
                  f"per-vehicle {med[False] / 1e6:6.2f} M, ratio {med[True] / med[False]:.2f}; "
                  f"engine '{res[True].engine}'; bit-identical: {same}", flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    main(a.runs, a.rounds)
