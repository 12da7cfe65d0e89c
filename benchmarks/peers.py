"""Side-by-side throughput: quadrobust, crazyflow and RotorPy, per simulated second.

Install the peers into the same environment with the optional extra, then run:

    pip install ".[bench]"            # crazyflow (JAX, MuJoCo MJX) and rotorpy from PyPI
    OPENBLAS_NUM_THREADS=1 python benchmarks/peers.py   # --batches 1000,10000 --seconds 10

Every case flies flights of the same length (--seconds) for the same number of vehicles, and
both tools are timed the same way: the best of --repeats timed flights, after a first flight
that compiles (quadrobust's kernels are cached, crazyflow's jitted lax.scan is compiled for the
step count). Throughput is simulated vehicle-seconds per wall-clock second, since the tools step
at different rates.
- quadrobust: scenario 1 (1 kHz control, RK4, float64) with each of BsC, SMC and PIDSMC; one
  vehicle on the single-run kernel, batches with sampled masses as Monte Carlo and sweeps fly them
  (`run_prepared`: the lane batch, both cores, metrics only); the engine is printed.
- crazyflow (each setting in a process of its own): its default drone (cf21B_500) under its
  on-board state controller holding a set-point, batched over n_worlds, at quadrobust's settings
  ("matched": RK4, float64, 1 kHz, its first-principles model with rotor dynamics) and at its
  fastest (Euler, float32, 500 Hz; the faster of its first-principles and so_rpy models).
  crazyflow flies its own model and controller: the same length, vehicles and timing, not the
  same physics.
- RotorPy: the Crazyflie under SE3Control with a hover trajectory at 500 Hz, plain Python, one
  vehicle, a shorter flight (--rotorpy-seconds).
"""

from __future__ import annotations

import os

os.environ.setdefault("SCIPY_ARRAY_API", "1")  # crazyflow requires it before scipy is imported

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

CONTROLLERS = ("bsc", "smc", "pidsmc")


def quadrobust_single(controller: str, seconds: float, repeats: int) -> float:
    """Best-of-`repeats` steps/s of one run (the single-run kernel, no log)."""
    from engine_throughput import single  # same folder: one copy of the timing loop

    return single(controller, repeats=repeats, duration=seconds)


def quadrobust_batch(controller: str, n: int, seconds: float, repeats: int) -> tuple[float, str]:
    """Best-of-`repeats` vehicle-steps/s of a batch of n flights of scenario 1 with sampled
    masses (metrics only, both cores), and the engine that flew it: the batch as Monte Carlo,
    sweeps and tuning fly it (run_prepared on prepared runs), the way crazyflow's sim.step is
    timed (after its compilation, on its allocated state)."""
    from quadrobust.engine.simulate import prepare_batch, run_prepared
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.config import load_scenario

    loaded = load_scenario("scenario1", duration=seconds)
    rng = np.random.default_rng(0)
    plants = [load_vehicle("A", {"mass": float(m)}) for m in rng.uniform(0.44, 0.53, n)]
    setup, runs = prepare_batch(loaded, controller, plants=plants, nominals=[loaded.vehicle] * n)
    run_prepared(setup, runs)  # warm
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_prepared(setup, runs)
        best = min(best, time.perf_counter() - t0)
    if not np.all(res.status[:, 0] == 0):
        raise RuntimeError(f"{controller}: a benchmark flight stopped early")
    return n * setup.comp.n_steps / best, res.engine


# crazyflow's settings: quadrobust's (RK4, float64, 1 kHz, its first-principles model with rotor
# dynamics) and its fastest (its defaults: Euler, float32, 500 Hz; the dynamics model that is
# fastest here, measured in each run)
CRAZYFLOW = {
    "matched": {"integrator": "rk4", "freq": 1000, "x64": True, "dynamics": "first_principles"},
    "fastest, first_principles": {"integrator": "euler", "freq": 500, "x64": False,
                                  "dynamics": "first_principles"},
    "fastest, so_rpy": {"integrator": "euler", "freq": 500, "x64": False, "dynamics": "so_rpy"},
}


def crazyflow_child(n_worlds: int, seconds: float, repeats: int, integrator: str, freq: int,
                    x64: bool, dynamics: str) -> float:
    """Best-of-`repeats` vehicle-steps/s of crazyflow holding a set-point under its state
    controller; run in a process of its own (JAX's float64 switch is process-wide)."""
    import jax

    jax.config.update("jax_enable_x64", x64)
    from crazyflow.control import Control
    from crazyflow.dynamics import Dynamics
    from crazyflow.sim import Sim
    from crazyflow.sim.integration import Integrator

    sim = Sim(n_worlds=n_worlds, n_drones=1, control=Control.state, freq=freq,
              integrator=Integrator(integrator), dynamics=Dynamics(dynamics))
    cmd = np.zeros((n_worlds, 1, 16))  # x, y, z, v, a, quaternion (x, y, z, w), body rates
    cmd[..., 2] = 1.0  # hold 1 m
    cmd[..., 12] = 1.0  # the identity attitude (all zeros is not a rotation: the state goes NaN)
    steps = int(seconds * sim.freq)
    best = np.inf
    for k in range(repeats + 1):  # the first compiles sim.step for this n_steps
        sim.reset()
        sim.state_control(cmd)
        jax.block_until_ready(sim.data.states.pos)
        t0 = time.perf_counter()
        sim.step(steps)
        jax.block_until_ready(sim.data.states.pos)
        if k:
            best = min(best, time.perf_counter() - t0)
    if not bool(np.all(np.isfinite(np.asarray(sim.data.states.pos)))):
        raise RuntimeError("crazyflow: a benchmark flight diverged")
    return n_worlds * steps / best


def crazyflow_rate(n_worlds: int, seconds: float, repeats: int, setting: str) -> float:
    """crazyflow_child in a subprocess of its own: vehicle-steps/s."""
    import json
    import subprocess
    import sys

    args = {"n_worlds": n_worlds, "seconds": seconds, "repeats": repeats, **CRAZYFLOW[setting]}
    out = subprocess.run([sys.executable, __file__, "--crazyflow-child", json.dumps(args)],
                         capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def rotorpy_rate(seconds: float) -> float:
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=HoverTraj(), sim_rate=500)
    t0 = time.perf_counter()
    env.run(t_final=seconds, plot=False, animate_bool=False, verbose=False)
    return seconds * 500 / (time.perf_counter() - t0)


def main() -> None:
    import json

    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", default="1000,10000")
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="flight length of every flight, both tools (the rate does not depend on it)")
    ap.add_argument("--repeats", type=int, default=3, help="timed flights per case, best kept, both tools")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--rotorpy-seconds", type=float, default=4.0)
    ap.add_argument("--crazyflow-child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.crazyflow_child:
        print(crazyflow_child(**json.loads(args.crazyflow_child)))
        return
    from quadrobust import vector_width

    sizes = [1, *(int(s) for s in args.batches.split(","))]
    names = args.controllers.split(",")
    print(f"machine: {platform.machine()} {platform.processor()}, python "
          f"{platform.python_version()}, {os.cpu_count()} cores; vector width: "
          f"{vector_width.setting}")
    print(f"flights of {args.seconds:g} s, best of {args.repeats} timed flights per case for both "
          "tools; simulated vehicle-seconds per wall-clock second (vehicle-steps/s over the step "
          "rate: quadrobust 1 kHz, RK4, float64)")
    for n in sizes:
        cf = {k: crazyflow_rate(n, args.seconds, args.repeats, k) for k in CRAZYFLOW}
        cf_sec = {k: v / CRAZYFLOW[k]["freq"] for k, v in cf.items()}
        fastest = max((k for k in CRAZYFLOW if k != "matched"), key=cf_sec.get)
        line = [f"N = {n:6d}: crazyflow matched {cf_sec['matched']:10.1f} s/s "
                f"({cf['matched'] / 1e6:.3f} M steps/s), fastest ({fastest}) "
                f"{cf_sec[fastest]:10.1f} s/s ({cf[fastest] / 1e6:.3f} M steps/s)"]
        for name in names:
            if n == 1:
                rate, engine = quadrobust_single(name, args.seconds, args.repeats), "single run"
            else:
                rate, engine = quadrobust_batch(name, n, args.seconds, args.repeats)
            q_sec = rate / 1000.0
            line.append(f"    quadrobust {name:7s} {q_sec:10.1f} s/s ({rate / 1e6:.2f} M steps/s, "
                        f"{engine}): {q_sec / cf_sec['matched']:6.1f}x matched, "
                        f"{q_sec / cf_sec[fastest]:5.2f}x fastest")
        print("\n".join(line), flush=True)
    try:
        r1 = rotorpy_rate(args.rotorpy_seconds)
    except ImportError:
        print("RotorPy: not installed (pip install \".[bench]\")")
    else:
        print(f"RotorPy (Crazyflie, SE3Control, 500 Hz, plain Python): {r1 / 500:.2f} s/s")


if __name__ == "__main__":
    main()
