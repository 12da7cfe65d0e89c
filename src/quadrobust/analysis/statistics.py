"""Summary statistics of Monte Carlo metrics (lower is better for every metric summarised)."""

from __future__ import annotations

import math

import numpy as np

KEY_METRICS = ("rmse_pos", "rmse_psi", "emax_x", "tv_u_m", "energy_u_phi", "umax_u_phi",
               "peak_omega", "infeasible_time", "max_tilt")


def cvar(values: np.ndarray, worst: float = 0.10) -> float:
    """Mean of the worst `worst` fraction (the largest values; at least one value)."""
    v = np.sort(np.asarray(values, dtype=float))
    if v.size == 0:
        return float("nan")
    k = max(1, int(math.ceil(worst * v.size)))
    return float(np.mean(v[-k:]))


def describe(values: np.ndarray) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"n": 0, "mean": math.nan, "std": math.nan, "median": math.nan, "p95": math.nan,
                "cvar10": math.nan}
    return {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1
            else 0.0, "median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
            "cvar10": cvar(v)}


def summarise(rows: list[dict], controllers: list[str], max_rmse_pos: float,
              metrics: tuple[str, ...] = KEY_METRICS) -> list[dict]:
    """One row per controller x metric over the runs that completed, with the failure rate:
    diverged, or whole-run 3-D position RMSE above `max_rmse_pos`, over all runs."""
    out = []
    for c in controllers:
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if r["status"] == "ok"]
        diverged = len(mine) - len(ok)
        failed = diverged + sum(1 for r in ok if r["rmse_pos"] > max_rmse_pos)
        for m in metrics:
            stats = describe(np.array([r[m] for r in ok]))
            out.append({"controller": c, "metric": m, **stats, "runs": len(mine),
                        "completed": len(ok), "diverged": diverged, "failed": failed,
                        "failure_rate": failed / len(mine) if mine else math.nan})
    return out
