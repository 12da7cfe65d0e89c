"""Engine throughput: one warm 80 s run of scenario 1 at 1 kHz, and batches with both cores.

Run:  python benchmarks/engine_throughput.py [--runs 1000] [--plant chapter|rigid_body]
      python benchmarks/engine_throughput.py --lanes [--runs 1000] [--rounds 3] [--repeats 1]
      python benchmarks/engine_throughput.py --ten-thousand
      python benchmarks/engine_throughput.py --parts [--runs 1000] [--rounds 3] [--only PART ...]
      python benchmarks/engine_throughput.py --openloop [--runs 1000] [--rounds 3]
      python benchmarks/engine_throughput.py --compare-with ../v020 [--rounds 3] [--runs 200]
Prints steps per second (single run, best of 20) and vehicle-steps per second (batch, best of
--repeats) and the batch's peak resident memory, for each of the three chapter controllers.
--compare-with TREE runs this measurement and TREE's own benchmarks/engine_throughput.py (e.g. a
worktree of 0.2.0) in alternating subprocesses, --rounds times each, and prints the ratios of the
medians (new / TREE), side by side on the same machine and minutes. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

from quadrobust.control.contract import controller_names, get_controller
from quadrobust.engine import kernel
from quadrobust.engine import layout as E
from quadrobust.engine.simulate import (
    prepare_batch,
    run_prepared,
    simulate_batch,
    single_run_arguments,
)
from quadrobust.lanes import W
from quadrobust.model import layout as L
from quadrobust.model.actuators import apply_actuators
from quadrobust.model.parts import get_plant
from quadrobust.model.vehicle import derive, load_vehicle
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import LoadedScenario, load_scenario

PARTS = ("rigid_body", "realistic", "motors", "motors_mixed", "turbulence", "sensors", "latency",
         "euler", "heun")
LINE = re.compile(r"^(\w+)\s+single run:\s+([\d.]+) M steps/s.*batch of \d+:\s+([\d.]+) M")


def single(name: str, plant: str = "chapter", repeats: int = 20, duration: float = 80.0) -> float:
    """Best-of-`repeats` steps per second of one warm run of scenario 1 (no log)."""
    loaded = load_scenario("scenario1", duration=duration)
    c = compile_scenario(loaded)
    ctrl = get_controller(name)
    p = apply_actuators(loaded.vehicle.pack(), loaded.config.actuators)
    best = np.inf
    for _ in range(repeats):
        args = single_run_arguments(c, ctrl, ctrl.default_gains, get_plant(plant), p, p,
                                    log_every=0)
        t0 = time.perf_counter()
        kernel.simulate_one(*args.values())
        best = min(best, time.perf_counter() - t0)
        st = args["status"]
        if st[0] != E.STATUS_OK or st[1] != c.n_steps:  # a stopped run would time too little
            raise RuntimeError(f"{name}: the benchmark run stopped early: {st}")
    return c.n_steps / best


def batch(name: str, runs: int, repeats: int = 3, plant: str = "chapter",
          lanes: bool = True) -> tuple[float, float]:
    """Best-of-`repeats` vehicle-steps per second of a batch of `runs` flights of scenario 1
    (sampled masses, metrics only, all threads); the minimum time, as for the single run, since
    this shared VM's noise only ever adds time. lanes=False: the per-vehicle batch."""
    loaded = load_scenario("scenario1")
    rng = np.random.default_rng(0)
    plants = [load_vehicle("A", {"mass": float(m)}) for m in rng.uniform(0.44, 0.53, runs)]
    simulate_batch(loaded, name, plants=plants[:2], nominals=[loaded.vehicle] * 2,
                   plant_model=plant, lanes=lanes)  # warm
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = simulate_batch(loaded, name, plants=plants, nominals=[loaded.vehicle] * runs,
                             plant_model=plant, lanes=lanes)
        best = min(best, time.perf_counter() - t0)
        assert np.all(res.status[:, 0] == 0)
    return runs * 80_000 / best, best


def lanes_side_by_side(runs: int, repeats: int, rounds: int = 3) -> None:
    """The lane batch against the per-vehicle batch, alternated in this process for `rounds`
    rounds (this VM is shared and noisy: the ratio of the medians, both sides the same
    minutes), each controller with a lane form; and the batches' results compared bit for
    bit."""
    loaded = load_scenario("scenario1")
    rng = np.random.default_rng(0)
    plants = [load_vehicle("A", {"mass": float(m)}) for m in rng.uniform(0.44, 0.53, runs)]
    print(f"lane batch (W = {W}) against the per-vehicle batch: {runs} x 80 s scenario-1 runs, "
          f"metrics only, {numba.get_num_threads()} threads; best of {repeats} per round, "
          f"{rounds} rounds")
    # the feedback laws (the open-loop player drifts off on these plants: --openloop)
    for name in [n for n in controller_names() if get_controller(n).step_lanes is not None
                 and get_controller(n).schedule_columns == 0]:
        got: dict[bool, list[float]] = {True: [], False: []}
        for _ in range(rounds):
            for lanes in (True, False):
                got[lanes].append(batch(name, runs, repeats, lanes=lanes)[0])
        a = simulate_batch(loaded, name, plants=plants[:64], nominals=[loaded.vehicle] * 64)
        b = simulate_batch(loaded, name, plants=plants[:64], nominals=[loaded.vehicle] * 64,
                           lanes=False)
        same = np.array_equal(a.accumulators, b.accumulators) and np.array_equal(a.status,
                                                                                 b.status)
        med = {k: statistics.median(v) for k, v in got.items()}
        print(f"{name:7s} lanes {med[True] / 1e6:6.2f} M vehicle-steps/s, per-vehicle "
              f"{med[False] / 1e6:6.2f} M, ratio {med[True] / med[False]:5.2f} (rounds: "
              + ", ".join(f"{x / y:.2f}" for x, y in zip(got[True], got[False], strict=True))
              + f"); engine '{a.engine}'; bit-identical on 64 runs: {same}", flush=True)


SENSED = """
[sensors]
latency = 2
sample_rate = 500.0
position = { noise = 0.002 }
velocity = { noise = 0.02 }
attitude = { noise = 0.003 }
rate = { noise = 0.04, bias_walk = 0.05 }
"""


def _part_batches(runs: int, tmp: Path) -> dict[str, tuple[LoadedScenario, dict[str, Any]]]:
    """The parts beyond the chapter's perfect plant, each on 20 s runs with sampled masses: the
    rigid-body plant (scenario 1), scenario1_realistic (rigid body, rotor limits, 20 ms motors,
    motion-capture noise and latency; every run its own stream), first-order motors (tau 20
    ms, scenario 1), Dryden turbulence (helix_turbulence, every run its own stream), the
    "sensors" model on all twelve readings (scenario 1, every run its own stream), the same
    with latencies of 0-40 periods (40 ms at 1 kHz, beyond the 20 that the lane block once
    held: a reading ring of 41; from about 55 periods BsC diverges, and a block flies until its
    last lane stops), the chapter plant under the Euler and Heun tableaux (scenario 1), and
    the motors of every other run taken out after preparing the batch (motors_mixed: runs with
    and without motor dynamics, each kind in blocks of its own)."""
    from quadrobust.model.random_streams import key_entries, spawn_keys
    from quadrobust.model.sensing import SENSORS
    from quadrobust.model.weather import WEATHER

    rng = np.random.default_rng(0)

    def plants(loaded: LoadedScenario) -> np.ndarray:
        p = np.tile(loaded.vehicle.pack(), (runs, 1))
        p[:, L.P.mass] = rng.uniform(0.44, 0.53, runs)
        return derive(p)

    keys = np.stack([key_entries(spawn_keys(3, i)) for i in range(runs)])
    base = load_scenario("scenario1", duration=20.0)
    act = base.config.actuators.model_copy(update={"motor_time_constant": 0.02})
    motors = LoadedScenario(base.config.model_copy(update={"actuators": act}), base.vehicle,
                            base.source)
    turb = load_scenario("helix_turbulence", duration=20.0)
    weather = np.tile(compile_scenario(turb).weather.weather, (runs, 1))
    weather[:, WEATHER.span("key")] = keys
    path = tmp / "sensed.toml"
    builtin = Path(__file__).resolve().parents[1] / "src/quadrobust/scenario/builtin"
    path.write_text((builtin / "scenario1.toml").read_text(encoding="utf-8").replace(
        'name = "scenario1"', 'name = "sensed"') + SENSED, encoding="utf-8")
    sensed = load_scenario(str(path), duration=20.0)
    sensors = np.tile(compile_scenario(sensed).weather.sensors, (runs, 1))
    sensors[:, SENSORS.span("key")] = keys
    late = sensors.copy()
    late[:, SENSORS.at.latency] = rng.integers(0, 41, runs)
    tableaux = {}
    for integrator in ("euler", "heun"):
        sim = base.config.simulation.model_copy(update={"integrator": integrator})
        tableaux[integrator] = LoadedScenario(base.config.model_copy(update={"simulation": sim}),
                                              base.vehicle, base.source)
    real = load_scenario("scenario1_realistic", duration=20.0)
    real_sensors = np.tile(compile_scenario(real).weather.sensors, (runs, 1))
    real_sensors[:, SENSORS.span("key")] = keys
    return {"rigid_body": (base, {"plants": plants(base), "plant_model": "rigid_body"}),
            "realistic": (real, {"plants": plants(real), "sensors": real_sensors}),
            "motors": (motors, {"plants": plants(motors)}),
            "motors_mixed": (motors, {"plants": plants(motors), "edit": _without_every_other_motor}),
            "turbulence": (turb, {"plants": plants(turb), "weather": weather}),
            "sensors": (sensed, {"plants": plants(sensed), "sensors": sensors}),
            "latency": (sensed, {"plants": plants(sensed), "sensors": late}),
            **{name: (tab, {"plants": plants(tab)}) for name, tab in tableaux.items()}}


def _without_every_other_motor(runs: Any) -> None:
    """Prepared runs 0, 2, 4, ... without motor dynamics (the batch a sweep over
    motor_time_constant from 0 gives, made here by editing the prepared runs)."""
    runs.plants[::2, L.P.motor_tau] = 0.0
    runs.plants[:] = derive(runs.plants.copy())


def _fly(loaded: LoadedScenario, name: str, lanes: bool, kw: dict[str, Any]) -> Any:
    """simulate_batch, with the part's edit of the prepared runs where it has one."""
    kw = dict(kw)
    edit = kw.pop("edit", None)
    setup, runs = prepare_batch(loaded, name, **kw)
    if edit is not None:
        edit(runs)
    return run_prepared(setup, runs, lanes=lanes)


def lanes_against_per_vehicle(fly: Any, rounds: int, steps: int) -> tuple[dict, dict, bool, dict]:
    """fly(lanes) for the lane batch and the per-vehicle batch, alternated `rounds` times:
    (median vehicle-steps/s by engine, every round's rates, whether every round gave the same
    status and accumulators in both, the last round's results)."""
    got: dict[bool, list[float]] = {True: [], False: []}
    same = True
    res: dict[bool, Any] = {}
    for _ in range(rounds):
        for lanes in (True, False):
            t0 = time.perf_counter()
            res[lanes] = fly(lanes)
            got[lanes].append(steps / (time.perf_counter() - t0))
        same &= np.array_equal(res[True].accumulators, res[False].accumulators)
        same &= np.array_equal(res[True].status, res[False].status)
    return {k: statistics.median(v) for k, v in got.items()}, got, same, res


def parts_side_by_side(runs: int, rounds: int, only: list[str] | None = None) -> None:
    """Lanes against the per-vehicle batch with motors, turbulence and sensors, alternated in
    this process (the ratio of the medians of `rounds` rounds), BsC and SMC; bit-identity of
    the two batches checked on every round. `only`: these parts alone."""
    import tempfile

    print(f"lane batch (W = {W}) against the per-vehicle batch with the parts: {runs} x 20 s "
          f"runs, metrics only, {numba.get_num_threads()} threads, {rounds} rounds")
    with tempfile.TemporaryDirectory() as tmp:
        batches = _part_batches(runs, Path(tmp))
        for part, (loaded, kw) in batches.items():
            if only and part not in only:
                continue
            for name in ("bsc", "smc"):
                few = {k: v[:W] if isinstance(v, np.ndarray) else v for k, v in kw.items()}
                _fly(loaded, name, True, few)  # warm
                _fly(loaded, name, False, few)
                med, got, same, res = lanes_against_per_vehicle(
                    lambda lanes, name=name, loaded=loaded, kw=kw: _fly(loaded, name, lanes, kw),
                    rounds, runs * 20_000)
                print(f"{part:12s} {name:4s} lanes {med[True] / 1e6:6.2f} M vehicle-steps/s, "
                      f"per-vehicle {med[False] / 1e6:6.2f} M, ratio {med[True] / med[False]:5.2f}"
                      f" (rounds: " + ", ".join(f"{x / y:.2f}" for x, y in
                                                zip(got[True], got[False], strict=True))
                      + f"); engine '{res[True].engine}'; bit-identical: {same}", flush=True)


def openloop_side_by_side(runs: int, rounds: int) -> None:
    """The open-loop player's default schedule (the hover thrust of vehicle set A) on `runs`
    vehicles whose masses differ by up to 2 %, 20 s of scenario 1 without its disturbances, one
    prepared batch flown by both engines alternately (the lanes find its one schedule in the
    runs' memory, the per-vehicle batch copies that memory: each engine's own cost)."""
    loaded = load_scenario("scenario1", duration=20.0)
    rng = np.random.default_rng(0)
    plants = [load_vehicle("A", {"mass": float(m)}) for m in rng.uniform(0.476, 0.496, runs)]
    setup, prepared = prepare_batch(loaded, "openloop", plants=plants,
                                    nominals=[loaded.vehicle] * runs,
                                    dist_scale=np.zeros((runs, 6)))
    few = prepared.take(slice(0, W))
    run_prepared(setup, few)  # warm
    run_prepared(setup, few, lanes=False)
    med, got, same, res = lanes_against_per_vehicle(
        lambda lanes: run_prepared(setup, prepared, lanes=lanes), rounds, runs * 20_000)
    flown = int(np.sum(res[True].status[:, 0] == 0))
    print(f"openloop {runs} x 20 s ({flown} flew the whole run): lanes {med[True] / 1e6:6.2f} M "
          f"vehicle-steps/s, per-vehicle {med[False] / 1e6:6.2f} M, ratio "
          f"{med[True] / med[False]:5.2f} (rounds: " + ", ".join(
              f"{x / y:.2f}" for x, y in zip(got[True], got[False], strict=True))
          + f"); engine '{res[True].engine}'; bit-identical: {same}", flush=True)


def ten_thousand(name: str = "bsc", runs: int = 10_000, precision: str = "float64") -> None:
    """10,000 runs of scenario 1 (80 s each), one controller, metrics only: wall time from the
    packed inputs to the metrics, and this process's peak resident memory (in `precision`,
    engine/precision.py)."""
    loaded = load_scenario("scenario1")
    rng = np.random.default_rng(0)
    p = np.tile(loaded.vehicle.pack(), (runs, 1))
    p[:, L.P.mass] = rng.uniform(0.44, 0.53, runs)
    p = derive(p)
    simulate_batch(loaded, name, plants=p[:8], precision=precision)  # warm
    t0 = time.perf_counter()
    res = simulate_batch(loaded, name, plants=p, precision=precision)
    wall = time.perf_counter() - t0
    metrics = [res.metrics(i) for i in range(runs)]
    total = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{runs} runs of scenario 1, {name}, {precision}, metrics only: {wall:.1f} s in the kernel, "
          f"{total:.1f} s with the metrics of every run; engine '{res.engine}'; "
          f"{sum(m['rmse_pos'] > 0 for m in metrics)} runs with metrics; peak resident memory "
          f"{peak:.0f} MiB")


def measure(runs: int, repeats: int, plant: str) -> None:
    print(f"machine: {platform.processor() or platform.machine()}, {numba.config.NUMBA_NUM_THREADS}"
          f" threads, numba {numba.__version__}, python {platform.python_version()}; plant {plant}")
    for name in ("bsc", "smc", "pidsmc"):
        sps = single(name, plant)
        vps, dt = batch(name, runs, repeats, plant)
        print(f"{name:7s} single run: {sps / 1e6:6.2f} M steps/s ({80_000 / sps * 1e3:5.1f} ms per"
              f" 80 s run); batch of {runs}: {vps / 1e6:6.2f} M vehicle-steps/s ({dt:.1f} s)",
              flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this process: {peak:.0f} MiB (metrics only, no logs)")


def _run_tree(tree: Path, runs: int, repeats: int) -> dict[str, tuple[float, float]]:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    out = subprocess.run([sys.executable, str(tree / "benchmarks" / "engine_throughput.py"),
                          "--runs", str(runs), "--repeats", str(repeats)], env=env,
                         capture_output=True, text=True, check=True).stdout
    found = {}
    for line in out.splitlines():
        m = LINE.match(line.strip())
        if m:
            found[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return found


def compare(other: Path, rounds: int, runs: int, repeats: int) -> None:
    here = Path(__file__).resolve().parents[1]
    results: dict[str, list[dict[str, tuple[float, float]]]] = {"new": [], "old": []}
    for r in range(rounds):  # alternate, so that both see the same minutes of this shared VM
        for key, tree in (("new", here), ("old", other)):
            results[key].append(_run_tree(tree, runs, repeats))
            print(f"round {r + 1} {key} ({tree}): {results[key][-1]}", flush=True)
    print(f"medians over {rounds} rounds, M steps/s (single) and M vehicle-steps/s (batch of "
          f"{runs}); ratio = new / old")
    for name in ("bsc", "smc", "pidsmc"):
        cols = []
        for i, what in enumerate(("single", "batch")):
            new = statistics.median(x[name][i] for x in results["new"])
            old = statistics.median(x[name][i] for x in results["old"])
            cols.append(f"{what} {new:5.2f} vs {old:5.2f} ({new / old:5.3f})")
        print(f"{name:7s} " + "; ".join(cols))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3, help="batches timed per controller (best)")
    ap.add_argument("--plant", default="chapter", help="chapter or rigid_body")
    ap.add_argument("--compare-with", type=Path, default=None,
                    help="a source tree (worktree) of another version to measure side by side")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--lanes", action="store_true",
                    help="the lane batch against the per-vehicle batch, side by side")
    ap.add_argument("--ten-thousand", action="store_true",
                    help="10,000 runs of scenario 1, one controller, metrics only")
    ap.add_argument("--openloop", action="store_true",
                    help="the open-loop player, lanes against the per-vehicle batch")
    ap.add_argument("--parts", action="store_true",
                    help="lanes against per-vehicle with motors, turbulence and sensors")
    ap.add_argument("--only", nargs="+", default=None, metavar="PART", choices=PARTS,
                    help="with --parts: these parts alone (" + " ".join(PARTS) + ")")
    args = ap.parse_args()
    if args.openloop:
        openloop_side_by_side(args.runs, args.rounds)
    elif args.parts:
        parts_side_by_side(args.runs, args.rounds, args.only)
    elif args.lanes:
        lanes_side_by_side(args.runs, args.repeats, args.rounds)
    elif args.ten_thousand:
        ten_thousand()
    elif args.compare_with is not None:
        compare(args.compare_with.resolve(), args.rounds, args.runs, args.repeats)
    else:
        measure(args.runs, args.repeats, args.plant)


if __name__ == "__main__":
    main()
