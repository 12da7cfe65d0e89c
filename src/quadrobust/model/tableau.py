"""Explicit Runge-Kutta methods defined by their Butcher tableaux (one step function serves all)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tableau:
    name: str
    order: int
    a: np.ndarray  # (s, s) strictly lower triangular
    b: np.ndarray  # (s,)
    c: np.ndarray  # (s,)


def _t(name: str, order: int, a: list[list[float]], b: list[float], c: list[float]) -> Tableau:
    return Tableau(name, order, np.array(a, dtype=np.float64), np.array(b, dtype=np.float64),
                   np.array(c, dtype=np.float64))


TABLEAUX = {
    "euler": _t("euler", 1, [[0.0]], [1.0], [0.0]),
    "midpoint": _t("midpoint", 2, [[0, 0], [0.5, 0]], [0, 1], [0, 0.5]),
    "heun": _t("heun", 2, [[0, 0], [1, 0]], [0.5, 0.5], [0, 1]),
    "rk3": _t("rk3", 3, [[0, 0, 0], [0.5, 0, 0], [-1, 2, 0]], [1 / 6, 2 / 3, 1 / 6], [0, 0.5, 1]),
    "rk4": _t(
        "rk4", 4,
        [[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]],
        [1 / 6, 1 / 3, 1 / 3, 1 / 6],
        [0, 0.5, 0.5, 1],
    ),
}
