"""Index layouts of the float64 arrays that cross into the kernels, each declared once.

A layout is an ordered list of fields; a field is one entry (``"mass"``), a block of n entries
(``("k_d", 3)``, entries ``k_d0..k_d2``) or a block with named entries
(``("state", ("x", "y", ...))``). :class:`Layout` computes every field's first index and the
total size; ``layout.at`` is a named tuple of those indices (plus ``size``) that the Numba
kernels read as compile-time constants (``p[P.mass]``, ``log[row, C.state + i]``), and
``layout.names`` the expanded entry names (log columns, metric names). No index is kept by hand.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from typing import Any

Field = str | tuple[str, int] | tuple[str, Sequence[str]]


class Layout:
    """An index layout: `at` (named tuple of first indices and `size`), `names`, `size`."""

    def __init__(self, typename: str, fields: Sequence[Field]):
        offsets: dict[str, int] = {}
        spans: dict[str, slice] = {}
        names: list[str] = []
        for f in fields:
            if isinstance(f, str):
                key, entries = f, (f,)
            else:
                key, spec = f
                entries = tuple(f"{key}{i}" for i in range(spec)) if isinstance(spec, int) \
                    else tuple(spec)
            if key in offsets or key == "size":
                raise ValueError(f"layout {typename}: field '{key}' declared twice or reserved")
            offsets[key] = len(names)
            spans[key] = slice(len(names), len(names) + len(entries))
            names.extend(entries)
        if len(set(names)) != len(names):
            raise ValueError(f"layout {typename}: entry names repeat")
        self.typename = typename
        self.fields = tuple(offsets)
        self.names: tuple[str, ...] = tuple(names)
        self.size = len(names)
        self.at: Any = namedtuple(typename, [*offsets, "size"])(*offsets.values(), self.size)
        self._spans = spans

    def span(self, key: str) -> slice:
        """The slice of field `key`."""
        return self._spans[key]

    def entries(self, key: str) -> tuple[str, ...]:
        return self.names[self.span(key)]

    def __len__(self) -> int:
        return self.size

    def tuple_reader(self) -> Any:
        """A Numba function, inlined, that reads a float64 array of this layout into a tuple
        (a[0], ..., a[size - 1]): kernels hold their parameters in registers that way, where
        reads from an array are repeated after every store to another array (possible alias).
        Generated from the layout's size, since numba's to_fixed_tuple builds the tuple by an
        indexed loop that costs ~400 ns per call (design-notes)."""
        from numba import njit

        entries = ", ".join(f"a[{i}]" for i in range(self.size))
        source = f"def read_{self.typename}(a):\n    return ({entries},)\n"
        namespace: dict[str, Any] = {}
        exec(compile(source, f"<layout {self.typename}>", "exec"), namespace)  # noqa: S102
        return njit(inline="always", error_model="numpy")(namespace[f"read_{self.typename}"])
