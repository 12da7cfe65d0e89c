"""The rotation algebra of the SO(3) laws (control/rotations.py), branch-free since their lane
forms: against SciPy's independent Rotation, over random rotations and each of Shepperd's four
cases (the largest of w, x, y, z), and its invariants."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from quadrobust.control.rotations import (
    body_rates,
    quaternion_error,
    quaternion_of,
    rotation_from_euler,
)


@njit(cache=False)
def _quaternion(m):
    r = ((m[0, 0], m[0, 1], m[0, 2]), (m[1, 0], m[1, 1], m[1, 2]), (m[2, 0], m[2, 1], m[2, 2]))
    return np.array(quaternion_of(r))


@njit(cache=False)
def _rotation(phi, theta, psi):
    r = rotation_from_euler(phi, theta, psi)
    return np.array([[r[i][j] for j in range(3)] for i in range(3)])


@njit(cache=False)
def _error(a, b):
    ra = rotation_from_euler(a[0], a[1], a[2])
    rb = rotation_from_euler(b[0], b[1], b[2])
    return np.array(quaternion_error(ra, rb))


def _same_rotation(q, ref):
    """q (w, x, y, z) against SciPy's (x, y, z, w), up to the sign of a quaternion."""
    ref = np.array([ref[3], ref[0], ref[1], ref[2]])
    return min(np.max(np.abs(q - ref)), np.max(np.abs(q + ref)))


def test_rotation_from_euler_is_scipys_zyx():
    rng = np.random.default_rng(3)
    for phi, theta, psi in rng.uniform([-3, -1.5, -7], [3, 1.5, 7], size=(200, 3)):
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
        assert np.max(np.abs(_rotation(phi, theta, psi) - ref)) < 1e-15  # a few ulp of 1


@pytest.mark.parametrize("case, axis_angle", [
    ("w largest", (0.3, 0.2, -0.1)),
    ("x largest", (3.0, 0.1, 0.2)),
    ("y largest", (0.1, -3.0, 0.2)),
    ("z largest", (0.2, 0.1, 3.1)),
])
def test_quaternion_of_each_shepperd_case(case, axis_angle):
    rot = Rotation.from_rotvec(axis_angle)
    q = _quaternion(rot.as_matrix())
    assert _same_rotation(q, rot.as_quat()) < 5e-16, case
    assert abs(np.sum(q * q) - 1.0) < 5e-16


def test_quaternion_of_random_rotations_and_half_turns():
    rng = np.random.default_rng(11)
    rots = list(Rotation.random(500, random_state=12))
    # half turns about random axes: w = 0, the case where a sign or a divisor goes wrong
    axes = rng.normal(size=(50, 3))
    rots += [Rotation.from_rotvec(np.pi * a / np.linalg.norm(a)) for a in axes]
    rots += [Rotation.from_rotvec(v) for v in np.pi * np.eye(3)]  # the diagonal ties
    for rot in rots:
        q = _quaternion(rot.as_matrix())
        assert _same_rotation(q, rot.as_quat()) < 1e-15


def test_quaternion_error_is_the_shorter_way_round():
    rng = np.random.default_rng(5)
    for _ in range(300):
        a = rng.uniform([-3, -1.5, -7], [3, 1.5, 7])
        b = rng.uniform([-3, -1.5, -7], [3, 1.5, 7])
        q = _error(a, b)
        ra = Rotation.from_euler("ZYX", a[::-1])
        rb = Rotation.from_euler("ZYX", b[::-1])
        ref = (ra.inv() * rb).as_quat()  # q^-1 (x) q_d
        assert q[0] >= 0.0
        assert _same_rotation(q, ref) < 2e-15


def test_body_rates_invert_the_euler_kinematics():
    """omega = W(phi, theta) eta_dot, against SciPy: the rate of R(t) = R(eta + t eta_dot),
    omega^ = R^T dR/dt, by central differences."""
    rng = np.random.default_rng(8)
    h = 1e-6
    for phi, theta, psi, *rates in rng.uniform(-1.2, 1.2, size=(50, 6)):
        eta = np.array([phi, theta, psi])
        d = np.array(rates)
        r = Rotation.from_euler("ZYX", eta[::-1]).as_matrix()
        rp = Rotation.from_euler("ZYX", (eta + h * d)[::-1]).as_matrix()
        rm = Rotation.from_euler("ZYX", (eta - h * d)[::-1]).as_matrix()
        skew = r.T @ (rp - rm) / (2 * h)
        ref = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        got = np.array(body_rates(phi, theta, *rates))
        assert np.max(np.abs(got - ref)) < 1e-8
