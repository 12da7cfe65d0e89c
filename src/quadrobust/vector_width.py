"""Full-width vectors on AVX-512 machines: the lane batch's loops on 512-bit registers.

LLVM's tuning for the AVX-512 server cores (Skylake-X onwards) prefers 256-bit vectors
("prefer-256-bit"), because early cores lowered their clock under 512-bit arithmetic. The lane
batch (engine/lanes.py) is a block of W = 8 doubles per quantity, one 512-bit register; on this
project's AVX-512 machine the loops on full-width registers ran 12-14 % faster per batch
(docs/benchmarks.md). So before Numba builds its code generator, the package asks for the host's
own features with "-prefer-256-bit" added. The arithmetic is the same instructions on more lanes
(no fused multiply-add, no reassociation: the default mode has no fast-math flags), so results
are bit for bit those of 256-bit code; tests/test_lane_engine.py compares them with single runs.

A NUMBA_CPU_FEATURES that the user set is left alone, and so is a process whose Numba already
built its code generator (a kernel compiled or loaded before quadrobust was imported): the
setting then does not apply and the kernels run on 256-bit vectors. This module must not import
Numba (quadrobust/__init__.py imports it; kernel_cache.py says why).
"""

from __future__ import annotations

import os
import platform
import sys

_ADDED = "-prefer-256-bit"


def full_width_features() -> str | None:
    """The host's LLVM feature string with 512-bit vectors preferred, or None where that does
    not apply (not x86-64, no AVX-512, or LLVM cannot say)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return None
    try:
        import llvmlite.binding as llvm

        features = llvm.get_host_cpu_features().flatten()
    except (ImportError, RuntimeError):
        return None
    if "+avx512f" not in features.split(","):
        return None
    return f"{features},{_ADDED}"


setting = "not asked"  # what prefer_full_width() did (benchmarks/engine_throughput.py prints it)


def prefer_full_width() -> str:
    """Ask Numba for 512-bit vectors before it builds its code generator; says what was done."""
    global setting
    setting = _prefer_full_width()
    return setting


def _prefer_full_width() -> str:
    if os.environ.get("NUMBA_CPU_FEATURES"):
        return "left alone: NUMBA_CPU_FEATURES is set"
    numba = sys.modules.get("numba")
    if numba is not None:
        from numba.core import config, registry

        if "_toplevel_target_context" in vars(registry.cpu_target) or config.CPU_FEATURES:
            return "left alone: Numba's code generator was built before quadrobust was imported"
    features = full_width_features()
    if features is None:
        return "not applicable: no AVX-512 on this machine"
    if numba is not None:
        config.CPU_FEATURES = features
    else:
        os.environ["NUMBA_CPU_FEATURES"] = features
    return "512-bit vectors preferred"
