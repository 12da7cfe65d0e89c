"""The machine operations the polynomial kernels are built from, as LLVM sees them.

- `sqrt`: the IEEE square root (correctly rounded, NaN below zero) as the `llvm.sqrt`
  intrinsic, one instruction on every x86-64 and AArch64 machine. Numba lowers `math.sqrt` to a
  call of libm's `sqrt` (to keep its errno), which LLVM turns into the instruction only where it
  can prove the argument non-negative; elsewhere the call stays and a lane loop with a call in it
  is not vectorised. The value is the same bits as libm's for every input.
- `rint`: the nearest integer, ties to even, as the `llvm.rint` intrinsic (one rounding
  instruction, vectorised). The same value as (x + 1.5 2^52) - 1.5 2^52 for |x| < 2^51 but
  for the sign of a zero (rint(-0.3) = -0, the sum +0; rint(x) + 0.0 is the sum's bits), and
  unlike that sum it survives reassociation (fast-math folds (x + c) - c to x).
- `bits_of` and `float_of`: the 64 bits of a double and back (a bit cast, no instruction), for
  2^n and the exponent of a double in exp and log.
"""

from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _sqrt(typingctx, x):
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.sqrt", [args[0].type])
        return builder.call(fn, args)

    return x(x), codegen


@intrinsic
def _rint(typingctx, x):
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic("llvm.rint", [args[0].type])
        return builder.call(fn, args)

    return x(x), codegen


@intrinsic
def _bits_of(typingctx, x):
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(x), codegen


@intrinsic
def _float_of(typingctx, n):
    if not isinstance(n, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        v = context.cast(builder, args[0], signature.args[0], types.int64)
        return builder.bitcast(v, ir.DoubleType())

    return types.float64(n), codegen


@njit(cache=True, error_model="numpy", forceinline=True)
def sqrt(x):
    """The correctly rounded square root; NaN for x < 0 (no errno, no call)."""
    return _sqrt(x)


@njit(cache=True, error_model="numpy", forceinline=True)
def rint(x):
    """x rounded to the nearest integer, ties to even (as a float; no call)."""
    return _rint(x)


@njit(cache=True, error_model="numpy", forceinline=True)
def bits_of(x):
    """The IEEE-754 bits of the double x as an int64."""
    return _bits_of(x)


@njit(cache=True, error_model="numpy", forceinline=True)
def float_of(n):
    """The double whose IEEE-754 bits are the int64 n."""
    return _float_of(n)


@njit(cache=True, error_model="numpy", forceinline=True)
def pow2(n):
    """2.0**n for an integer n in [-1022, 1023], exactly, from its exponent bits."""
    return float_of((n + 1023) << 52)


@intrinsic
def _select(typingctx, cond, a, b):
    if not isinstance(cond, types.Boolean) or a != b:
        return None

    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])

    return a(cond, a, b), codegen


@njit(cache=True, error_model="numpy", forceinline=True)
def select(cond, a, b):
    """a where cond else b, as one LLVM select: both operands are evaluated, no branch. (A
    Python conditional expression becomes a branch that the compiler turns into a select only
    where both arms are cheap and safe to evaluate; a loaded operand, for one, is not.)"""
    return _select(cond, a, b)
