"""Batches where many runs diverge: the lane batch packed again between spans, the lane batch
without that packing, the lane batch in one span (as before the spans), and the per-vehicle
batch, alternated in this process.

Run:  python benchmarks/diverging_lanes.py [--runs 1000] [--rounds 3] [--controller bsc]
                                            [--repack-at 0.75] [--spans 16]
Three batches of 20 s runs with sampled masses, metrics only: scenario 1 as it is (no run
diverges: what the spans cost), scenario 1 with a sensor latency of
0-100 control periods per run (the "sensors" model of engine_throughput.py; BsC diverges from
about 55 periods on), and scenario 1 with each run's disturbance scaled by a factor drawn
log-uniformly from 1 to 300 (the larger factors diverge, the largest first). A block of lanes
flies until its last lane stops; engine/lane_spans.py packs the lanes still flying into fewer
blocks between spans. "unpacked" sets REPACK_AT to 0 (never pack again), "one span" SPANS to
1 and MIN_SPAN beyond the flight. Prints the share of runs that diverged, the median rates of
`rounds` rounds, the ratios and whether all four gave the same bits on every round. Not part
of the test suite.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from engine_throughput import SENSED  # benchmarks/, this script's folder

from quadrobust.engine import lane_spans
from quadrobust.engine import layout as E
from quadrobust.engine.simulate import simulate_batch
from quadrobust.lanes import W
from quadrobust.model import layout as L
from quadrobust.model.random_streams import key_entries, spawn_keys
from quadrobust.model.sensing import SENSORS
from quadrobust.model.vehicle import derive
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario

DURATION = 20.0


def batches(runs: int, tmp: Path) -> dict[str, tuple]:
    rng = np.random.default_rng(0)
    base = load_scenario("scenario1", duration=DURATION)
    p = np.tile(base.vehicle.pack(), (runs, 1))
    p[:, L.P.mass] = rng.uniform(0.44, 0.53, runs)
    p = derive(p)
    path = tmp / "sensed.toml"
    builtin = Path(__file__).resolve().parents[1] / "src/quadrobust/scenario/builtin"
    path.write_text((builtin / "scenario1.toml").read_text(encoding="utf-8").replace(
        'name = "scenario1"', 'name = "sensed"') + SENSED, encoding="utf-8")
    sensed = load_scenario(str(path), duration=DURATION)
    sensors = np.tile(compile_scenario(sensed).weather.sensors, (runs, 1))
    sensors[:, SENSORS.span("key")] = np.stack([key_entries(spawn_keys(3, i))
                                                 for i in range(runs)])
    sensors[:, SENSORS.at.latency] = rng.integers(0, 101, runs)
    scale = np.exp(rng.uniform(0.0, np.log(300.0), runs))
    return {"none diverge": (base, {"plants": p}),
            "latency 0-100": (sensed, {"plants": p, "sensors": sensors}),
            "disturbance x1-300": (base, {"plants": p, "dist_scale": np.repeat(scale[:, None],
                                                                               6, axis=1)})}


def fly(loaded, name: str, engine: str, kw: dict):  # type: ignore[no-untyped-def]
    saved = lane_spans.REPACK_AT, lane_spans.SPANS, lane_spans.MIN_SPAN
    if engine in ("unpacked", "one span"):
        lane_spans.REPACK_AT = 0.0
    if engine == "one span":
        lane_spans.SPANS, lane_spans.MIN_SPAN = 1, 10**12
    try:
        return simulate_batch(loaded, name, lanes=engine != "per-vehicle", **kw)
    finally:
        lane_spans.REPACK_AT, lane_spans.SPANS, lane_spans.MIN_SPAN = saved


def main(runs: int, rounds: int, name: str) -> None:
    print(f"{name}, {runs} x {DURATION:g} s, W = {W}, {numba.get_num_threads()} threads, "
          f"{rounds} rounds; REPACK_AT {lane_spans.REPACK_AT}, spans of at least "
          f"{lane_spans.MIN_SPAN} samples, at most {lane_spans.SPANS}")
    engines = ("lanes", "unpacked", "one span", "per-vehicle")
    steps = runs * round(DURATION * 1000)
    with tempfile.TemporaryDirectory() as tmp:
        for label, (loaded, kw) in batches(runs, Path(tmp)).items():
            few = {k: v[:W] for k, v in kw.items()}
            for engine in engines:  # warm
                fly(loaded, name, engine, few)
            got: dict[str, list[float]] = {e: [] for e in engines}
            same = True
            for _ in range(rounds):
                res = {}
                for engine in engines:
                    t0 = time.perf_counter()
                    res[engine] = fly(loaded, name, engine, kw)
                    got[engine].append(steps / (time.perf_counter() - t0))
                for engine in engines[1:]:
                    same &= np.array_equal(res[engine].status, res["lanes"].status)
                    same &= np.array_equal(res[engine].accumulators, res["lanes"].accumulators)
            med = {e: statistics.median(v) for e, v in got.items()}
            diverged = np.mean(res["lanes"].status[:, 0] != E.STATUS_OK)
            stop = res["lanes"].status[res["lanes"].status[:, 0] != E.STATUS_OK, 2]
            when = (f", stopping at {np.percentile(stop, 10):.1f}-{np.percentile(stop, 90):.1f} s"
                    " (10th-90th percentile)" if stop.size else "")
            print(f"{label:20s} diverged {diverged:.0%}{when}", flush=True)
            print(f"{'':20s} lanes {med['lanes'] / 1e6:6.2f} M vehicle-steps/s, unpacked "
                  f"{med['unpacked'] / 1e6:6.2f} M, one span {med['one span'] / 1e6:6.2f} M, "
                  f"per-vehicle {med['per-vehicle'] / 1e6:6.2f} M", flush=True)
            print(f"{'':20s} lanes / unpacked {med['lanes'] / med['unpacked']:.2f}, lanes / "
                  f"one span {med['lanes'] / med['one span']:.2f}, lanes / per-vehicle "
                  f"{med['lanes'] / med['per-vehicle']:.2f}, one span / per-vehicle "
                  f"{med['one span'] / med['per-vehicle']:.2f}; bit-identical: {same}",
                  flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--controller", default="bsc")
    ap.add_argument("--repack-at", type=float, default=lane_spans.REPACK_AT,
                    help="engine/lane_spans.py's REPACK_AT for the 'lanes' batch")
    ap.add_argument("--spans", type=int, default=lane_spans.SPANS,
                    help="engine/lane_spans.py's SPANS for both lane batches")
    a = ap.parse_args()
    lane_spans.REPACK_AT, lane_spans.SPANS = a.repack_at, a.spans
    main(a.runs, a.rounds, a.controller)
