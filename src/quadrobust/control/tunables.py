"""What `tune` searches for a law with one block of gains per channel (Controller.tunable)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from quadrobust.control.contract import Tunable

# channel groups tuned together: x and y share their gains, phi and theta theirs
GROUPS = {"xy": ("x", "y"), "z": ("z",), "attitude": ("phi", "theta"), "psi": ("psi",)}


def channel_tunables(gains: tuple[str, ...], floors: dict[str, Callable[..., Any]] | None = None,
                     groups: dict[str, tuple[str, ...]] | None = None) -> tuple[Tunable, ...]:
    """The tuned coordinates of a per-channel law: each gain of `gains` once per channel group
    (GROUPS: x and y share, phi and theta share), as "group.gain". floors: gain -> a function
    (channel block of the default gains, D) -> lower bound, with D the largest disturbance of
    the group's channels (the reaching conditions of sliding-mode laws), or a pair (function,
    why) where the bound comes from another condition; the group takes the largest bound of
    its channels."""
    groups = groups or GROUPS
    out = []
    for group, channels in groups.items():
        for gain in gains:
            floor = None
            if floors and gain in floors:
                rule = floors[gain]
                rule, why = rule if isinstance(rule, tuple) else (rule, None)
                floor = _group_floor(rule, group, gain, channels, why)
            out.append(Tunable(f"{group}.{gain}", tuple(("gains", c, gain) for c in channels),
                               floor))
    return tuple(out)


def _group_floor(rule: Callable[..., float], group: str, gain: str, channels: tuple[str, ...],
                 why: str | None = None) -> Callable[[Any, dict[str, float]], Any]:
    def floor(default: Any, bound: dict[str, float]) -> tuple[float, str]:
        d = max(bound[c] for c in channels)
        value = max(rule(getattr(default.gains, c), d) for c in channels)
        return value, f"{group}.{gain} >= {value:.4g} ({why or f'reaching condition, D = {d:g}'})"

    return floor


def reaching_floor(margin: float, scale: str | None = None) -> Callable[[Any, float], float]:
    """A lower bound margin * D (times the block's gain `scale`, e.g. K_D) on a switching gain."""
    return lambda block, d: margin * d * (float(getattr(block, scale)) if scale else 1.0)
