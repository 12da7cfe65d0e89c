"""A user's own controller as a quadrobust plugin: a PD law in the package's cascade.

Use it from the command line with --plugin, for example

    quadrobust init plugin pd_controller.py      # a copy to edit (the package ships this file)
    quadrobust compare scenario2 --plugin pd_controller.py --controllers bsc,pd

A law of the channel template mu_j = g_j^-1 (-f_j + ddr_j + w_j) is one file: its feedback w_j,
its own memory (none here) and a step that hands both to the package's cascade
(quadrobust.control.chapter.cascade_step: outer loop, attitude extraction, command filter,
inner loop, anti-windup), exactly as the built-in BsC, SMC and PIDSMC are written. Here
    w_j = -kp_j e_j - kd_j de_j,   e = q - r,
a cascaded PD without any robustness term (a baseline to compare the robust laws against).
"""

from __future__ import annotations

from numba import njit
from pydantic import Field

from quadrobust.config import StrictModel
from quadrobust.control.builtin import Cascade, ControllerHeader, cascade_controller, per_channel
from quadrobust.control.chapter import cascade_step, law_gains, no_memory
from quadrobust.control.contract import STEP_SIGNATURE, register_controller
from quadrobust.layouts import Layout

GAIN_NAMES = ("kp", "kd")
DERIVED_NAMES = ()
MEMORY = Layout("PdMemory", [])  # no memory of its own
LG = law_gains(GAIN_NAMES, DERIVED_NAMES).at  # where feedback finds its gains


class PdChannel(StrictModel):
    kp: float = Field(gt=0.0)  # 1/s^2
    kd: float = Field(gt=0.0)  # 1/s


_POSITION = PdChannel(kp=4.0, kd=4.0)
_ATTITUDE = PdChannel(kp=100.0, kd=20.0)


class PdGains(StrictModel):
    controller: ControllerHeader = ControllerHeader(name="pd")
    gains: per_channel("PdChannels", PdChannel) = per_channel("PdChannels", PdChannel)(  # type: ignore[valid-type]
        x=_POSITION, y=_POSITION, z=_POSITION, phi=_ATTITUDE, theta=_ATTITUDE, psi=_ATTITUDE)
    cascade: Cascade = Cascade()


@njit(cache=False, inline="always")
def feedback(gains, off, switch, e, de, law_memory, j):
    """Returns (w, s, V) for one channel: the PD feedback, s = de + (kp/kd) e, V = e^2/2."""
    kp = gains[off + LG.kp]
    kd = gains[off + LG.kd]
    return -kp * e - kd * de, de + kp / kd * e, 0.5 * e * e


@njit(STEP_SIGNATURE, cache=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    return cascade_step(feedback, no_memory, t, dt, state, ref, dist, omega_r_prev, mem, gains,
                        nominal, u, cmd, diag)


class _Law:  # the law as cascade_controller reads it (a module works the same way)
    GAIN_NAMES = GAIN_NAMES
    DERIVED_NAMES = DERIVED_NAMES
    MEMORY = MEMORY
    step = step


register_controller(cascade_controller(
    "pd", "Cascaded PD (example plugin)", _Law, PdGains, PdGains(),
    options=lambda gm: ("sign", False)), replace=True)
