"""Lane views: one vehicle of a structure-of-arrays block, indexed like a 1-D array.

The lane batch (engine/lanes.py) keeps the runs of a block of W vehicles in one contiguous
float64 buffer (float32 for `--precision float32`, engine/precision.py), quantity-major:
entry i of a quantity that starts at row r is at buf[(r + i) * W + l] for lane l.
`lane(buf, r, l)` is that column as a `LaneView`, which the kernels index, slice (`v[a:]`,
`v[a:b]`) and assign like the 1-D arrays of a single run, so every part and law is written
once and compiled for both: on arrays for a single run, on lane views in a loop over the
lanes. With W a compile-time constant and r a constant of the caller's layout, every address
is base + constant + 8 l: the loop over l runs on packed vector instructions
(design-notes 49). A lane view has no length and no bounds check; slicing ignores the stop.
"""

from __future__ import annotations

import operator

from numba import njit, types
from numba.core import cgutils
from numba.extending import (
    intrinsic,
    make_attribute_wrapper,
    models,
    overload,
    register_model,
)

W = 8  # lanes per block: one 512-bit register of doubles (AVX-512), two of 256 bits (AVX2)


class LaneViewType(types.Type):
    """The Numba type of a lane view of a buffer of floats (float64; float32 for the lane
    batch's float32 precision, engine/precision.py): its items are of the buffer's type."""

    def __init__(self, dtype: types.Float = types.float64) -> None:
        self.dtype = dtype
        self.array_type = types.Array(dtype, 1, "C")
        super().__init__(name=f"LaneView({dtype})")


LANE_VIEW = LaneViewType()


@register_model(LaneViewType)
class _LaneViewModel(models.StructModel):
    def __init__(self, dmm, fe_type):  # type: ignore[no-untyped-def]
        super().__init__(dmm, fe_type, [("buf", fe_type.array_type), ("start", types.intp)])


make_attribute_wrapper(LaneViewType, "buf", "buf")
make_attribute_wrapper(LaneViewType, "start", "start")


@intrinsic
def _make(typingctx, buf, start):  # type: ignore[no-untyped-def]
    sig = LaneViewType(buf.dtype)(buf, types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        view = cgutils.create_struct_proxy(signature.return_type)(context, builder)
        view.buf = args[0]
        view.start = args[1]
        return view._getvalue()

    return sig, codegen


@intrinsic
def _load(typingctx, buf, index):  # type: ignore[no-untyped-def]
    """buf[index] without the negative-index wrap-around of array indexing, which is a compare
    and a select per access that hides the address from LLVM's dependence analysis."""
    sig = buf.dtype(buf, types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.load(builder.gep(ary.data, [args[1]], inbounds=True))

    return sig, codegen


@intrinsic
def _store(typingctx, buf, index, value):  # type: ignore[no-untyped-def]
    sig = types.void(buf, types.intp, value)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        value = context.cast(builder, args[2], signature.args[2], signature.args[0].dtype)
        builder.store(value, builder.gep(ary.data, [args[1]], inbounds=True))
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, error_model="numpy", inline="always")
def lane(buf, row, l):
    """Lane l of the block buf from row `row` on."""
    return _make(buf, row * W + l)


@overload(operator.getitem)
def _getitem(view, i):  # type: ignore[no-untyped-def]
    if not isinstance(view, LaneViewType):
        return None
    if isinstance(i, types.Integer):
        def item(view, i):  # type: ignore[no-untyped-def]
            return _load(view.buf, view.start + i * W)
        return item
    if isinstance(i, types.SliceType):
        def tail(view, i):  # type: ignore[no-untyped-def]
            return _make(view.buf, view.start + (0 if i.start is None else i.start) * W)
        return tail
    return None


@overload(operator.setitem)
def _setitem(view, i, value):  # type: ignore[no-untyped-def]
    if not isinstance(view, LaneViewType) or not isinstance(i, types.Integer):
        return None

    def store(view, i, value):  # type: ignore[no-untyped-def]
        _store(view.buf, view.start + i * W, value)
    return store
