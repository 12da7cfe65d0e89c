"""Metrics of whole runs: the windows and events of spec §7 applied to a Result."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadrobust.analysis.events import scenario_events
from quadrobust.analysis.metrics import Event, event_metrics, window_metrics
from quadrobust.control.contract import get_controller
from quadrobust.engine.result import Result
from quadrobust.scenario.config import LoadedScenario

TRANSIENT_END = 5.0  # s: the transient window [0, 5) (spec §7)


@dataclass
class RunRecord:
    """One run with its metrics: windows (name -> metrics), event rows, and a summary row."""

    variant: str
    scenario: str
    controller: str
    result: Result
    loaded: LoadedScenario
    events: list[Event]
    windows: dict[str, dict[str, float]]
    event_rows: list[dict[str, Any]]
    summary: dict[str, Any] = field(default_factory=dict)


def signals(result: Result) -> dict[str, np.ndarray]:
    sig = {name: result[name] for name in result.columns}
    plant = result.config["plant"]
    b, d, l = plant.thrust_factor, plant.drag_factor, plant.arm_length
    u_m, u_phi, u_th, u_psi = sig["u_m"], sig["u_phi"], sig["u_theta"], sig["u_psi"]
    # commanded squared rotor speeds from the applied inputs (spec §1.3 inverse)
    sig["w1_sq"] = u_m / (4 * b) - u_th / (2 * b * l) - u_psi / (4 * d)
    sig["w2_sq"] = u_m / (4 * b) - u_phi / (2 * b * l) + u_psi / (4 * d)
    sig["w3_sq"] = u_m / (4 * b) + u_th / (2 * b * l) - u_psi / (4 * d)
    sig["w4_sq"] = u_m / (4 * b) + u_phi / (2 * b * l) + u_psi / (4 * d)
    return sig


def _aggregate(rows: list[dict[str, Any]], kind: tuple[str, ...], key: str,
               axes: tuple[str, ...]) -> float:
    vals = [r[key] for r in rows if r["kind"] in kind and r["axis"] in axes and key in r]
    if not vals:
        return float("nan")
    if any(np.isnan(v) for v in vals):
        return float("inf")  # some event never settled
    return float(np.mean(vals))


def analyse(result: Result, loaded: LoadedScenario, variant: str = "baseline") -> RunRecord:
    sig = signals(result)
    plant = result.config["plant"]
    dt = loaded.config.simulation.control_period
    t = sig["t"]
    # samples k = 0..N-1 (the inputs of the final logged sample t_N act over no period), the
    # same samples as the in-kernel accumulators; a diverged run ends at its stop time
    end = float(result.t_stop) if result.t_stop > 0 or t.size == 0 else float(t[-1]) + dt
    mg = plant.mass * plant.gravity
    act = loaded.config.actuators  # the scenario's [actuators] limits win, as in the kernel
    limits = (plant.omega_max if act.omega_max is None else act.omega_max,
              plant.rotor_limits.omega_min if act.omega_min is None else act.omega_min)
    windows = {
        "all": window_metrics(sig, dt, t < end, mg, *limits),
        "transient": window_metrics(sig, dt, t < TRANSIENT_END, mg, *limits),
        "steady": window_metrics(sig, dt, t >= end / 2, mg, *limits),
    }
    events = scenario_events(loaded)
    rows = event_metrics(sig, events, end)
    pos = ("x", "y", "z")
    summary: dict[str, Any] = {
        "variant": variant, "scenario": loaded.name, "controller": result.controller,
        "status": result.status,
        **windows["all"],
        "rmse_pos_transient": windows["transient"]["rmse_pos"],
        "rmse_pos_steady": windows["steady"]["rmse_pos"],
        "settling_time_start": _aggregate(rows, ("start",), "settling_time", pos),
        "settling_time_steps": _aggregate(rows, ("step",), "settling_time", ("psi",)),
        "overshoot_start_pct": _aggregate(rows, ("start",), "overshoot_pct", pos),
        "peak_deviation_disturbance": _aggregate(rows, ("disturbance",), "peak_deviation", pos),
        "recovery_time_disturbance": _aggregate(rows, ("disturbance",), "recovery_time", pos),
        "mean_abs_ess_events": float(np.mean([abs(r["ess"]) for r in rows
                                              if r["axis"] in pos])) if rows else float("nan"),
        "disturbance_feedforward_oracle": bool(
            get_controller(result.controller).oracle(result.config["gains"])),
    }
    return RunRecord(variant, loaded.name, result.controller, result, loaded, events, windows,
                     rows, summary)

