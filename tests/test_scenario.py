"""Expressions, exact derivatives and the built-in references at chosen times and joins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadrobust.errors import ExpressionError
from quadrobust.scenario import expr as ex
from quadrobust.scenario.compile import compile_scenario, evaluate_pieces
from quadrobust.scenario.config import builtin_scenarios, load_scenario

EPS = 1e-9


def _balanced(depth: int) -> str:
    return "t" if depth == 0 else f"({_balanced(depth - 1)}+{_balanced(depth - 1)})"


def test_long_flat_sums_are_allowed():
    node = ex.parse(" + ".join(f"{i}*t" for i in range(60)))
    assert ex.evaluate(ex.diff(node), np.array([1.0]))[0] == sum(range(60))


@pytest.mark.parametrize("text", [
    "0.5*cos(0.5*t)", "exp(-0.2*t + 8.944)", "(1 + pi/2)*exp(-0.2*(t - 40))", "t**3 - 2*t",
    "sqrt(1 + t**2)*tanh(t)", "log(2 + sin(t))/ (1 + t**2)", "atan(t)**2", "(1 + t)**(0.5*t)",
    "-tan(0.1*t) + abs(t - 3)", "e**(-t)",
])
def test_derivatives_match_finite_differences(text):
    node = ex.parse(text)
    t = np.linspace(0.5, 4.5, 9) + 0.0137
    h = 1e-4
    f = lambda s: ex.evaluate(node, s)  # noqa: E731
    d1 = ex.evaluate(ex.diff(node), t)
    d2 = ex.evaluate(ex.diff(ex.diff(node)), t)
    np.testing.assert_allclose(d1, (f(t + h) - f(t - h)) / (2 * h), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(d2, (f(t + h) - 2 * f(t) + f(t - h)) / h**2, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("text, fragment", [
    ("foo(t)", "unknown function 'foo'"),
    ("x + 1", "unknown name 'x'"),
    ("t.real", "attribute access not allowed"),
    ("[1][0]", "subscripts not allowed"),
    ("(lambda: 1)()", "only plain function calls"),
    ("lambda t: t", "lambdas not allowed"),
    ("t if t else 1", "conditionals not allowed"),
    ("t > 1", "comparisons not allowed"),
    ("__import__('os')", "unknown function '__import__'"),
    ("'a'", "only real numbers"),
    ("t % 2", "operator Mod not allowed"),
    ("sin(t, 2)", "exactly one argument"),
    ("1/0", "undefined"),
    ("sin(" * 120 + "t" + ")" * 120, "nested deeper"),
    (_balanced(8), "more than 400 parts"),
    ("t" * 3000, "characters"),
    ("", "empty expression"),
    ("2 +", "not a valid expression"),
])
def test_expressions_outside_the_whitelist_are_rejected(text, fragment):
    with pytest.raises(ExpressionError, match=None) as info:
        ex.parse(text)
    assert fragment in str(info.value)


def _at(pieces, t, order, side):
    ts = np.array([t])
    sel = ts - EPS if side == "left" else ts + EPS
    return float(evaluate_pieces(pieces, ts, sel, 1e-3, order)[0])


def test_scenario1_references_at_the_joins():
    ref = load_scenario("scenario1").config.reference
    four_pi = 4 * math.pi
    # x_d at 4*pi: 0.5 cos(0.5 t) -> 0.5; C1 (derivative 0 on both sides)
    assert _at(ref.x, four_pi, 0, "left") == pytest.approx(0.5)
    assert _at(ref.x, four_pi, 1, "left") == pytest.approx(0.0, abs=1e-12)
    assert _at(ref.x, four_pi, 2, "left") == pytest.approx(-0.125)
    assert _at(ref.x, four_pi, 2, "right") == 0.0
    # x_d at 20 and 30: slope 0 -> 0.25 -> 0, one-sided
    assert _at(ref.x, 20, 1, "left") == 0.0 and _at(ref.x, 20, 1, "right") == 0.25
    assert _at(ref.x, 30, 1, "left") == 0.25 and _at(ref.x, 30, 1, "right") == 0.0
    assert _at(ref.x, 30, 0, "right") == 3.0
    # y_d printed constants leave a 1.6 mm jump at 4*pi (E34)
    left, right = _at(ref.y, four_pi, 0, "left"), _at(ref.y, four_pi, 0, "right")
    assert left == pytest.approx(0.0, abs=1e-12)
    assert right == pytest.approx(0.25 * four_pi - 3.14)
    assert _at(ref.y, four_pi, 1, "left") == pytest.approx(0.25)  # 0.25 cos(2 pi)
    assert _at(ref.y, 35.0, 1, "right") == pytest.approx(-0.2358)
    # z_d after 40: exp(-0.2 t + 8.944) and its exact derivatives
    z45 = math.exp(-0.2 * 45 + 8.944)
    assert _at(ref.z, 45.0, 0, "right") == pytest.approx(z45, rel=1e-14)
    assert _at(ref.z, 45.0, 1, "right") == pytest.approx(-0.2 * z45, rel=1e-14)
    assert _at(ref.z, 45.0, 2, "right") == pytest.approx(0.04 * z45, rel=1e-14)
    assert _at(ref.z, 40.0, 1, "left") == 0.0
    # psi_d: pi/4 then 0 at 50 (E37), no Dirac
    assert _at(ref.psi, 50.0, 0, "left") == pytest.approx(math.pi / 4)
    assert _at(ref.psi, 50.0, 0, "right") == 0.0
    assert _at(ref.psi, 50.0, 1, "left") == 0.0 == _at(ref.psi, 50.0, 2, "right")


def test_continuous_variant_is_continuous():
    ref = load_scenario("scenario1_continuous").config.reference
    for pieces, joins in ((ref.y, (4 * math.pi, 20, 30, 40)), (ref.z, (4 * math.pi, 40))):
        for tj in joins:
            assert _at(pieces, tj, 0, "left") == pytest.approx(_at(pieces, tj, 0, "right"),
                                                               abs=1e-12)


def test_scenario2_reference_grid():
    c = compile_scenario(load_scenario("scenario2"))
    k = 3141
    t = k * 1e-3
    np.testing.assert_allclose(c.reference[k, [0, 1, 2, 3]],
                               [math.cos(t) + 1, math.sin(t) + 1, 0.5 * t + 1, 0.5 * math.sin(t)])
    np.testing.assert_allclose(c.reference[k, [4, 5, 6, 7]],
                               [-math.sin(t), math.cos(t), 0.5, 0.5 * math.cos(t)])
    np.testing.assert_allclose(c.reference[k, [8, 9, 10, 11]],
                               [-math.cos(t), -math.sin(t), 0.0, -0.5 * math.sin(t)])
    assert np.array_equal(c.x0, [0.5, 0.5, 1, 0, 0, 0.5, 0, 0, 0, 0, 0, 0])


def test_builtins_resolve_and_round_trip(tmp_path):
    from quadrobust.io import tomlw

    assert set(builtin_scenarios()) >= {"scenario1", "scenario1_continuous", "scenario2"}
    for name in builtin_scenarios():
        s = load_scenario(name)
        path = tmp_path / f"{name}.toml"
        path.write_text(tomlw.dumps(s.resolved()))
        again = load_scenario(str(path))
        assert again.resolved() == s.resolved()
        a, b = compile_scenario(s), compile_scenario(again)
        assert np.array_equal(a.reference, b.reference)
        assert np.array_equal(a.disturbance_stages, b.disturbance_stages)


@pytest.mark.parametrize("name", ["scenario1", "helix_turbulence", "scenario2_realistic"])
def test_show_output_loads_back_as_the_same_scenario(name, tmp_path):
    """`quadrobust show NAME` prints a file that loads as the same resolved scenario and
    vehicle (the vehicle as comments)."""
    from typer.testing import CliRunner

    from quadrobust.cli import app

    res = CliRunner().invoke(app, ["show", name])
    assert res.exit_code == 0, res.output
    path = tmp_path / "shown.toml"
    path.write_text(res.output, encoding="utf-8")
    again = load_scenario(str(path))
    original = load_scenario(name)
    assert again.resolved() == original.resolved()
    assert again.vehicle.resolved() == original.vehicle.resolved()
    assert "# mass = " in res.output
