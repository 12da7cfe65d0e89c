"""Side-by-side throughput: quadrobust, crazyflow and RotorPy flying a closed-loop flight.

Install the peers into the same environment with the optional extra, then run:

    pip install ".[bench]"            # crazyflow (JAX, MuJoCo MJX) and rotorpy from PyPI
    OPENBLAS_NUM_THREADS=1 python benchmarks/peers.py   # --batch-seconds 10 --batches 1,100,...

What each tool flies (the closest each offers to one flight of the chapter):
- quadrobust: scenario 1 (80 s, 1 kHz control, RK4, float64) with each of BsC, SMC and PIDSMC;
  batches of the same flight with sampled masses (metrics only, both cores), timed end to end and
  kernel only.
- crazyflow: its default drone (cf21B_500) under its on-board state controller holding a set-point
  for 80 s at 500 Hz (Euler, float32, jitted lax.scan over all steps); batches via n_worlds.
- RotorPy: the Crazyflie under SE3Control with a hover trajectory at 500 Hz; its simulator is plain
  Python, so it flies a shorter flight (--rotorpy-seconds) and batches are not run.
Prints steps per second, the real-time factor and vehicle-steps per second, and the ratios.
"""

from __future__ import annotations

import os

os.environ.setdefault("SCIPY_ARRAY_API", "1")  # crazyflow requires it before scipy is imported

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

CONTROLLERS = ("bsc", "smc", "pidsmc")


def quadrobust_single(controller: str, seconds: float = 80.0) -> float:
    from engine_throughput import single  # same folder: one copy of the timing loop

    return single(controller, duration=seconds)


def quadrobust_batch(controller: str, n: int, seconds: float) -> tuple[float, float]:
    """(end to end, kernel only) vehicle-steps/s of a batch of n flights with sampled masses.

    End to end times simulate_batch (scenario compilation, packing, result tables); kernel only
    times the prange kernel on prepared arrays, which is how crazyflow's sim.step is timed."""
    from quadrobust.control.contract import get_controller
    from quadrobust.engine import kernel
    from quadrobust.engine import layout as E
    from quadrobust.engine.simulate import simulate_batch
    from quadrobust.model.vehicle import load_vehicle
    from quadrobust.scenario.compile import compile_scenario
    from quadrobust.scenario.config import load_scenario

    loaded = load_scenario("scenario1", duration=seconds)
    rng = np.random.default_rng(0)
    plants = np.stack([load_vehicle("A", {"mass": float(m)}).pack()
                       for m in rng.uniform(0.44, 0.53, n)])
    nominal = np.tile(loaded.vehicle.pack(), (n, 1))
    simulate_batch(loaded, controller, plants=plants[:2], nominals=nominal[:2])
    t0 = time.perf_counter()
    simulate_batch(loaded, controller, plants=plants, nominals=nominal)
    end_to_end = n * seconds * 1000 / (time.perf_counter() - t0)

    c = compile_scenario(loaded)
    ctrl = get_controller(controller)
    gains = np.tile(ctrl.pack(ctrl.default_gains), (n, 1))
    memory = np.stack([ctrl.init_memory(ctrl.default_gains, c.t)] * n)
    tab = [np.ascontiguousarray(x) for x in (c.tableau.a, c.tableau.b, c.tableau.c)]
    logs = np.zeros((n, 0, E.N_LOG_BASE + len(ctrl.diagnostics)))
    acc, status = np.zeros((n, E.N_ACCUMULATORS)), np.zeros((n, E.N_STATUS))
    work = np.zeros((n, kernel.work_size(tab[1].size)))
    t0 = time.perf_counter()
    kernel.simulate_batch(ctrl.step, np.tile(c.x0, (n, 1)), plants, nominal, gains, memory,
                          c.reference, c.disturbance_stages, c.disturbance_samples,
                          np.ones((n, 6)), c.control_period, 1, *tab, 1e4, 1e3, 1, logs, acc,
                          status, work)
    kernel_only = n * c.n_steps / (time.perf_counter() - t0)
    if not np.all(status[:, 0] == E.STATUS_OK):
        raise RuntimeError(f"{controller}: a benchmark flight stopped early")
    return end_to_end, kernel_only


def crazyflow_rate(n_worlds: int, seconds: float) -> float:
    import jax
    from crazyflow.control import Control
    from crazyflow.sim import Sim

    sim = Sim(n_worlds=n_worlds, n_drones=1, control=Control.state, freq=500, state_freq=100)
    sim.reset()
    cmd = np.zeros((n_worlds, 1, 16))
    cmd[..., 2] = 1.0
    sim.state_control(cmd)
    steps = int(seconds * sim.freq)
    sim.step(steps)  # compile for this n_steps
    jax.block_until_ready(sim.data.states.pos)
    sim.reset()
    sim.state_control(cmd)
    t0 = time.perf_counter()
    sim.step(steps)
    jax.block_until_ready(sim.data.states.pos)
    return n_worlds * steps / (time.perf_counter() - t0)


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
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", default="1,100,1000,10000")
    ap.add_argument("--batch-seconds", type=float, default=10.0,
                    help="flight length of the batch runs (vehicle-steps/s does not depend on it)")
    ap.add_argument("--rotorpy-seconds", type=float, default=4.0)
    args = ap.parse_args()
    sizes = [int(s) for s in args.batches.split(",")]
    print(f"machine: {platform.machine()} {platform.processor()}, python {platform.python_version()}")
    q1 = {name: quadrobust_single(name) for name in CONTROLLERS}
    c1 = crazyflow_rate(1, 80.0)
    r1 = rotorpy_rate(args.rotorpy_seconds)
    print("single vehicle, 80 s flight (RotorPy: shorter flight, same rate)")
    rows = [(f"quadrobust {n}", q1[n], 1000) for n in CONTROLLERS]
    for name, rate, hz in rows + [("crazyflow", c1, 500), ("RotorPy", r1, 500)]:
        print(f"  {name:18s} {rate / 1e6:8.3f} M steps/s   real-time factor {rate / hz:10.1f}")
    for n in CONTROLLERS:
        print(f"  ratio quadrobust {n} / crazyflow: {q1[n] / c1:.1f}x;  / RotorPy: "
              f"{q1[n] / r1:.0f}x")
    print(f"batches ({args.batch_seconds:g} s flights), vehicle-steps per second; quadrobust end "
          "to end (simulate_batch) / kernel only (as crazyflow's sim.step is timed)")
    for n in sizes:
        c = crazyflow_rate(n, args.batch_seconds)
        parts = []
        for name in CONTROLLERS:
            e2e, k = quadrobust_batch(name, n, args.batch_seconds)
            parts.append(f"{name} {e2e / 1e6:6.2f}/{k / 1e6:6.2f} M ({e2e / c:4.1f}x/{k / c:4.1f}x)")
        print(f"  N = {n:6d}: crazyflow {c / 1e6:6.2f} M; " + "; ".join(parts))

if __name__ == "__main__":
    main()
