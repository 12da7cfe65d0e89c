"""Names of the logged columns, the in-kernel metric accumulators and the run status codes."""

from __future__ import annotations

from quadrobust.model import layout as L

# One logged row per control sample: state at t, references, inputs applied over the following
# period, rotor speeds, disturbances at t, then the controller's diagnostics.
LOG_COLUMNS = (
    ("t",) + L.STATE_NAMES
    + ("x_ref", "y_ref", "z_ref", "psi_ref", "phi_ref", "theta_ref")
    + L.INPUT_NAMES + ("omega_r",) + L.ROTOR_NAMES
    + tuple("d_" + c for c in L.CHANNELS)
)
C_T = 0
C_STATE = 1
C_REF = 13
C_ATT_REF = 17
C_U = 19
C_OMEGA_R = 23
C_ROTOR = 24
C_DIST = 28
N_LOG_BASE = 34
assert len(LOG_COLUMNS) == N_LOG_BASE

TRACKED = ("x", "y", "z", "psi")
# in-kernel accumulators (whole run, rectangle rule over samples k = 0..N-1)
ACCUMULATORS = (
    tuple(f"ise_{c}" for c in TRACKED)
    + tuple(f"iae_{c}" for c in TRACKED)
    + tuple(f"itae_{c}" for c in TRACKED)
    + tuple(f"emax_{c}" for c in TRACKED)
    + ("sumsq_pos",)
    + tuple(f"tv_{u}" for u in L.INPUT_NAMES)
    + tuple(f"energy_{u}" for u in L.INPUT_NAMES)
    + tuple(f"umax_{u}" for u in L.INPUT_NAMES)
    + ("sat_samples", "negative_omega_sq_samples", "peak_omega", "max_tilt", "aero_energy",
       "n_samples")
)
A_ISE = 0
A_IAE = 4
A_ITAE = 8
A_EMAX = 12
A_SUMSQ_POS = 16
A_TV = 17
A_ENERGY = 21
A_UMAX = 25
A_SAT = 29
A_NEG = 30
A_PEAK_OMEGA = 31
A_MAX_TILT = 32
A_AERO = 33
A_N = 34
N_ACCUMULATORS = len(ACCUMULATORS)
assert N_ACCUMULATORS == A_N + 1

# status vector: [code, step index at stop, time at stop, logged rows]
STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_TILT = 2
STATUS_POSITION = 3
STATUS_SPEED = 4
STATUS_CONTROL_NONFINITE = 5
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "diverged: state not finite",
    STATUS_TILT: "diverged: |roll| or |pitch| reached pi/2 (Euler-angle singularity)",
    STATUS_POSITION: "diverged: position beyond max_position",
    STATUS_SPEED: "diverged: a speed beyond max_speed",
    STATUS_CONTROL_NONFINITE: "diverged: controller output not finite",
}
N_STATUS = 4
