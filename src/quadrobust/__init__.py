"""quadrobust: robust nonlinear trajectory-tracking control of quadrotors (BsC, SMC, PIDSMC)."""

__version__ = "0.1.0"
