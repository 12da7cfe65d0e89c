"""The elementary functions of every kernel: polynomial and rational forms written as plain
arithmetic, so that a loop over vehicles vectorises (no call into libm, no data-dependent
branch: selects instead). Each is compiled once and inlined by LLVM (`forceinline`, the
alwaysinline attribute), not copied into every caller's Numba IR (`inline="always"`): that
copy and its type inference at every call site took half the engine's compile time
(design-notes 57); the runs are as fast and give the same bits. One module for the whole
engine; the scalar runs and the lane batch (engine/lanes.py) call the same forms, so they give
the same bits.

- trig.py: sincos (Cody-Waite reduction, fdlibm kernels), the RK-stage series sincos_near
- inverse.py: atan, atan2, asin (Cephes)
- exponential.py: exp, log (Cephes, fdlibm), tanh (Cephes)
- bits.py: sqrt as the IEEE instruction, the bit casts behind 2^n

Each states its maximum error; tests/test_elementary.py checks them against libm.
"""

from quadrobust.model.elementary.bits import select, sqrt
from quadrobust.model.elementary.exponential import exp, log, tanh, tanh_branching
from quadrobust.model.elementary.inverse import asin, atan, atan2
from quadrobust.model.elementary.trig import (
    NEAR_MAX,
    REDUCE_MAX,
    sincos,
    sincos_near,
    sincos_near_series,
    sincos_reduced,
)

__all__ = ["NEAR_MAX", "REDUCE_MAX", "asin", "atan", "atan2", "exp", "log", "select", "sincos",
           "sincos_near", "sincos_near_series", "sincos_reduced", "sqrt", "tanh",
           "tanh_branching"]
