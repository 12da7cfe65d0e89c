"""Design a linear controller in python-control and fly it in quadrobust.

1. quadrobust.linearize gives the chapter plant at hover as a control.StateSpace with named
   states (x..dpsi), inputs (u_m..u_psi) and outputs.
2. python-control designs a state feedback on it: here a pole placement of the closed loop
   (control.place), with the poles of a slower position loop than the LQR baseline's rule.
3. The gain matrix flies as the `lqr` controller's explicit K (the law u = u_ff - K delta of
   control/lqr.py), on the chapter's scenario 2; the run converts back to python-control's
   TimeResponseData.

Run:  quadrobust init python-control design.py && python design.py
"""

from __future__ import annotations

import control
import numpy as np

import quadrobust
from quadrobust.control.contract import get_controller


def design(vehicle: str = "A") -> tuple[control.StateSpace, np.ndarray]:
    plant = quadrobust.linearize(vehicle, plant="chapter")  # hover
    # one closed-loop pole set: each translational chain (x, y: 4 poles through the tilt;
    # z: 2) and each rotation (2)
    poles = [-1.5, -1.6, -1.7, -1.8, -1.5, -1.6,      # x, y, z outer modes
             -9.0, -9.5, -10.0, -10.5, -11.0, -11.5]  # tilt inner modes, yaw
    k = control.place(plant.A, plant.B, poles)
    return plant, k


def main() -> dict[str, float]:
    plant, k = design()
    closed = np.sort(np.linalg.eigvals(plant.A - plant.B @ k).real)
    lqr = get_controller("lqr")
    gains = lqr.gains_model.model_validate({"controller": {"name": "lqr"}, "K": k.tolist()})
    result = quadrobust.simulate("scenario2", "lqr", gains)
    response = quadrobust.to_time_response(result)
    print(f"linear model: {plant.nstates} states {plant.state_labels[:3]}..., inputs "
          f"{plant.input_labels}")
    print(f"closed-loop poles (real parts): {np.round(closed, 3)}")
    print(f"scenario 2 with the placed gain: status {result.status}, position RMSE "
          f"{result.metrics['rmse_pos']:.4f} m over {response.time[-1]:.1f} s")
    return {"rmse_pos": result.metrics["rmse_pos"], "slowest_pole": float(closed.max())}


if __name__ == "__main__":
    main()
