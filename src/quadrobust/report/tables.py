"""The best value of each metric column of a report table.

A column's direction is "lower", "higher" or "zero" (closest to zero). Only finite numbers
compete: NaN ("n/a"), infinities ("not settled") and text never win, nor do the rows of a run
whose status is not "ok". Equal values (to a relative 1e-9) are all marked.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

TIE_RTOL = 1e-9


def number(cell: Any) -> float | None:
    """The finite number in a cell (a float, an int or a numeric string), else None."""
    if isinstance(cell, (bool, np.bool_)):
        return None
    if isinstance(cell, np.generic):
        cell = cell.item()
    if isinstance(cell, str):
        try:
            cell = float(cell)
        except ValueError:
            return None
    if isinstance(cell, (int, float)) and math.isfinite(cell):
        return float(cell)
    return None


def _score(v: float, way: str) -> float:
    if way == "lower":
        return v
    if way == "higher":
        return -v
    if way == "zero":
        return abs(v)
    raise ValueError(f"direction {way!r}: expected lower, higher or zero")


def best_cells(rows: list[list[Any]], better: dict[int, str],
               status_col: int | None = None) -> set[tuple[int, int]]:
    """(row, column) of every best cell of the columns in `better` (column -> direction)."""
    out: set[tuple[int, int]] = set()
    usable = [i for i, r in enumerate(rows)
              if status_col is None or str(r[status_col]) == "ok"]
    if len(usable) < 2:
        return out  # a lone row is no comparison
    for j, way in better.items():
        scored = [(i, _score(v, way)) for i in usable
                  if (v := number(rows[i][j])) is not None]
        if not scored:
            continue
        top = min(s for _, s in scored)
        out |= {(i, j) for i, s in scored if math.isclose(s, top, rel_tol=TIE_RTOL,
                                                          abs_tol=1e-300)}
    return out
