"""quadrobust: robust nonlinear trajectory-tracking control of quadrotors (the chapter's BsC,
SMC and PIDSMC, and the field's baselines: PX4-style PID, SE(3), super-twisting, ADRC, LQR).

The chapter's corrected model (spec §1), its three controllers (§3) and scenarios (§4) on a
Numba sampled-data engine. Entry points: `simulate`, `simulate_batch`, `load_scenario`,
`load_vehicle`, `register_controller`, `linearize`. They are imported on first use, so importing the package
(for instance by the command line's `scenarios` or `show`) does not load the Numba kernels.
"""

from __future__ import annotations

import importlib
from typing import Any

from quadrobust import vector_width
from quadrobust.kernel_cache import invalidate_stale_kernels

__version__ = "0.9.0.dev1"

invalidate_stale_kernels()  # before any kernel module is imported (kernel_cache.py says why)
vector_width.prefer_full_width()  # before Numba builds its code generator (vector_width.py)

_EXPORTS = {
    "Controller": "quadrobust.control.contract",
    "get_controller": "quadrobust.control.contract",
    "register_controller": "quadrobust.control.contract",
    "simulate": "quadrobust.engine.simulate",
    "simulate_batch": "quadrobust.engine.simulate",
    "load_vehicle": "quadrobust.model.vehicle",
    "load_scenario": "quadrobust.scenario.config",
    "linearize": "quadrobust.linear.linearize",
    "trim": "quadrobust.linear.linearize",
    "Trim": "quadrobust.linear.linearize",
    "to_time_response": "quadrobust.linear.linearize",
}
__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'quadrobust' has no attribute '{name}'")
