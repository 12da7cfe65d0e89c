"""The rows of a lane block (quadrobust/lanes.py) that the parts share, declared once.

A block holds W vehicles, quantity-major: the rows below, then the engine's own
(engine/lanes.py: ENGINE_ROWS). A part's lane form reads and writes its rows through lane views
at these constant offsets, so the compiler sees constant distances between every pair of
accesses and vectorises the loop over the lanes. The sizes are the largest a part may use; a
plant, controller or tableau that needs more has no lane form and flies in the per-vehicle batch.
"""

from __future__ import annotations

from numba import float64, int64, types, void

from quadrobust.layouts import Layout
from quadrobust.model import layout as L
from quadrobust.model.parts import HELD
from quadrobust.model.sensing import SENSOR_STATE, SENSORS
from quadrobust.model.weather import MAX_ORDER, N_WEATHER

MAX_DIAG = 64  # diagnostics a controller may write (control/contract.py reads it from here)
# a plant's lane state: the Euler view (rows 0-11) and the rotor speeds (12-15) that the engine
# reads; a plant whose view is not its state keeps its own state after them, from OWN_STATE
LANE_ROTORS = L.N_STATE
OWN_STATE = LANE_ROTORS + 4
MAX_STATE = 40  # the lane state's rows
MAX_WORK = 96  # its scratch
MAX_GAINS = 64  # packed gains of a controller with a lane form
MAX_MEMORY = 128  # its memory

BLOCK = Layout("LaneBlock", [
    ("state", MAX_STATE),  # the plant's state
    ("measured", L.N_STATE),  # what the controller sees (the Euler view with perfect sensing)
    ("ref", L.N_REF), ("dist", 6), "omega_r",  # the sample's reference, disturbance, varpi_{k-1}
    ("u", 4), ("cmd", 2), ("diag", MAX_DIAG),  # the controller's outputs
    ("nominal", L.N_PARAMS), ("gains", MAX_GAINS), ("memory", MAX_MEMORY),
    ("plant", L.N_PARAMS), ("held", HELD.size), ("wsq", 4),  # the actuators' outputs
    ("work", MAX_WORK), "in_range",  # the plant's scratch; 0 where a lane needs the exact redo
    # the "sensors" model's parameters and state; its reading ring, as long as the batch's
    # longest latency needs, is a buffer of its own beside the block (engine/lane_kernel.py)
    ("sensors", SENSORS.size), ("sensing", SENSOR_STATE.size),
    ("weather", N_WEATHER),  # the run's weather vector (model/weather.py: gust scale, turbulence)
    ("turbulence", 3 * MAX_ORDER), ("turb_scratch", 6), ("turb_now", 3),  # the filters' state
])
B = BLOCK.at

_v = float64[::1]
# step_lanes(t, dt, block, lanes): the controller's step on every lane of one block
LANE_STEP_SIGNATURE = void(float64, float64, _v, int64)
# advance_lanes(block, dstages, k, substeps, h, tableau, lanes): the plant over one period
LANE_ADVANCE_SIGNATURE = void(_v, float64[:, :, ::1], int64, int64, float64, float64[:, ::1],
                              int64)
LANE_STEP_TYPE = types.FunctionType(LANE_STEP_SIGNATURE)
LANE_ADVANCE_TYPE = types.FunctionType(LANE_ADVANCE_SIGNATURE)
