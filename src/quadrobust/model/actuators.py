"""The actuators: rotor-speed limits, first-order motors and an optional rotor acceleration limit.

The commanded inputs u = [u_m, u_phi, u_theta, u_psi] become commanded squared rotor speeds by
the inverse mix (spec §1.3). Then:

- limits on: Omega_cmd = clip(sqrt(max(Omega^2, 0)), omega_min, omega_max);
- limits off: Omega_cmd = sign(Omega^2) sqrt(|Omega^2|), a reversible rotor whose thrust is
  b Omega |Omega|, so that the forward mix of the logged speeds gives what was applied even
  when the command asks for a negative Omega^2 (infeasible, and counted as such);
- no motor dynamics (motor_tau = 0): the rotors take Omega_cmd at the sample;
- motor_tau > 0: each rotor follows dOmega/dt = (Omega_cmd - Omega) / tau, limited to
  |dOmega/dt| <= accel_max when accel_max > 0; the rotor speeds are plant states, integrated
  with the body in the same RK stages (rotor_rates below).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadrobust.model import layout as L
from quadrobust.model.actuator_config import Actuators
from quadrobust.model.elementary.bits import select, sqrt
from quadrobust.model.mixer import mix, mixed, residual_speed, unmix
from quadrobust.model.parts import ACTUATE_SIGNATURE, HELD

P = L.P
H = HELD.at


def apply_actuators(p: np.ndarray, act: Actuators | None) -> np.ndarray:
    """Write the actuator settings into packed plant vectors (N_PARAMS,) or (N, N_PARAMS), in
    place; returns them."""
    from quadrobust.errors import ConfigError
    from quadrobust.model.vehicle import derive

    if act is None:
        return p
    if act.rotor_limits is not None:
        p[..., P.limits_on] = 1.0 if act.rotor_limits else 0.0
    if act.omega_min is not None:
        p[..., P.omega_min] = act.omega_min
    if act.omega_max is not None:
        p[..., P.omega_max] = act.omega_max
    bad = np.flatnonzero(np.atleast_1d(p[..., P.omega_max] <= p[..., P.omega_min]))
    if bad.size:
        i = int(bad[0])
        lo = float(np.atleast_1d(p[..., P.omega_min])[i])
        hi = float(np.atleast_1d(p[..., P.omega_max])[i])
        raise ConfigError("actuators", f"omega_max = {hi:.6g} rad/s must exceed omega_min = "
                          f"{lo:.6g} rad/s ({bad.size} run(s), the first run {i}): the "
                          "scenario's [actuators], the vehicle's rotor_limits or a study's "
                          "[rotor_limits] (thrust_to_weight) set them")
    p[..., P.motor_tau] = act.motor_time_constant
    p[..., P.accel_max] = act.max_acceleration
    return derive(p)


@njit(cache=True, error_model="numpy", inline="always")
def signed_sqrt(x):
    """sign(x) sqrt(|x|), branch-free (copysign is an instruction, not a libm call): a branch
    on the sign of a chattering command is mispredicted at every other sample."""
    return math.copysign(sqrt(abs(x)), x)


@njit(cache=True, error_model="numpy", inline="always")
def rotor_rate(w_cmd, w, p):
    """dOmega/dt of one rotor: lag_on * clip((Omega_cmd - Omega) / tau, +-accel_max). Without
    lag inv_tau = 0 (rate 0: the rotor keeps the speed the actuator set at the sample); without
    an acceleration limit accel_on = 0 and the clip is bypassed by the blend."""
    r = (w_cmd - w) * p[P.inv_tau]
    a = p[P.accel_max]
    limited = min(max(r, -a), a)
    return p[P.accel_on] * limited + (1.0 - p[P.accel_on]) * r


@njit(cache=True, error_model="numpy", inline="always")
def signed_squares(w):
    """(Omega_i |Omega_i|) of the four rotors: the squared speeds with the sign a reversed
    rotor's thrust has, as a tuple for mixer.mixed."""
    return (w[0] * abs(w[0]), w[1] * abs(w[1]), w[2] * abs(w[2]), w[3] * abs(w[3]))


@njit(cache=True, error_model="numpy", inline="always")
def actuate_rotors_inline(u_cmd, p, rotors, held, wsq_cmd):
    """actuate_rotors(), inlined: the engine's kernel calls it in place when the actuators are
    these (engine/kernel.py: BUILTIN_ACTUATORS)."""
    w_cmd = held[H.w_cmd : H.w_cmd + 4]
    u_applied = held[H.u : H.u + 4]
    unmix(u_cmd, p, wsq_cmd)
    limited = p[P.limits_on] != 0.0
    lagged = p[P.lag_on] != 0.0
    lo = p[P.omega_min]
    hi = p[P.omega_max]
    for i in range(4):  # selects, no branch: the lane batch vectorises this (engine/lanes.py)
        clipped = min(max(sqrt(max(wsq_cmd[i], 0.0)), lo), hi)
        w = select(limited, clipped, signed_sqrt(wsq_cmd[i]))
        w_cmd[i] = w
        rotors[i] = select(lagged, rotors[i], w)
    fw = mixed(signed_squares(rotors), p)  # the forward mix of the applied squared speeds
    exact = not (lagged | limited)  # then exactly the commanded inputs
    for i in range(4):
        u_applied[i] = select(exact, u_cmd[i], fw[i])
    return residual_speed(rotors)


@njit(ACTUATE_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def actuate_rotors(u_cmd, p, rotors, held, wsq_cmd):
    """The actuator part (model/parts.py): inverse mix, limits, rotor speeds at the sample."""
    return actuate_rotors_inline(u_cmd, p, rotors, held, wsq_cmd)


__all__ = ["Actuators", "actuate_rotors", "apply_actuators", "mix", "rotor_rate",
           "signed_squares"]
