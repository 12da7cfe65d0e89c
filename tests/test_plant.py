"""The plant (spec §1.1) against an independent NumPy implementation, and the mixer (§1.3)."""

from __future__ import annotations

import numpy as np
import pytest

from quadrobust.model import layout as L
from quadrobust.model.actuators import actuate_rotors
from quadrobust.model.mixer import mix, residual_speed, unmix
from quadrobust.model.parts import HELD
from quadrobust.model.plant import derivative
from quadrobust.model.vehicle import load_vehicle


def numpy_plant(X, U, d, varpi, v):
    """Eq. (38) in the spec's own state order X1..X12 = (phi, dphi, theta, dtheta, psi, dpsi, x,
    dx, y, dy, z, dz) and disturbance order (d_phi, d_theta, d_psi, d_x, d_y, d_z), with E1."""
    phi, dphi, th, dth, psi, dpsi, x, dx, y, dy, z, dz = X
    u_m, u_phi, u_th, u_psi = U
    d_phi, d_th, d_psi, d_x, d_y, d_z = d
    Ixx, Iyy, Izz, m = v.Ixx, v.Iyy, v.Izz, v.mass
    out = np.zeros(12)
    out[0], out[2], out[4], out[6], out[8], out[10] = dphi, dth, dpsi, dx, dy, dz
    out[1] = (Iyy - Izz) / Ixx * dth * dpsi - v.Jr / Ixx * varpi * dth - v.k_dphi / Ixx * dphi**2 \
        + u_phi / Ixx + d_phi
    out[3] = (Izz - Ixx) / Iyy * dphi * dpsi + v.Jr / Iyy * varpi * dphi - v.k_dtheta / Iyy * dth**2 \
        + u_th / Iyy + d_th
    out[5] = (Ixx - Iyy) / Izz * dphi * dth - v.k_dpsi / Izz * dpsi**2 + u_psi / Izz + d_psi
    out[7] = -v.k_dx / m * dx + (np.cos(phi) * np.sin(th) * np.cos(psi) + np.sin(phi) * np.sin(psi)) \
        * u_m / m + d_x
    out[9] = -v.k_dy / m * dy + (np.cos(phi) * np.sin(th) * np.sin(psi) - np.sin(phi) * np.cos(psi)) \
        * u_m / m + d_y
    out[11] = -v.k_dz / m * dz - v.gravity + np.cos(phi) * np.cos(th) * u_m / m + d_z
    return out




def to_spec(state):
    q, dq = state[:6], state[6:]
    return np.array([q[3], dq[3], q[4], dq[4], q[5], dq[5], q[0], dq[0], q[1], dq[1], q[2], dq[2]])


@pytest.mark.parametrize("preset", ["A", "B"])
def test_plant_matches_independent_numpy(preset):
    v = load_vehicle(preset)
    p = v.pack()
    rng = np.random.default_rng(1)
    for _ in range(200):
        state = rng.normal(size=12)
        state[3:5] = rng.uniform(-1.2, 1.2, 2)
        u = np.array([rng.uniform(0, 20), *rng.normal(scale=0.3, size=3)])
        d = rng.normal(size=6)
        varpi = rng.normal(scale=300)
        out = np.zeros(12)
        derivative(state, u, d, varpi, p, out, 0.0, (0.0, 0.0, 0.0))
        spec_d = np.array([d[3], d[4], d[5], d[0], d[1], d[2]])
        expect = numpy_plant(to_spec(state), u, spec_d, varpi, v)
        np.testing.assert_allclose(to_spec(out), expect, rtol=1e-13, atol=1e-12)


def test_physical_angular_drag_opposes_motion():
    v = load_vehicle("A", {"angular_drag": "physical"})
    p = v.pack()
    out = np.zeros(12)
    for rate in (-3.0, 3.0):
        state = np.zeros(12)
        state[L.V.dq + L.PHI] = rate
        derivative(state, np.zeros(4), np.zeros(6), 0.0, p, out, 0.0, (0.0, 0.0, 0.0))
        assert np.sign(out[L.V.dq + L.PHI]) == -np.sign(rate)
        assert out[9] == pytest.approx(-v.k_dphi / v.Ixx * rate * abs(rate))


def test_mixer_round_trip_and_residual_speed():
    p = load_vehicle("A").pack()
    rng = np.random.default_rng(2)
    for _ in range(100):
        w2 = rng.uniform(1e3, 9e4, 4)
        u = np.zeros(4)
        back = np.zeros(4)
        mix(w2, p, u)
        unmix(u, p, back)
        np.testing.assert_allclose(back, w2, rtol=1e-12)
        u2 = np.zeros(4)
        mix(back, p, u2)
        np.testing.assert_allclose(u2, u, rtol=1e-12, atol=1e-15)
    assert residual_speed(np.array([1.0, 2.0, 3.0, 5.0])) == -3.0


def test_hover_inputs_give_hover_speed_and_zero_varpi():
    v = load_vehicle("A")
    p = v.pack()
    u = np.array([v.mass * v.gravity, 0, 0, 0])
    w2, rotors, held = np.zeros(4), np.zeros(4), np.zeros(HELD.size)
    w, ua = held[HELD.span("w_cmd")], held[HELD.span("u")]
    varpi = actuate_rotors(u, p, rotors, held, w2)
    np.testing.assert_allclose(w, v.hover_speed, rtol=1e-12)
    np.testing.assert_array_equal(ua, u)  # no limits, no motor dynamics: applied as commanded
    np.testing.assert_array_equal(rotors, w)  # no motor dynamics: the rotors take the command
    assert v.hover_speed == pytest.approx(199.9, abs=0.05)  # spec §5
    assert varpi == pytest.approx(0.0, abs=1e-9)


def test_rotor_limits_clip_and_forward_mix():
    v = load_vehicle("A", {"rotor_limits": {"enabled": True}})
    p = v.pack()
    assert v.omega_max == pytest.approx(np.sqrt(2) * v.hover_speed)
    u = np.array([4 * v.mass * v.gravity, 0.0, 0.0, 0.0])  # T/W = 4 asked, 2 available
    w2, rotors, held = np.zeros(4), np.zeros(4), np.zeros(HELD.size)
    w, ua = held[HELD.span("w_cmd")], held[HELD.span("u")]
    actuate_rotors(u, p, rotors, held, w2)
    assert np.all(w2 > v.omega_max**2)  # the commanded squares, unclipped
    np.testing.assert_allclose(w, v.omega_max)
    assert ua[0] == pytest.approx(2 * v.mass * v.gravity, rel=1e-12)
    # without limits the commanded inputs are applied unmodified
    p_free = load_vehicle("A").pack()
    actuate_rotors(u, p_free, rotors, held, w2)
    assert np.array_equal(ua, u)
