"""The one table of the units and long names of every logged signal and of the built-in
controllers' diagnostics, read by signal name.

Units are in the human spelling the reports, figures and vehicle files use ("m/s", "rad/s^2",
"N m", "-" for a dimensionless number). The data files need the UDUNITS-2 spelling ("m s-1");
io/units.py derives it from this table with udunits(), so the two spellings cannot drift apart.
"""

from __future__ import annotations

from quadrobust.model import layout as L

LINEAR = ("x", "y", "z")
AXIS_LONG = {"x": "x position", "y": "y position", "z": "z position (up)",
             "phi": "roll angle (ZYX Euler)", "theta": "pitch angle (ZYX Euler)",
             "psi": "yaw angle (ZYX Euler, unwrapped)"}


def channel_unit(c: str) -> str:
    """The unit of channel c (x, y, z: m; phi, theta, psi: rad)."""
    return "m" if c in LINEAR else "rad"


def _rate(c: str) -> str:
    return f"{channel_unit(c)}/s"


def _acceleration(c: str) -> str:
    return f"{channel_unit(c)}/s^2"


# name -> (unit, long name); the logged base columns (engine/layout.py LOG) and plant states
SIGNALS: dict[str, tuple[str, str]] = {
    "t": ("s", "time of the control sample"),
    **{c: (channel_unit(c), AXIS_LONG[c]) for c in L.CHANNELS},
    **{f"d{c}": (_rate(c), f"rate of {AXIS_LONG[c]}") for c in L.CHANNELS},
    "x_ref": ("m", "reference x position"), "y_ref": ("m", "reference y position"),
    "z_ref": ("m", "reference z position"), "psi_ref": ("rad", "reference yaw angle"),
    "phi_ref": ("rad", "roll command of the outer loop (NaN: the controller has none)"),
    "theta_ref": ("rad", "pitch command of the outer loop (NaN: the controller has none)"),
    "u_m": ("N", "applied total thrust"), "u_phi": ("N m", "applied roll torque"),
    "u_theta": ("N m", "applied pitch torque"), "u_psi": ("N m", "applied yaw torque"),
    "omega_r": ("rad/s", "rotor speed sum w1 - w2 + w3 - w4 (gyroscopic term)"),
    **{f"w{i}": ("rad/s", f"applied speed of rotor {i}") for i in range(1, 5)},
    **{f"w{i}_cmd": ("rad/s", f"commanded speed of rotor {i} (before any limit)")
       for i in range(1, 5)},
    **{f"d_{c}": (_acceleration(c), f"disturbance acceleration on {c}") for c in L.CHANNELS},
    "qw": ("-", "attitude quaternion, scalar part (body to world, Hamilton)"),
    "qx": ("-", "attitude quaternion, x part"), "qy": ("-", "attitude quaternion, y part"),
    "qz": ("-", "attitude quaternion, z part"),
    "omega_x": ("rad/s", "body angular rate about body x"),
    "omega_y": ("rad/s", "body angular rate about body y"),
    "omega_z": ("rad/s", "body angular rate about body z"),
    "wind_x": ("m/s", "air velocity, world x (mean wind + gusts + turbulence)"),
    "wind_y": ("m/s", "air velocity, world y (mean wind + gusts + turbulence)"),
    "wind_z": ("m/s", "air velocity, world z (mean wind + gusts + turbulence)"),
}

DIAG = "controller diagnostic"
# the built-in controllers' diagnostics (control/*.py DIAGNOSTICS) whose unit is known
DIAGNOSTICS: dict[str, tuple[str, str]] = {
    "phi_c": ("rad", f"{DIAG}: roll command"), "theta_c": ("rad", f"{DIAG}: pitch command"),
    "dphi_c": ("rad/s", f"{DIAG}: roll command rate"),
    "dtheta_c": ("rad/s", f"{DIAG}: pitch command rate"),
    "ddphi_c": ("rad/s^2", f"{DIAG}: roll command acceleration"),
    "ddtheta_c": ("rad/s^2", f"{DIAG}: pitch command acceleration"),
    **{f"vsp_{a}": ("m/s", f"{DIAG}: velocity setpoint {a}") for a in "xyz"},
    **{f"asp_{a}": ("m/s^2", f"{DIAG}: acceleration setpoint {a}") for a in "xyz"},
    **{f"wsp_{a}": ("rad/s", f"{DIAG}: body-rate setpoint {a}") for a in "pqr"},
    **{f"e_W{a}": ("rad/s", f"{DIAG}: angular velocity error {a} (Lee et al. 2010)")
       for a in "xyz"},
    "thrust_f": ("N", f"{DIAG}: commanded thrust (Lee et al. 2010)"),
    **{f"delta_{n}": (SIGNALS[n][0], f"{DIAG}: deviation of {n} from the operating point")
       for n in L.STATE_NAMES},
    **{f"dhat_{c}": (_acceleration(c), f"{DIAG}: disturbance estimate on {c} (ADRC observer)")
       for c in L.CHANNELS},
    **{f"ehat_{c}": (channel_unit(c), f"{DIAG}: observer error on {c} (ADRC)")
       for c in L.CHANNELS},
    # the chapter's laws and STSMC (control/bsc.py, smc.py, pidsmc.py, stsmc.py): each logs a
    # sliding variable, a rate of the channel's error, and the chapter laws its Lyapunov value
    **{f"s_{c}": (_rate(c), f"{DIAG}: sliding variable of {c} (BsC e1 = de + c1 e, SMC and "
                  "STSMC s = de + lambda e, PIDSMC sigma = K_P e + K_I int e + K_D de)")
       for c in L.CHANNELS},
    **{f"V_{c}": (f"({_rate(c)})^2", f"{DIAG}: Lyapunov function of {c} (SMC s^2/2, PIDSMC "
                  "sigma^2/2; BsC e^2/2 + e1^2/2 adds the squared error numerically, as the "
                  "chapter does)") for c in L.CHANNELS},
    **{f"I_v{a}": ("m", f"{DIAG}: integral of the velocity error {a} (PID; clamped at "
                   "vel_i_max / I_vel)") for a in "xyz"},
    **{f"I_{a}": ("rad", f"{DIAG}: integral of the body-rate error {a} (PID; clamped at "
                  "rate_i_max / I_rate)") for a in "pqr"},
    **{f"e_R{a}": ("-", f"{DIAG}: attitude error e_R {a} = vee(R_d^T R - R^T R_d)/2 (Lee et "
                   "al. 2010, Eq. 10)") for a in "xyz"},
    **{f"nu_{c}": (_acceleration(c), f"{DIAG}: super-twisting integral term of {c} (STSMC; "
                   "it tends to minus the disturbance)") for c in L.CHANNELS},
}

# the sliding variable s = de + lambda e of each channel (docs/controllers.md; control/smc.py)
# is a rate of the channel's error: the unit of the channel's rate d<c>
SLIDING_UNITS: dict[str, str] = {c: SIGNALS[f"d{c}"][0] for c in L.CHANNELS}


def signal_unit(name: str) -> str:
    """The human-spelled unit of a logged signal or built-in diagnostic (KeyError if unknown)."""
    if name in SIGNALS:
        return SIGNALS[name][0]
    return DIAGNOSTICS[name][0]
