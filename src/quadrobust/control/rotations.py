"""Rotations for the laws that work on SO(3) (se3.py, pid.py): matrices from the Euler view,
body rates from Euler rates, the attitude errors, all as tuples in registers (no allocation).

Conventions as the rigid-body plant (model/plants/rigid_body.py): ZYX Euler angles, R body to
world, z up. A 3x3 matrix is a tuple of its three rows.

Branch-free, with no libm call (the polynomial forms of model/elementary, selects for the
cases): the laws that use them run unchanged on a single run's arrays and on the lane views of
the lane batch, with the same bits. The sines and cosines are `sincos_reduced`'s, within
0.75 ulp for angles within 1e5 rad (REDUCE_MAX), as in the cascade and LQR; a yaw beyond that
(16,000 turns) loses accuracy instead of falling back to libm.
"""

from __future__ import annotations

from numba import njit

from quadrobust.model.elementary import select, sincos_reduced, sqrt


@njit(cache=True, error_model="numpy", inline="always")
def rotation_from_euler(phi, theta, psi):
    """R = R_z(psi) R_y(theta) R_x(phi), rows; the columns are the body axes in the world."""
    sf, cf = sincos_reduced(phi)
    st, ct = sincos_reduced(theta)
    sp, cp = sincos_reduced(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


@njit(cache=True, error_model="numpy", inline="always")
def body_rates(phi, theta, dphi, dtheta, dpsi):
    """omega = W(phi, theta) (dphi, dtheta, dpsi): the body rates of the Euler rates (the
    inverse of the kinematics in the rigid-body plant's observe)."""
    sf, cf = sincos_reduced(phi)
    st, ct = sincos_reduced(theta)
    return (dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi)


@njit(cache=True, error_model="numpy", inline="always")
def cross(a0, a1, a2, b0, b1, b2):
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


@njit(cache=True, error_model="numpy", inline="always")
def normalised(a0, a1, a2):
    n = sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    return a0 / n, a1 / n, a2 / n


@njit(cache=True, error_model="numpy", inline="always")
def desired_rotation(f0, f1, f2, psi_d):
    """R_d of a desired force direction and yaw (Lee et al. 2010, Sec. IV: b3d = F/|F|,
    b2d = b3d x b1c / |b3d x b1c|, b1d = b2d x b3d with b1c = (cos psi_d, sin psi_d, 0)).
    Returns the rows of R_d = [b1d b2d b3d]."""
    b30, b31, b32 = normalised(f0, f1, f2)
    s_psi, c_psi = sincos_reduced(psi_d)
    c0, c1, c2 = cross(b30, b31, b32, c_psi, s_psi, 0.0)
    b20, b21, b22 = normalised(c0, c1, c2)
    b10, b11, b12 = cross(b20, b21, b22, b30, b31, b32)
    return ((b10, b20, b30), (b11, b21, b31), (b12, b22, b32))


@njit(cache=True, error_model="numpy", inline="always")
def desired_rotation_zyx(f0, f1, f2, psi_d):
    """R_d of a desired thrust direction whose ZYX yaw is exactly psi_d, as PX4 builds it
    (ControlMath::bodyzToAttitude): z = F/|F|, y_C = (-sin psi_d, cos psi_d, 0),
    x = y_C x z / |y_C x z|, y = z x x. Rows of R_d = [x y z]."""
    z0, z1, z2 = normalised(f0, f1, f2)
    s_psi, c_psi = sincos_reduced(psi_d)
    c0, c1, c2 = cross(-s_psi, c_psi, 0.0, z0, z1, z2)
    x0, x1, x2 = normalised(c0, c1, c2)
    y0, y1, y2 = cross(z0, z1, z2, x0, x1, x2)
    return ((x0, y0, z0), (x1, y1, z1), (x2, y2, z2))


@njit(cache=True, error_model="numpy", inline="always")
def attitude_error(r, rd):
    """e_R = 1/2 vee(R_d^T R - R^T R_d) (Lee et al. 2010, Eq. 10), in the body frame."""
    # m = R_d^T R: m[i][j] = sum_k rd[k][i] r[k][j]
    m01 = rd[0][0] * r[0][1] + rd[1][0] * r[1][1] + rd[2][0] * r[2][1]
    m10 = rd[0][1] * r[0][0] + rd[1][1] * r[1][0] + rd[2][1] * r[2][0]
    m02 = rd[0][0] * r[0][2] + rd[1][0] * r[1][2] + rd[2][0] * r[2][2]
    m20 = rd[0][2] * r[0][0] + rd[1][2] * r[1][0] + rd[2][2] * r[2][0]
    m12 = rd[0][1] * r[0][2] + rd[1][1] * r[1][2] + rd[2][1] * r[2][2]
    m21 = rd[0][2] * r[0][1] + rd[1][2] * r[1][1] + rd[2][2] * r[2][1]
    # vee of the skew matrix S = M - M^T: (S21, S02, S10)
    return 0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)


@njit(cache=True, error_model="numpy", inline="always")
def quaternion_of(r):
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method: the largest of
    the four candidates is the divisor, so it is exact to rounding for every rotation). The
    case is chosen by selects: one square root and three divisions, as each case has."""
    r00, r11, r22 = r[0][0], r[1][1], r[2][2]
    tr = r00 + r11 + r22
    c0 = tr > max(r00, r11, r22)  # w is the largest
    c1 = (r00 >= r11) & (r00 >= r22)  # else x
    c2 = r11 >= r22  # else y, else z
    radicand = select(c0, 1.0 + tr, select(c1, 1.0 + r00 - r11 - r22,
                                           select(c2, 1.0 + r11 - r00 - r22,
                                                  1.0 + r22 - r00 - r11)))
    s = 2.0 * sqrt(radicand)
    quarter = 0.25 * s
    d_x = r[2][1] - r[1][2]  # 4 w x, 4 w y, 4 w z
    d_y = r[0][2] - r[2][0]
    d_z = r[1][0] - r[0][1]
    s_xy = r[0][1] + r[1][0]  # 4 x y, 4 x z, 4 y z
    s_xz = r[0][2] + r[2][0]
    s_yz = r[1][2] + r[2][1]
    w = select(c0, quarter, select(c1, d_x, select(c2, d_y, d_z)) / s)
    x = select(c0, d_x / s, select(c1, quarter, select(c2, s_xy, s_xz) / s))
    y = select(c0, d_y / s, select(c1, s_xy / s, select(c2, quarter, s_yz / s)))
    z = select(c0, d_z / s, select(c1, s_xz / s, select(c2, s_yz / s, quarter)))
    return w, x, y, z


@njit(cache=True, error_model="numpy", inline="always")
def quaternion_error(r, rd):
    """q_e = q^-1 (x) q_d of the attitude R and the setpoint R_d, as PX4's AttitudeControl
    forms it (mc_att_control, Brescianini et al. 2013, Eq. 18); returns (w, x, y, z) with the
    sign chosen so that w >= 0 (the shorter way round)."""
    aw, ax, ay, az = quaternion_of(r)
    bw, bx, by, bz = quaternion_of(rd)
    # conj(a) (x) b
    w = aw * bw + ax * bx + ay * by + az * bz
    x = aw * bx - ax * bw - ay * bz + az * by
    y = aw * by + ax * bz - ay * bw - az * bx
    z = aw * bz - ax * by + ay * bx - az * bw
    flip = w < 0.0
    return select(flip, -w, w), select(flip, -x, x), select(flip, -y, y), select(flip, -z, z)
