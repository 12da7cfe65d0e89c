"""Linear models of the plants and python-control interop (linearize.py)."""

from quadrobust.linear.linearize import Trim, linearize, to_time_response, trim

__all__ = ["Trim", "linearize", "to_time_response", "trim"]
