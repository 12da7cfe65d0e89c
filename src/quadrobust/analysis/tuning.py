"""Gain tuning by CMA-ES in log space (the `cma` package), each generation in one batch.

The objective is a weighted sum of metrics, each normalised by its value at the default gains
(so the default gains score the sum of the weights), plus an absolute rotor-feasibility penalty
and a divergence penalty. It is averaged over the given scenarios and, for robust tuning, over
a sample of plants. Constraints from the theory are bounds: gains stay positive (log space),
SMC's K > D and PIDSMC's eta > K_D D with D the largest disturbance of the channel group.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from quadrobust.config import StrictModel, read_toml, validate
from quadrobust.errors import ConfigError

GROUPS = {"xy": ("x", "y"), "z": ("z",), "attitude": ("phi", "theta"), "psi": ("psi",)}
TUNED = {"bsc": ("c1", "c2"), "smc": ("lam", "K"), "pidsmc": ("K_P", "K_I", "eta", "zeta")}
# gains with a lower bound from the theory: name -> margin over the disturbance bound D
REACHING = {"smc": ("K", 1.05), "pidsmc": ("eta", 1.05)}
SPAN = 10.0  # bounds: default / SPAN .. default * SPAN


class Objective(StrictModel):
    """Weights of the objective (defaults: position ITAE, yaw ITAE, input TV, feasibility)."""

    position_itae: float = Field(1.0, ge=0.0)
    yaw_itae: float = Field(1.0, ge=0.0)
    position_rmse: float = Field(0.0, ge=0.0)
    input_tv: float = Field(0.1, ge=0.0)
    feasibility: float = Field(10.0, ge=0.0)
    divergence_penalty: float = Field(1000.0, gt=0.0)


def load_objective(path: str | None) -> Objective:
    if path is None:
        return Objective()
    data = read_toml(Path(path))
    if set(data) - {"objective"}:
        raise ConfigError(str(path), f"expected one table [objective], found {sorted(data)}")
    return validate(Objective, data.get("objective", {}), str(path), prefix="objective")


def terms(m: dict[str, float], ok: bool, duration: float) -> dict[str, float]:
    """The raw terms of the objective for one run's whole-run metrics."""
    return {
        "position_itae": m["itae_x"] + m["itae_y"] + m["itae_z"],
        "yaw_itae": m["itae_psi"],
        "position_rmse": m["rmse_pos"],
        "input_tv": [m["tv_u_m"], m["tv_u_phi"], m["tv_u_theta"], m["tv_u_psi"]],
        "feasibility": m["saturation_time"] / duration,
        "diverged": 0.0 if ok else 1.0,
    }


def _ratio(value: float, ref: float) -> float:
    """value / ref; a term that is exactly zero at the default gains is taken unnormalised."""
    return value / ref if ref > 0 else value


def score(t: dict[str, Any], ref: dict[str, Any], w: Objective) -> tuple[float, dict[str, float]]:
    """Weighted, normalised objective and its breakdown."""
    parts = {
        "position_itae": w.position_itae * _ratio(t["position_itae"], ref["position_itae"]),
        "yaw_itae": w.yaw_itae * _ratio(t["yaw_itae"], ref["yaw_itae"]),
        "position_rmse": w.position_rmse * _ratio(t["position_rmse"], ref["position_rmse"]),
        "input_tv": w.input_tv * float(np.mean([_ratio(a, b) for a, b in zip(
            t["input_tv"], ref["input_tv"], strict=True)])),
        "feasibility": w.feasibility * t["feasibility"],
        "divergence": w.divergence_penalty * t["diverged"],
    }
    total = sum(v for v in parts.values() if math.isfinite(v))
    if not all(math.isfinite(v) for v in parts.values()):
        total += w.divergence_penalty
    return total, parts


@dataclass
class Space:
    """The tuned coordinates: (group, gain) pairs with log bounds and the default point."""

    controller: str
    names: list[tuple[str, str]]
    x0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    notes: list[str] = field(default_factory=list)


def make_space(controller: str, default: Any, disturbance_bound: dict[str, float]) -> Space:
    if controller not in TUNED:
        raise ConfigError("CONTROLLER", f"no tuning space for '{controller}'; tunable: "
                          f"{', '.join(TUNED)}")
    names, x0, lo, hi, notes = [], [], [], [], []
    for group, channels in GROUPS.items():
        block = getattr(default.gains, channels[0])
        for gain in TUNED[controller]:
            v = float(getattr(block, gain))
            lower, upper = v / SPAN, v * SPAN
            if controller in REACHING and gain == REACHING[controller][0]:
                d = max(disturbance_bound[c] for c in channels)
                kd = float(getattr(block, "K_D", 1.0))
                floor = REACHING[controller][1] * kd * d
                if floor > lower:
                    lower = floor
                    notes.append(f"{group}.{gain} >= {floor:.4g} (reaching condition, D = {d:g})")
            x = min(max(v, lower * 1.0001), upper)
            names.append((group, gain))
            x0.append(math.log(x))
            lo.append(math.log(lower))
            hi.append(math.log(upper))
    return Space(controller, names, np.array(x0), np.array(lo), np.array(hi), notes)


def gains_at(space: Space, default: Any, x: np.ndarray) -> Any:
    """The gains model at log-coordinates x (validated, so theory constraints are checked)."""
    data = default.model_dump()
    for (group, gain), val in zip(space.names, x, strict=True):
        for ch in GROUPS[group]:
            data["gains"][ch][gain] = float(math.exp(val))
    return type(default).model_validate(data)


@dataclass
class TuneResult:
    best_x: np.ndarray
    best_f: float
    history: list[dict[str, float]]
    evaluations: int


def cmaes(f_batch: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, lower: np.ndarray,
          upper: np.ndarray, budget: int, seed: int, sigma0: float = 0.5,
          popsize: int | None = None, progress: Callable[[int, int, str], None] | None = None,
          checkpoint: Path | None = None) -> TuneResult:
    """Minimise f over the box by CMA-ES with at most `budget` evaluations; each generation's
    population is evaluated in one call of f_batch((popsize, n) -> (popsize,)).

    With `checkpoint`, the optimiser's whole state (including the random generator cma draws
    from) is saved after every generation and picked up again if the file exists, so a resumed
    run gives the same gains as an uninterrupted one."""
    import os
    import pickle

    import cma

    if budget < 2:
        raise ConfigError("--budget", f"needs at least 2 evaluations, got {budget}")
    if checkpoint is not None and checkpoint.is_file():
        state = pickle.loads(checkpoint.read_bytes())
        es, history, best_x, best_f, evals = (state["es"], state["history"], state["best_x"],
                                              state["best_f"], state["evals"])
        np.random.set_state(state["rng"])
    else:
        opts = {"bounds": [list(lower), list(upper)], "seed": seed + 1, "maxfevals": budget,
                "verbose": -9, "tolfun": 1e-9, "tolx": 1e-8}
        if popsize is not None:
            opts["popsize"] = popsize
        es = cma.CMAEvolutionStrategy(list(x0), sigma0, opts)
        history = []
        best_x, best_f = np.array(x0, dtype=float), math.inf
        evals = 0
    while not es.stop() and evals < budget:
        pop = np.array(es.ask())
        if evals + len(pop) > budget:
            pop = pop[: budget - evals]
        fv = np.asarray(f_batch(pop), dtype=float)
        evals += len(pop)
        if len(pop) == es.popsize:
            es.tell(list(pop), list(fv))
        i = int(np.argmin(fv))
        if fv[i] < best_f:
            best_f, best_x = float(fv[i]), pop[i].copy()
        history.append({"generation": len(history) + 1, "evaluations": evals,
                        "best_so_far": best_f, "generation_best": float(fv[i]),
                        "generation_mean": float(np.mean(fv)), "sigma": float(es.sigma)})
        if checkpoint is not None:
            tmp = checkpoint.with_name(checkpoint.name + ".tmp")
            tmp.write_bytes(pickle.dumps({"es": es, "history": history, "best_x": best_x,
                                          "best_f": best_f, "evals": evals,
                                          "rng": np.random.get_state()}))
            os.replace(tmp, checkpoint)
        if progress is not None:
            progress(evals, budget, f"best {best_f:.4g}")
        if len(pop) < es.popsize:
            break
    return TuneResult(best_x, best_f, history, evals)
