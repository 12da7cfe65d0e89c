"""quadrobust: robust nonlinear trajectory-tracking control of quadrotors (BsC, SMC, PIDSMC).

The chapter's corrected model (spec §1), its three controllers (§3) and scenarios (§4) on a
Numba sampled-data engine. Entry points: `simulate`, `simulate_batch`, `load_scenario`,
`load_vehicle`, `register_controller`.
"""

__version__ = "0.1.0"

from quadrobust.control.contract import Controller, get_controller, register_controller  # noqa: E402
from quadrobust.engine.simulate import simulate, simulate_batch  # noqa: E402
from quadrobust.model.vehicle import load_vehicle  # noqa: E402
from quadrobust.scenario.config import load_scenario  # noqa: E402

__all__ = ["Controller", "get_controller", "load_scenario", "load_vehicle", "register_controller",
           "simulate", "simulate_batch", "__version__"]
