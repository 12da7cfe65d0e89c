"""`quadrobust league`: every chosen controller through the suite, scored, ranked, written.

Each entry is one batch per controller (engine/simulate.py): one run, or for an entry with a
study the Monte Carlo plan of experiments/montecarlo.py, drawn once from the suite's seed and
flown by every controller (common random numbers). The metrics (league/suite.py: METRICS) come
from the engine's whole-run accumulators and, for the CVaR, from the logged position error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadrobust.control.contract import get_controller
from quadrobust.league.suite import METRICS, Entry, Scoring
from quadrobust.model import layout as L


@dataclass
class Flight:
    """One controller on one entry: the metrics, the run counts, the error trace (median over
    the completed runs) for the figures. worst and cvar use the logged |e_pos| from
    scoring.skip_initial on (the first seconds are the same convergence from the initial
    offset for every controller), at most half the entry's duration."""

    entry: str
    controller: str
    metrics: dict[str, float]
    runs: int
    failed: int
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    error: np.ndarray = field(default_factory=lambda: np.zeros(0))


def input_scales(p: np.ndarray) -> np.ndarray:
    """The hover scale of each input: m g; the torque of one rotor's hover thrust at the arm,
    l m g / 4 (roll, pitch); the yaw torque of two rotors' hover drag, d m g / (2 b)."""
    mg = p[L.P.mass] * p[L.P.gravity]
    return np.array([mg, p[L.P.arm] * mg / 4, p[L.P.arm] * mg / 4,
                     p[L.P.drag] * mg / (2 * p[L.P.thrust])])


def cvar(samples: np.ndarray, level: float) -> float:
    """Conditional value at risk: the mean of the samples at or above their `level` quantile
    (the mean of the worst 1 - level of them)."""
    if samples.size == 0:
        return math.nan
    q = np.quantile(samples, level)
    return float(np.mean(samples[samples >= q]))


def batch_plan(entry: Entry, loaded: Any, seed: int) -> dict[str, Any]:
    """The per-run inputs of an entry: none for a single run, the Monte Carlo plan otherwise."""
    if entry.study is None:
        return {"n_runs": entry.runs}
    from quadrobust.experiments.montecarlo import study_plan

    plan, base = study_plan(entry.study, loaded, entry.runs, seed, None,
                            source=f"entry '{entry.name}'")
    return {"plants": plan.plants, "nominals": np.tile(base.pack(), (entry.runs, 1)),
            "x0": plan.x0, "dist_scale": plan.scales, **plan.streams()}


def prepare_flight(entry: Entry, loaded: Any, controller: str, gains: Any, scoring: Scoring,
                   plan: dict[str, Any], comp: Any = None) -> tuple[Any, Any]:
    """The entry's batch for one controller, packed (engine/prepared.py), nothing flown."""
    from quadrobust.engine.simulate import prepare_batch

    return prepare_batch(loaded, get_controller(controller), gains=[gains] * entry.runs,
                         log_every=scoring.log_every, comp=comp, **plan)


def reduce_flight(entry: Entry, loaded: Any, controller: str, scoring: Scoring, res: Any
                  ) -> Flight:
    """The flown batch reduced to the league's metrics."""
    n = entry.runs
    cols = [res.columns.index(c) for c in ("x", "y", "z", "x_ref", "y_ref", "z_ref", "t")]
    scale = input_scales(loaded.vehicle.pack())
    dur = loaded.config.simulation.duration
    skip = min(scoring.skip_initial, 0.5 * dur)  # a short entry keeps its second half
    # a run fails if it diverges, or (where the entry's study states [failure]) if its 3-D RMSE
    # exceeds max_rmse_pos; the metrics are those of the runs that did not fail
    limit = (entry.study.failure.max_rmse_pos if entry.study is not None
             and "failure" in entry.study.model_fields_set else math.inf)
    run_metrics = [res.metrics(i) for i in range(n)]
    ok = [i for i in range(n) if res.status[i, 0] == 0 and run_metrics[i]["rmse_pos"] <= limit]
    per_run, errors = [], []
    for i in ok:
        m = run_metrics[i]
        rows = int(res.status[i, 3])
        log = res.logs[i, :rows]
        err = np.sqrt(np.sum((log[:, cols[0:3]] - log[:, cols[3:6]]) ** 2, axis=1))
        errors.append(err)
        late = err[log[:, cols[6]] >= skip]
        per_run.append((m["rmse_pos"], float(late.max()) if late.size else math.nan,
                        m["aero_energy"],
                        sum(m[f"tv_{u}"] / s for u, s in zip(L.INPUT_NAMES, scale, strict=True)),
                        m["infeasible_time"] / dur))
    if ok:
        arr = np.array(per_run)
        t_log = res.logs[ok[0], : errors[0].size, cols[6]]
        pooled = np.concatenate([e[t_log >= skip] for e in errors])
        metrics = {"rmse": float(arr[:, 0].mean()), "worst": float(arr[:, 1].max()),
                   "cvar": cvar(pooled, scoring.cvar_level), "energy": float(arr[:, 2].mean()),
                   "input_tv": float(arr[:, 3].mean()), "infeasible": float(arr[:, 4].mean())}
        trace = np.median(np.stack(errors), axis=0)
        t = t_log
    else:
        metrics = dict.fromkeys(METRICS[:-1], math.nan)
        trace, t = np.zeros(0), np.zeros(0)
    metrics["failure"] = (n - len(ok)) / n
    return Flight(entry.name, controller, metrics, n, n - len(ok), t.copy(), trace)


def table(flights: list[Flight], entries: list[str], controllers: list[str]) -> np.ndarray:
    """V[c, s, m] of the flights."""
    v = np.full((len(controllers), len(entries), len(METRICS)), math.nan)
    for f in flights:
        c, s = controllers.index(f.controller), entries.index(f.entry)
        v[c, s] = [f.metrics[m] for m in METRICS]
    return v
