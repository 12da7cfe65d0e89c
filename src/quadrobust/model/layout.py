"""Index layouts of the model's arrays (quadrobust/layouts.py declares them).

Channel order is j = 0..5 = (x, y, z, phi, theta, psi) everywhere: in the controllers' state
view, the disturbances, the gains and the logs. The spec's Eq. (38) order X1..X12 = (phi, dphi,
theta, dtheta, psi, dpsi, x, dx, y, dy, z, dz) is only a relabelling of this one
(docs/equations.md). Each plant declares its own state layout (model/plants/); every plant
offers the controllers this 12-entry Euler view of its state (`VIEW`).
"""

from __future__ import annotations

from quadrobust.layouts import Layout

CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
N_CHANNELS = 6
X, Y, Z, PHI, THETA, PSI = range(6)

# The Euler view of a plant's state that the controllers see: [q_0..q_5, dq_0..dq_5]
VIEW = Layout("View", [("q", CHANNELS), ("dq", tuple("d" + c for c in CHANNELS))])
V = VIEW.at
STATE_NAMES = VIEW.names
N_STATE = VIEW.size

ROTOR_NAMES = ("w1", "w2", "w3", "w4")

# Vehicle parameter vector (the plant's, or the vehicle a controller believes in); SI units.
PARAMS = Layout("Params", [
    "mass", "gravity", "arm", ("inertia", ("Ixx", "Iyy", "Izz")), "Jr",
    "thrust",  # b, N s^2
    "drag",  # d, N m s^2
    ("k_d", ("k_dx", "k_dy", "k_dz")),  # linear translational drag (N s/m)
    ("k_ang", ("k_dphi", "k_dtheta", "k_dpsi")),  # quadratic angular drag (chapter plant)
    "drag_physical",  # 0: chapter's -k*w^2 (E4, default); 1: physical -k*w*|w|
    "rotor_drag",  # k_rd, N/(rad/s)/(m/s): rotor drag force -k_rd Omega_i v_air (rigid body)
    "limits_on",  # 0/1 rotor-speed limits applied by the actuators
    "omega_min", "omega_max",  # rad/s
    "motor_tau",  # first-order motor time constant (s); 0: rotors follow the command at once
    "accel_max",  # rotor acceleration limit (rad/s^2); 0: none
    # derived coefficients, filled by model.vehicle.derive() from the entries above (never by
    # hand): the kernels multiply by them instead of dividing by parameters in every evaluation.
    "inv_mass",
    ("inv_inertia", ("1/Ixx", "1/Iyy", "1/Izz")),
    ("a1", ("a1", "b1", "c1")),  # (Iyy-Izz)/Ixx, (Izz-Ixx)/Iyy, (Ixx-Iyy)/Izz
    ("a2", ("a2", "b2")),  # Jr/Ixx, Jr/Iyy
    ("a3", ("a3", "b3", "c3")),  # k_dphi/Ixx, k_dtheta/Iyy, k_dpsi/Izz
    ("k_d_m", ("k_dx/m", "k_dy/m", "k_dz/m")),
    "inv_4b", "inv_4d", "inv_2bl",  # the inverse mixer's coefficients (spec §1.3)
    "lag_on",  # 1 when motor_tau > 0
    "inv_tau",  # 1/motor_tau (0 without lag)
    "accel_on",  # 1 when accel_max > 0
])
P = PARAMS.at
N_PARAMS = PARAMS.size

# Reference vector handed to a controller at each sample: r, dr, ddr of (x, y, z, psi).
REF_CHANNELS = ("x", "y", "z", "psi")
REF = Layout("Ref", [("r", REF_CHANNELS), ("dr", tuple("d" + c + "_ref" for c in REF_CHANNELS)),
                     ("ddr", tuple("dd" + c + "_ref" for c in REF_CHANNELS))])
R = REF.at
N_REF = REF.size

INPUT_NAMES = ("u_m", "u_phi", "u_theta", "u_psi")
