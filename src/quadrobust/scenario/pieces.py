"""Piecewise signals of time: ordered pieces ``{until = ..., expr = "..."}`` (docs/scenarios.md)."""

from __future__ import annotations

import math
from typing import Any

from pydantic import field_validator

from quadrobust.config import StrictModel
from quadrobust.errors import ExpressionError
from quadrobust.scenario import expr as ex


class Piece(StrictModel):
    """One piece of a piecewise signal: `expr` holds on [previous until, until)."""

    until: float | str | None = None
    expr: str | float

    @field_validator("expr")
    @classmethod
    def _check_expr(cls, v: str | float) -> str | float:
        if isinstance(v, str):
            try:
                ex.parse(v)
            except ExpressionError as exc:
                raise ValueError(str(exc)) from None
        elif not math.isfinite(v):
            raise ValueError("must be finite")
        return v

    @field_validator("until")
    @classmethod
    def _check_until(cls, v: float | str | None) -> float | str | None:
        if isinstance(v, str):
            try:
                ex.constant_value(v)
            except ExpressionError as exc:
                raise ValueError(str(exc)) from None
        return v

    @property
    def until_value(self) -> float:
        if self.until is None:
            return math.inf
        if isinstance(self.until, str):
            return ex.constant_value(self.until)
        return float(self.until)

    @property
    def node(self) -> ex.Node:
        return ex.parse(self.expr) if isinstance(self.expr, str) else ("num", float(self.expr))


def piece_list(v: Any) -> Any:
    """A bare expression is shorthand for one piece."""
    if isinstance(v, str | int | float) and not isinstance(v, bool):
        return [{"expr": v}]
    return v


def check_order(pieces: list[Piece]) -> list[Piece]:
    if not pieces:
        raise ValueError("needs at least one piece")
    last = -math.inf
    for i, p in enumerate(pieces):
        u = p.until_value
        if p.until is None and i != len(pieces) - 1:
            raise ValueError(f"only the last piece may omit 'until' (piece {i} has none)")
        if u <= last:
            raise ValueError(f"'until' values must increase (piece {i}: {u} after {last})")
        last = u
    return pieces
