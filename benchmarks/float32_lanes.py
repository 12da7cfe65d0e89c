"""The float32 lane batch (engine/precision.py) against the float64 one: speed, error, code.

Run:  python benchmarks/float32_lanes.py [--runs 1000] [--rounds 3] [--controllers bsc,smc]
      python benchmarks/float32_lanes.py --errors
      python benchmarks/float32_lanes.py --ten-thousand
      python benchmarks/float32_lanes.py --audit
      python benchmarks/float32_lanes.py --tune [--budget 60] [--plants 8] [--rounds 2]
The default alternates float32 lanes, float64 lanes and the per-vehicle batch in this process
(1,000 x 80 s of scenario 1, sampled masses, metrics only), `--rounds` times, and prints the
medians' ratios and the largest relative difference of the whole-run metrics between float32
and float64. --errors: the chapter runs (scenario 1 and 2, each chapter law, 80 s, nominal
plant), every metric of float32 against float64. --ten-thousand: 10,000 such runs, BsC, in
float32: wall time and peak resident memory. --audit: the twins compiled afresh (not from
Numba's cache) and their LLVM code counted: float operations against double ones (a double
left in a float32 twin is a constant or an integer operand that promoted it). --tune: `tune`
of each law on scenario 1 (80 s, sampled masses, the default objective) with --precision
float32 and float64 alternated: wall time, and the objectives (both evaluated in float64) of
the gains each handed back. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import re
import statistics
import time
from collections import Counter

import numba
import numpy as np
from engine_throughput import ten_thousand

from quadrobust.engine.lanes import FLOAT32_CONTROLLERS
from quadrobust.engine.simulate import simulate_batch
from quadrobust.model import layout as L
from quadrobust.model.vehicle import derive
from quadrobust.scenario.config import load_scenario

KEY_METRICS = ("rmse_pos", "ise_x", "ise_z", "itae_psi", "tv_u_m", "tv_u_phi", "energy_u_m",
               "peak_omega", "max_tilt")


def _plants(loaded, runs: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = np.tile(loaded.vehicle.pack(), (runs, 1))
    p[:, L.P.mass] = rng.uniform(0.44, 0.53, runs)
    return derive(p)


def _worst(a, b, runs: int) -> tuple[float, str]:
    """The largest relative difference of a metric between batches a (float32) and b."""
    worst, where = 0.0, ""
    for i in range(runs):
        ma, mb = a.metrics(i), b.metrics(i)
        for k in KEY_METRICS:
            d = abs(ma[k] - mb[k]) / max(abs(mb[k]), 1e-300)
            if d > worst:
                worst, where = d, k
    return worst, where


def side_by_side(runs: int, rounds: int, controllers: list[str]) -> None:
    loaded = load_scenario("scenario1")
    p = _plants(loaded, runs)
    steps = runs * (loaded.config.simulation.duration * 1000.0)
    print(f"float32 lanes, float64 lanes, per-vehicle: {runs} x 80 s scenario-1 runs, metrics "
          f"only, {numba.get_num_threads()} threads, {rounds} rounds alternated")
    for name in controllers:
        simulate_batch(loaded, name, plants=p[:8], precision="float32")  # compile or load
        times: dict[str, list[float]] = {"float32": [], "float64": [], "per-vehicle": []}
        results = {}
        for _ in range(rounds):
            for how in times:
                t0 = time.perf_counter()
                results[how] = simulate_batch(
                    loaded, name, plants=p, lanes=how != "per-vehicle",
                    precision="float32" if how == "float32" else "float64")
                times[how].append(time.perf_counter() - t0)
        med = {k: statistics.median(v) for k, v in times.items()}
        worst, where = _worst(results["float32"], results["float64"], runs)
        same = np.array_equal(results["float32"].status[:, 0], results["float64"].status[:, 0])
        print(f"{name:7s} float32 {steps / med['float32'] / 1e6:6.2f} M vehicle-steps/s, "
              f"float64 {steps / med['float64'] / 1e6:6.2f} M, per-vehicle "
              f"{steps / med['per-vehicle'] / 1e6:6.2f} M; float32 / float64 "
              f"{med['float64'] / med['float32']:.2f}, / per-vehicle "
              f"{med['per-vehicle'] / med['float32']:.2f}; largest metric difference "
              f"{worst:.2e} ({where}); same status: {same}", flush=True)


def errors() -> None:
    print("float32 against float64, the chapter runs (80 s, nominal plant): relative "
          "difference of each metric; |float64 value| in brackets for the largest")
    for scenario in ("scenario1", "scenario2"):
        loaded = load_scenario(scenario)
        for name in FLOAT32_CONTROLLERS:
            a = simulate_batch(loaded, name, n_runs=1, precision="float32")
            b = simulate_batch(loaded, name, n_runs=1)
            ma, mb = a.metrics(0), b.metrics(0)
            rel = {k: abs(ma[k] - mb[k]) / max(abs(mb[k]), 1e-300) for k in mb}
            top = sorted(rel, key=rel.get, reverse=True)[:3]
            print(f"{scenario} {name:7s} rmse_pos {rel['rmse_pos']:.1e} ({mb['rmse_pos']:.4g} "
                  f"m); largest: " + ", ".join(f"{k} {rel[k]:.1e} [{abs(mb[k]):.3g}]"
                                               for k in top)
                  + f"; status {a.status[0, 0]:.0f} / {b.status[0, 0]:.0f}", flush=True)


OPS = re.compile(r"= (fadd|fsub|fmul|fdiv|frem)(?: \w+)* (<\d+ x )?(float|double)")


def audit(controllers: list[str]) -> None:
    from quadrobust.engine import lane_kernel as K
    from quadrobust.engine import precision
    from quadrobust.engine.precision import signature32, twin32
    from quadrobust.model.lane_block import LANE_ADVANCE_SIGNATURE, LANE_STEP_SIGNATURE
    from quadrobust.model.parts import get_plant

    precision.CACHE = False  # compiled here, so that Numba keeps the code to inspect
    from quadrobust.control.contract import get_controller

    kernels = [(f"{c} lane step", get_controller(c).step_lanes, LANE_STEP_SIGNATURE)
               for c in controllers]
    kernels += [("chapter lane plant", get_plant("chapter").advance_lanes,
                 LANE_ADVANCE_SIGNATURE), ("engine loop (simulate_blocks)", K.simulate_blocks,
                                           None)]
    for what, d, sig in kernels:
        t0 = time.perf_counter()
        twin = twin32(d)
        if sig is not None:
            twin.compile(signature32(sig))
        ops: Counter[str] = Counter()
        for s in list(twin.overloads):
            for _op, vec, kind in OPS.findall(twin.inspect_llvm(s)):
                ops[f"{'vector ' if vec else ''}{kind}"] += 1
        print(f"{what}: float {ops['float']} scalar + {ops['vector float']} vector, double "
              f"{ops['double']} scalar + {ops['vector double']} vector arithmetic operations "
              f"in its LLVM code (compiled in {time.perf_counter() - t0:.0f} s)", flush=True)


def tune_side_by_side(controllers: list[str], budget: int, plants: int, rounds: int) -> None:
    """`tune` in float32 and in float64, alternated in this process, `rounds` times each."""
    import json
    import tempfile
    from pathlib import Path

    from quadrobust.analysis.study_config import Study
    from quadrobust.analysis.tuning import Objective
    from quadrobust.config import validate
    from quadrobust.experiments.tune import run_tune

    study = validate(Study, {"vehicle": {"mass": {"relative": 0.2}}}, "benchmark")
    scen = [load_scenario("scenario1")]
    with tempfile.TemporaryDirectory() as tmp:
        for c in controllers:
            times: dict[str, list[float]] = {"float32": [], "float64": []}
            found: dict[str, dict] = {}
            for r in range(rounds + 1):  # round 0 warms the kernels and is not counted
                for precision in ("float32", "float64"):
                    out = Path(tmp) / f"{c}-{precision}-{r}"
                    t0 = time.perf_counter()
                    summary = run_tune(c, scen, Objective(), budget, 0, study, plants, out,
                                       precision=precision)
                    if r:
                        times[precision].append(time.perf_counter() - t0)
                    found[precision] = summary
                    found[precision]["gains"] = (out / "tuned_gains.toml").read_text() \
                        .partition("\n[")[2]
            t32, t64 = (statistics.median(times[p]) for p in ("float32", "float64"))
            same = found["float32"]["gains"] == found["float64"]["gains"]
            print(f"tune {c}: budget {budget}, {plants} plants of scenario 1 (80 s): float32 "
                  f"{t32:.1f} s, float64 {t64:.1f} s, float64 / float32 {t64 / t32:.2f}; "
                  f"objective (float64) default {found['float64']['objective_default']:.4g}, "
                  f"tuned {found['float32']['objective_tuned']:.4g} (float32 search) and "
                  f"{found['float64']['objective_tuned']:.4g} (float64 search); the same gains: "
                  f"{same}; engines {json.dumps(found['float32']['engine'])}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--controllers", default=",".join(FLOAT32_CONTROLLERS))
    ap.add_argument("--errors", action="store_true")
    ap.add_argument("--ten-thousand", action="store_true")
    ap.add_argument("--audit", action="store_true")
    ap.add_argument("--tune", action="store_true")
    ap.add_argument("--budget", type=int, default=60)
    ap.add_argument("--plants", type=int, default=8)
    args = ap.parse_args()
    names = [c for c in args.controllers.split(",") if c]
    if args.errors:
        errors()
    elif args.ten_thousand:
        ten_thousand(precision="float32")
    elif args.audit:
        audit(names)
    elif args.tune:
        tune_side_by_side(names, args.budget, args.plants, args.rounds)
    else:
        side_by_side(args.runs, args.rounds, names)


if __name__ == "__main__":
    main()
