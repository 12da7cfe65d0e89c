"""A user's own controller as a quadrobust plugin: a cascaded PD (no robustness term).

Use it from the command line with --plugin, for example

    quadrobust compare scenario2 --plugin examples/pd_controller.py --controllers bsc,pd

The step follows the contract of quadrobust.control.contract (compiled with STEP_SIGNATURE) and
reuses the package's attitude extraction (spec §1.2); a gains model, its packing and an initial
memory complete the registration.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from pydantic import Field

from quadrobust.config import StrictModel
from quadrobust.control.cascade import attitude_from_virtual, wrap_angle
from quadrobust.control.contract import STEP_SIGNATURE, Controller, register_controller
from quadrobust.model import layout as L


class PdGains(StrictModel):
    kp: float = Field(4.0, gt=0.0)  # 1/s^2, position
    kd: float = Field(4.0, gt=0.0)  # 1/s
    kp_att: float = Field(100.0, gt=0.0)  # 1/s^2, attitude
    kd_att: float = Field(20.0, gt=0.0)  # 1/s


@njit(STEP_SIGNATURE, cache=False)
def pd_step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    kp, kd, kpa, kda = gains[0], gains[1], gains[2], gains[3]
    vx = ref[8] + kp * (ref[0] - state[0]) + kd * (ref[4] - state[6])
    vy = ref[9] + kp * (ref[1] - state[1]) + kd * (ref[5] - state[7])
    vz = ref[10] + kp * (ref[2] - state[2]) + kd * (ref[6] - state[8])
    u_m, phi_d, theta_d, clamped = attitude_from_virtual(vx, vy, vz, state[5], nominal)
    u[0] = u_m
    u[1] = nominal[L.P_IXX] * (kpa * (phi_d - state[3]) - kda * state[9])
    u[2] = nominal[L.P_IYY] * (kpa * (theta_d - state[4]) - kda * state[10])
    u[3] = nominal[L.P_IZZ] * (ref[11] + kpa * wrap_angle(ref[3] - state[5])
                               + kda * (ref[7] - state[11]))
    cmd[0] = phi_d
    cmd[1] = theta_d
    return 0


register_controller(Controller(
    name="pd", title="Cascaded PD (example plugin)", step=pd_step, gains_model=PdGains,
    default_gains=PdGains(),
    pack=lambda g: np.array([g.kp, g.kd, g.kp_att, g.kd_att]),
    init_memory=lambda g, t: np.zeros(1),
), replace=True)
