"""The one table of each kind of unit and the spellings derived from it: the human spelling of
analysis/signal_table.py, analysis/metric_table.py and model/vehicle.py, the UDUNITS-2 spelling
io/units.py derives with udunits() for the data files, and the report's and figures' readers."""

from __future__ import annotations

import re

import numpy as np
import pytest

from quadrobust.analysis import metric_table as MT
from quadrobust.analysis import signal_table as ST
from quadrobust.io import units as U
from quadrobust.io.units import udunits
from quadrobust.model.vehicle import UNITS as VEHICLE_UNITS
from quadrobust.report import metric_units

UDUNITS = re.compile(r"^(1|%|[A-Za-z]+(-?\d+)?( [A-Za-z]+(-?\d+)?)*)$")  # "m s-1", "N m", "1"


@pytest.mark.parametrize(("human", "expected"), [
    ("m/s^2", "m s-2"), ("rad/s", "rad s-1"), ("N^2 m^2 s", "N2 m2 s"), ("(N m)^2 s", "N2 m2 s"),
    ("kg m^2", "kg m2"), ("N s/(m rad)", "N s m-1 rad-1"), ("-", "1"), ("", "1"), ("%", "%"),
    ("1/s", "s-1"), ("m s", "m s"), ("m s^2", "m s2"), ("N m/s", "N m s-1"),
    ("(m/s)^2/Hz", "m2 s-2 Hz-1"), ("m/m", "1"), ("s^-1", "s-1"), ("m/(s rad)^2", "m s-2 rad-2"),
    ("N s^2", "N s2"), ("rad", "rad"), ("J", "J"),
])
def test_udunits_converts_the_human_spelling(human, expected):
    assert udunits(human) == expected


@pytest.mark.parametrize(("human", "why"), [
    ("m or rad", "unknown symbol 'or'"), ("m/s/s", "a second '/'"), ("m2", "unexpected '2'"),
    ("Nm", "unknown symbol 'Nm'"), ("(N m", "unclosed '('"), ("m^", "unexpected '^'"),
    ("control periods", "unknown symbol 'control'"), ("m/", "no unit symbol"),
    ("m/s, world frame", "unexpected ', world frame' at character 4"),
    ("m s-1", "unexpected '-1'"), ("m*s", "unexpected '*s'"),
])
def test_udunits_refuses_what_it_cannot_read(human, why):
    with pytest.raises(ValueError, match=re.escape(why)) as err:
        udunits(human)
    assert repr(human) in str(err.value) and "expected symbols" in str(err.value)


def _powers(ud: str) -> dict[str, int]:
    """The powers of a UDUNITS product ("N s2 m-1" -> {N: 1, s: 2, m: -1})."""
    if ud == "1":
        return {}
    return {m[1]: int(m[2] or 1) for m in (re.fullmatch(r"([A-Za-z]+)(-?\d+)?", f)
                                            for f in ud.split())}


def _table_units() -> dict[str, str]:
    """(where -> unit) of every unit the human-spelled tables hold."""
    out = {f"signal {n}": u for n, (u, _) in ST.SIGNALS.items()}
    out |= {f"diagnostic {n}": u for n, (u, _) in ST.DIAGNOSTICS.items()}
    out |= {f"vehicle {n}": u for n, u in VEHICLE_UNITS.items()}
    out |= {f"league {n}": m.unit for n, m in metric_units.LEAGUE.items()}
    for n, m in MT.METRICS.items():  # a row-dependent unit: each alternative is a unit
        out |= {f"metric {n} ({i})": u for i, u in enumerate(m.unit.split(MT.UNIT_ALTERNATIVES))}
    return out


def test_every_unit_of_the_tables_converts_and_inverts():
    units = _table_units()
    assert len(units) == (len(ST.SIGNALS) + len(ST.DIAGNOSTICS) + len(VEHICLE_UNITS)
                          + len(metric_units.LEAGUE) + len(MT.METRICS) + 1)  # ess: m or rad
    for where, human in units.items():
        ud = udunits(human)
        assert UDUNITS.match(ud), (where, human, ud)
        if ud in ("1", "%"):
            continue
        # invariants of the conversion: 1/u negates every power, u^2 doubles it
        powers = _powers(ud)
        assert _powers(udunits(f"1/({human})")) == {s: -p for s, p in powers.items()}, where
        assert _powers(udunits(f"({human})^2")) == {s: 2 * p for s, p in powers.items()}, where
        assert _powers(udunits(MT.squared(human))) == {s: 2 * p for s, p in powers.items()}, where


def test_only_the_event_error_has_a_row_dependent_unit_and_no_file_carries_one():
    split = [n for n, m in MT.METRICS.items() if MT.UNIT_ALTERNATIVES in m.unit]
    assert split == ["ess"]
    assert "ess" not in U.METRICS


def test_io_tables_are_the_canonical_tables_in_udunits_spelling():
    assert set(U.SIGNALS) == set(ST.SIGNALS) and set(U.DIAGNOSTICS) == set(ST.DIAGNOSTICS)
    for name, (unit, long) in ST.SIGNALS.items():
        assert U.describe(name) == (udunits(unit), long), name
    for name, (unit, long) in ST.DIAGNOSTICS.items():
        assert U.describe(name) == (udunits(unit), long), name
    assert set(U.VEHICLE) == set(VEHICLE_UNITS)
    for name, unit in VEHICLE_UNITS.items():
        assert U.describe_quantity(name) == (udunits(unit), f"sampled vehicle parameter {name}")
    # the strings the files hold (NetCDF units attributes, units sidecar, .mat) stay as 0.3 wrote
    assert U.VEHICLE == {
        "mass": "kg", "gravity": "m s-2", "arm_length": "m", "Ixx": "kg m2", "Iyy": "kg m2",
        "Izz": "kg m2", "Jr": "kg m2", "thrust_factor": "N s2", "drag_factor": "N m s2",
        "k_dx": "N s m-1", "k_dy": "N s m-1", "k_dz": "N s m-1", "k_dphi": "N m s2",
        "k_dtheta": "N m s2", "k_dpsi": "N m s2", "omega_min": "rad s-1", "omega_max": "rad s-1",
        "rotor_drag": "N s m-1 rad-1"}
    assert [U.unit(n) for n in ("dx", "d_phi", "qw", "w1_cmd", "delta_dpsi", "dhat_z")] == [
        "m s-1", "rad s-2", "1", "rad s-1", "rad s-1", "m s-2"]
    assert [U.METRICS[n][0] for n in ("ise_psi", "itae_x", "energy_u_m", "energy_u_phi",
                                      "peak_omega", "aero_energy")] == [
        "rad2 s", "m s2", "N2 s", "N2 m2 s", "rad s-1", "J"]


def test_every_engine_metric_has_one_whole_run_entry_and_io_and_report_agree_on_it():
    from quadrobust.engine import layout as E
    from quadrobust.engine.result import metrics_from_accumulators

    engine = set(metrics_from_accumulators(np.zeros(E.N_ACCUMULATORS), 1.0))
    assert set(MT.WHOLE_RUN) == engine | {"t_stop"}
    assert len(MT.WHOLE_RUN) == len(set(MT.WHOLE_RUN))
    assert set(U.METRICS) == set(MT.WHOLE_RUN)
    assert metric_units.METRICS is MT.METRICS  # the report reads the one table
    for name, (unit, long) in U.METRICS.items():
        m = metric_units.METRICS[name]
        assert udunits(m.unit) == unit and U.describe_quantity(name) == (unit, long), name
        assert long == m.long_name and m.label and m.better in ("lower", None), name
    assert metric_units.header("t_stop") == "stop time [s]"


def test_every_summary_window_and_event_metric_has_one_entry():
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.scenario.config import load_scenario

    s = load_scenario("scenario2", duration=0.3)
    rec = analyse(simulate(s, "smc"), s)
    numeric = {k for k, v in rec.summary.items() if isinstance(v, float)}
    assert {"rms_s_x", "rmse_pos_steady", "settling_time_start", "ci_u_phi"} <= numeric
    windows = {k for w in rec.windows.values() for k in w}
    events = {k for r in rec.event_rows for k in r} - {"time", "kind", "event", "axis"}
    assert "ess" in events and "settling_time" in events
    assert sorted((numeric | windows | events) - set(MT.METRICS)) == []
    for name, m in MT.METRICS.items():
        assert m.label and m.unit and m.long_name, name
        assert m.better in ("lower", "higher", "zero", None), name
    # no metric shares a name with a signal (one name, one meaning)
    assert set(MT.METRICS).isdisjoint(ST.SIGNALS) and set(MT.METRICS).isdisjoint(ST.DIAGNOSTICS)


def test_report_and_figure_units_are_read_from_the_tables():
    from quadrobust.plots import controls, diagnostics, figures, montecarlo

    assert metric_units.SIGNAL_UNITS == {
        "x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad", "pos": "m",
        "u_m": "N", "u_phi": "N m", "u_theta": "N m", "u_psi": "N m"}
    assert metric_units.SLIDING_UNITS == diagnostics.RATE_UNIT == {
        c: ST.SIGNALS[f"d{c}"][0] for c in ("x", "y", "z", "phi", "theta", "psi")}
    assert diagnostics.RATE_UNIT["x"] == "m/s" and diagnostics.RATE_UNIT["psi"] == "rad/s"
    for key, title in (*diagnostics.BAR_METRICS, *montecarlo.DIST_METRICS):
        assert title.endswith(f" [{MT.METRICS[key].unit}]"), (key, title)
    assert dict(diagnostics.BAR_METRICS)["energy_u_phi"] == "energy u_phi [(N m)^2 s]"
    for name, label in controls.INPUTS:
        assert label == f"{name} [{ST.SIGNALS[name][0]}]"
    assert [p[2] for p in figures.STATE_PANELS] == ["x [m]", "phi [rad]", "y [m]",
                                                    "theta [rad]", "z [m]", "psi [rad]"]
    assert figures.ERROR_PANELS[1] == ("phi", "phi - phi_d [rad]")


def _built_in_controllers() -> list[str]:
    from quadrobust.control.contract import controller_names

    return controller_names()


BUILT_IN = _built_in_controllers()  # at collection, before any test registers a plugin


def test_every_built_in_controllers_diagnostics_have_a_declared_unit():
    """The files label what the reports plot: no built-in diagnostic is 'not declared'
    (a plugin's may be, and its long name says so)."""
    from quadrobust.control.contract import get_controller
    from quadrobust.io.units import describe

    assert {"bsc", "smc", "pidsmc", "pid", "se3", "stsmc", "adrc", "lqr"} <= set(BUILT_IN)
    undeclared = [(n, d) for n in BUILT_IN for d in get_controller(n).diagnostics
                  if "not declared" in describe(d)[1]]
    assert undeclared == []
    assert describe("s_x")[0] == "m s-1" and describe("s_psi")[0] == "rad s-1"
    assert describe("nu_z")[0] == "m s-2" and describe("I_vx")[0] == "m"
    assert describe("my_plugin_signal") == (
        "1", "controller diagnostic 'my_plugin_signal' (unit not declared by the controller)")
