"""The lane batch in float32: twins of the compiled lane kernels with float32 arithmetic.

`twin32(d)` is a copy of the Numba dispatcher d and of every kernel it reaches, compiled again
so that its arithmetic is float32 where the source's is float64, without a second copy of any
source. The copy's code reads each float constant of its bytecode as a float32, each float (or
tuple of floats) among its globals too, and `float(.)` as `np.float32(.)`; its globals name the
twins of the kernels it calls (a dispatcher, or one reached as a module's attribute, `math` and
`np` included for their float constants); an explicit signature reads float32 for float64. A
lane view of a float32 block loads and stores float32 (quadrobust/lanes.py), so with the block,
the scenario's arrays and the scalars in float32 the whole step is float32, provided the source
writes its constants as floats: an integer operand (`2 * x`, `math.floor(x)`) would promote a
float32 to float64 (Numba follows NumPy's rules). tests/test_precision.py compiles kernels of the
law, the cascade and the plant afresh and reads their code for float64 arithmetic;
`benchmarks/float32_lanes.py --audit` counts it in the whole twins.

The elementary kernels of model/elementary/trig.py and inverse.py run in float32 like the rest
(their float64 polynomials, rounded to float32: errors stated in docs/lanes.md);
exponential.py's exp, log and tanh build their results from float64 bit fields, so the twin
evaluates them in float64 and rounds the result (`widen`, `narrow`).

Each twin's qualified name is the original's plus SUFFIX, so Numba's cache keeps its machine
code beside the original's (kernel_cache.py clears both when the sources change).
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np
from numba import njit
from numba import types as nt
from numba.core import cgutils
from numba.core.dispatcher import Dispatcher
from numba.extending import intrinsic

from quadrobust.limits import PRECISIONS  # noqa: F401 - where the engine's callers find it

SUFFIX = "__f32"
CACHE = True  # twins in Numba's cache (benchmarks/float32_lanes.py --audit compiles them afresh)
WIDE = "quadrobust.model.elementary.exponential"  # kernels built on float64 bit fields

_twins: dict[int, tuple[Dispatcher, Dispatcher]] = {}  # id(original) -> (original, twin)
_modules: dict[str, types.ModuleType] = {}


def _const32(c: Any) -> Any:
    """A bytecode constant or a global as the twin reads it."""
    if type(c) is float:
        return np.float32(c)
    if type(c) is tuple:
        return tuple(_const32(x) for x in c)
    if isinstance(c, types.CodeType):  # a nested function's code
        return c.replace(co_consts=tuple(_const32(x) for x in c.co_consts))
    return c


def _global_names(code: types.CodeType) -> set[str]:
    """The global names a function's code and the code nested in it read."""
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _global_names(c)
    return names


def _within(module: str | None, package: str) -> bool:
    return module is not None and (module == package or module.startswith(package + "."))


class _TwinModule(types.ModuleType):
    """A module as a twin reads it (`module.f` in a kernel): its kernels as their twins, its
    floats as float32."""

    def __init__(self, real: types.ModuleType) -> None:
        super().__init__(real.__name__)
        self._real = real

    def __getattr__(self, name: str) -> Any:
        return _as_read(getattr(self._real, name))


@intrinsic
def widen(typingctx, x):  # noqa: ANN001, ANN201
    """x as a float64 where it is a float32, else x as it is."""
    out = nt.float64 if x == nt.float32 else x

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        return context.cast(builder, args[0], x, out)
    return out(x), codegen


def _narrowed(t: nt.Type) -> nt.Type:
    if t == nt.float64:
        return nt.float32
    if isinstance(t, nt.BaseTuple):
        return nt.Tuple([_narrowed(e) for e in t.types])
    return t


@intrinsic
def narrow(typingctx, x):  # noqa: ANN001, ANN201
    """x with its float64s (a tuple's entries too) rounded to float32."""
    out = _narrowed(x)

    def codegen(context, builder, sig, args):  # noqa: ANN001, ANN202
        if not isinstance(x, nt.BaseTuple):
            return context.cast(builder, args[0], x, out)
        items = cgutils.unpack_tuple(builder, args[0], len(x.types))
        return context.make_tuple(builder, out, [context.cast(builder, v, a, b) for v, a, b in
                                                 zip(items, x.types, out.types, strict=True)])
    return out(x), codegen


def _evaluated_wide(d: Dispatcher) -> Dispatcher:
    """d evaluated in float64 on its float32 arguments, its result rounded to float32."""
    key = -id(d)
    if key not in _twins:
        n = d.py_func.__code__.co_argcount
        names = [f"a{i}" for i in range(n)]
        scope = {"widen": widen, "narrow": narrow, "target": d}
        name = d.py_func.__name__ + "_wide"
        exec(f"def {name}({', '.join(names)}):\n"  # noqa: S102 - a wrapper of a fixed form
             f"    return narrow(target({', '.join(f'widen({a})' for a in names)}))\n", scope)
        _twins[key] = (d, njit(error_model="numpy", inline="always")(scope[name]))
    return _twins[key][1]


def _as_read(value: Any) -> Any:
    """A global of a kernel as its twin reads it."""
    if type(value) is float or (type(value) is tuple and any(type(v) is float for v in value)):
        return _const32(value)
    if isinstance(value, Dispatcher):
        if _within(value.py_func.__module__, WIDE):
            return _evaluated_wide(value)
        return twin32(value)
    if isinstance(value, types.ModuleType) and (
            _within(value.__name__, "quadrobust") or value is math or value is np):
        if value.__name__ not in _modules:
            _modules[value.__name__] = _TwinModule(value)
        return _modules[value.__name__]
    return value


def signature32(sig: Any) -> Any:
    """A signature with float32 for float64 (scalars, arrays, function arguments)."""
    def conv(t: nt.Type) -> nt.Type:
        if t == nt.float64:
            return nt.float32
        if isinstance(t, nt.Array) and t.dtype == nt.float64:
            return t.copy(dtype=nt.float32)
        if isinstance(t, nt.FunctionType):
            return nt.FunctionType(signature32(t.signature))
        return t
    return conv(sig.return_type)(*[conv(a) for a in sig.args])


def twin32(d: Dispatcher) -> Dispatcher:
    """The float32 twin of the kernel d (made once per process; compiled or loaded from the
    cache now where d has explicit signatures, else at its first call)."""
    if id(d) in _twins:
        return _twins[id(d)][1]
    f = d.py_func
    scope: dict[str, Any] = dict(f.__globals__)
    g = types.FunctionType(_const32(f.__code__), scope, f.__name__ + SUFFIX,
                           _const32(f.__defaults__), f.__closure__)
    g.__qualname__ = f.__qualname__ + SUFFIX
    g.__doc__ = f.__doc__
    cached = CACHE and type(d._cache).__name__ != "NullCache"  # not a target option
    options = {k: v for k, v in d.targetoptions.items() if k != "nopython"}  # njit's own
    twin = njit(cache=cached, **options)(g)  # (passing it again warns on every twin)
    _twins[id(d)] = (d, twin)  # registered before the globals: a cycle finds it
    scope["float"] = np.float32
    for name in _global_names(f.__code__):
        if name in scope:
            scope[name] = _as_read(scope[name])
    if not d._can_compile:  # explicit signatures: compiled as the original was
        for sig in d.nopython_signatures:
            twin.compile(signature32(sig))
        twin.disable_compile()
    return twin
