"""Layouts of the logged columns, the in-kernel metric accumulators, the engine's work array
and the run status codes, each declared once (quadrobust/layouts.py)."""

from __future__ import annotations

from quadrobust.control.contract import MAX_DIAG
from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.parts import HELD

# One logged row per control sample: the true Euler view at t, references, inputs applied over
# the following period, rotor speeds applied at t, disturbances at t, the commanded rotor
# speeds; then the plant's own logged states, then the controller's diagnostics.
LOG = Layout("Log", [
    "t", ("state", L.STATE_NAMES), ("ref", ("x_ref", "y_ref", "z_ref", "psi_ref")),
    ("att_ref", ("phi_ref", "theta_ref")), ("u", L.INPUT_NAMES), "omega_r",
    ("rotor", L.ROTOR_NAMES), ("dist", tuple("d_" + c for c in L.CHANNELS)),
    ("rotor_cmd", tuple(w + "_cmd" for w in L.ROTOR_NAMES)),
])
C = LOG.at
LOG_COLUMNS = LOG.names
N_LOG_BASE = LOG.size

TRACKED = ("x", "y", "z", "psi")
# in-kernel accumulators (whole run, rectangle rule over samples k = 0..N-1)
ACC = Layout("Accumulators", [
    ("ise", tuple(f"ise_{c}" for c in TRACKED)), ("iae", tuple(f"iae_{c}" for c in TRACKED)),
    ("itae", tuple(f"itae_{c}" for c in TRACKED)), ("emax", tuple(f"emax_{c}" for c in TRACKED)),
    "sumsq_pos", ("tv", tuple(f"tv_{u}" for u in L.INPUT_NAMES)),
    ("energy", tuple(f"energy_{u}" for u in L.INPUT_NAMES)),
    ("umax", tuple(f"umax_{u}" for u in L.INPUT_NAMES)),
    ("infeasible", ("infeasible_samples",)), ("negative", ("negative_omega_sq_samples",)),
    "peak_omega", "max_tilt", "aero_energy", ("n", ("n_samples",)),
])
A = ACC.at
ACCUMULATORS = ACC.names
N_ACCUMULATORS = ACC.size

# the engine's own part of the work array; the plant's state and scratch follow it
WORK = Layout("EngineWork", [
    ("euler", L.N_STATE), ("measured", L.N_STATE), ("u", 4), ("u_prev", 4),
    ("wsq", 4), ("held", HELD.size), ("cmd", 2), ("diag", MAX_DIAG), ("d_now", 6),
    ("turbulence", 9), ("turb_scratch", 6), ("turb_now", 3),  # model/weather.py filters
])
# columns a run logs after the base columns and the plant's states when it has wind, and when
# its controller sees a measurement rather than the true view
WIND_COLUMNS = ("wind_x", "wind_y", "wind_z")
MEASURED_COLUMNS = tuple(n + "_meas" for n in L.STATE_NAMES)
W = WORK.at

# status vector: [code, step index at stop, time at stop, logged rows]
STATUS = Layout("Status", ["code", "k_stop", "t_stop", "rows"])
N_STATUS = STATUS.size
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
