"""The one table of metric labels, units, directions and long names, read by metric name.

Every metric has one entry: the whole-run metrics the engine computes for every run
(engine/result.py metrics_from_accumulators, and the run's stop time t_stop), the window metrics
(analysis/metrics.py window_metrics), the summary rows (analysis/runs.py) and the event rows
(analysis/metrics.py event_metrics). Units are in the human spelling of the reports ("m s^2",
"(N m)^2 s", "-" for a dimensionless number); io/units.py derives the UDUNITS-2 spelling of the
whole-run ones for the data files with udunits(). `better` says which value is best ("lower",
"higher", "zero": closest to zero for a signed error, or None where no value is better).
"""

from __future__ import annotations

from typing import NamedTuple

from quadrobust.analysis.signal_table import SIGNALS, SLIDING_UNITS, channel_unit


class Metric(NamedTuple):
    label: str
    unit: str
    better: str | None  # "lower", "higher", "zero" or None
    long_name: str
    whole_run: bool = False  # computed for every run by the engine; the data files carry it


AXES = ("x", "y", "z", "phi", "theta", "psi")
TRACKED = ("x", "y", "z", "psi")  # the whole-run errors of the engine (engine/layout.py TRACKED)
INPUTS = ("u_m", "u_phi", "u_theta", "u_psi")


def squared(unit: str) -> str:
    """unit^2 in the human spelling: "m" -> "m^2", "N m" -> "(N m)^2", "m/s" -> "(m/s)^2"."""
    return f"{unit}^2" if unit.isalpha() else f"({unit})^2"


def _axis_metrics(t: dict[str, Metric]) -> None:
    for a in AXES:
        u, run = channel_unit(a), a in TRACKED
        t[f"rmse_{a}"] = Metric(f"RMSE {a}", u, "lower",
                                f"whole-run RMSE of the {a} tracking error", run)
        t[f"iae_{a}"] = Metric(f"IAE {a}", f"{u} s", "lower",
                               f"integral of the absolute {a} error", run)
        t[f"ise_{a}"] = Metric(f"ISE {a}", f"{squared(u)} s", "lower",
                               f"integral of the squared {a} error", run)
        t[f"itae_{a}"] = Metric(f"ITAE {a}", f"{u} s^2", "lower",
                                f"integral of time times the absolute {a} error", run)
        t[f"emax_{a}"] = Metric(f"max |e_{a}|", u, "lower", f"largest absolute {a} error", run)
        t[f"ess_{a}"] = Metric(f"e_ss {a}", u, "zero",
                               f"mean {a} error over the last 2 s (steady-state error)")
        t[f"rms_s_{a}"] = Metric(f"RMS s_{a}", SLIDING_UNITS[a], "lower",
                                 f"RMS of the sliding variable s_{a}")


def _input_metrics(t: dict[str, Metric]) -> None:
    for name in INPUTS:
        u = SIGNALS[name][0]
        energy = "(u_m - mg)" if name == "u_m" else name
        long = "integral of (u_m - m g)^2" if name == "u_m" else f"integral of {name}^2"
        t[f"energy_{name}"] = Metric(f"energy {energy}", f"{squared(u)} s", "lower", long, True)
        t[f"tv_{name}"] = Metric(f"TV {name}", u, "lower", f"total variation of {name}", True)
        t[f"tv_rate_{name}"] = Metric(f"TV rate {name}", f"{u}/s", "lower",
                                      f"total variation of {name} per second")
        t[f"ci_{name}"] = Metric(f"CI {name}", u, "lower", f"chattering index of {name} (RMS above 5 Hz)")
        t[f"hf_{name}"] = Metric(f"HF share {name}", "-", "lower",
                                 f"energy share of {name} above 5 Hz")
        t[f"switch_rate_{name}"] = Metric(f"switch rate {name}", "1/s", "lower",
                                          f"sign changes of the steps of {name} per second")
        t[f"umax_{name}"] = Metric(f"max |{name}|", u, "lower", f"largest absolute {name}", True)


def _table() -> dict[str, Metric]:
    t: dict[str, Metric] = {}
    _axis_metrics(t)
    _input_metrics(t)
    t.update({
        "duration": Metric("duration", "s", None, "duration of the window"),
        "t_stop": Metric("stop time", "s", None,
                         "time the run stopped (its duration when it did not diverge)", True),
        "rmse_pos": Metric("3-D RMSE", "m", "lower",
                           "whole-run RMSE of the 3-D position error", True),
        "emax_pos": Metric("3-D max error", "m", "lower", "largest 3-D position error"),
        "rmse_pos_transient": Metric("3-D RMSE 0-5 s", "m", "lower",
                                     "RMSE of the 3-D position error over 0-5 s"),
        "rmse_pos_steady": Metric("3-D RMSE 2nd half", "m", "lower",
                                  "RMSE of the 3-D position error over the second half"),
        "energy_u_m_raw": Metric("energy u_m", "N^2 s", "lower", "integral of u_m^2"),
        "infeasible_time": Metric("infeasible time", "s", "lower",
                                  "time with a commanded Omega^2 outside the rotor limits", True),
        "negative_omega_sq_time": Metric("time Omega^2 < 0", "s", "lower",
                                         "time with a commanded Omega^2 < 0", True),
        "infeasible_fraction": Metric("infeasible share", "-", "lower",
                                      "share of the time with an infeasible Omega^2"),
        "peak_omega": Metric("peak Omega", "rad/s", "lower",
                             "largest absolute applied rotor speed", True),
        "peak_omega_ratio": Metric("peak Omega / Omega_max", "-", "lower",
                                   "largest absolute applied rotor speed over omega_max"),
        "max_tilt": Metric("max tilt", "rad", "lower", "largest sqrt(phi^2 + theta^2)", True),
        "aero_energy": Metric("aero energy", "J", "lower",
                              "aerodynamic rotor energy, integral of d sum |w_i|^3", True),
        "settling_time_start": Metric("settle start", "s", "lower",
                                      "mean settling time of x, y, z after the start"),
        "settling_time_steps": Metric("settle yaw steps", "s", "lower",
                                      "mean settling time of the yaw steps"),
        "overshoot_start_pct": Metric("overshoot start", "%", "lower",
                                      "mean overshoot of x, y, z after the start"),
        "peak_deviation_disturbance": Metric("peak dev.", "m", "lower",
                                             "mean peak deviation of x, y, z after a disturbance"),
        "recovery_time_disturbance": Metric("recovery", "s", "lower",
                                            "mean recovery time of x, y, z after a disturbance"),
        "mean_abs_ess_events": Metric("mean |e_ss|", "m", "lower",
                                      "mean absolute steady-state error of x, y, z per event"),
        # event rows (events.csv), one per event and axis
        "settling_time": Metric("settling time", "s", "lower", "settling time of the event"),
        "overshoot_pct": Metric("overshoot", "%", "lower", "overshoot of the event"),
        "rise_time": Metric("rise time", "s", "lower", "rise time of the event"),
        "peak_deviation": Metric("peak deviation", "m", "lower",
                                 "peak deviation after the disturbance"),
        "recovery_time": Metric("recovery time", "s", "lower",
                                "recovery time after the disturbance"),
        # the unit of the row's axis: m for x, y, z, rad for psi (one unit per axis)
        "ess": Metric("e_ss", "m or rad", "zero", "mean error over the last 2 s of the event"),
    })
    return t


METRICS: dict[str, Metric] = _table()
# the whole-run metrics of every run (engine/result.py metrics_from_accumulators, and t_stop)
WHOLE_RUN: tuple[str, ...] = tuple(n for n, m in METRICS.items() if m.whole_run)
# units that depend on the row (event rows of several axes): each alternative is a unit
UNIT_ALTERNATIVES = " or "
