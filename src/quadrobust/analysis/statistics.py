"""Summary statistics of Monte Carlo metrics (lower is better for every metric summarised)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from quadrobust.analysis.intervals import (
    CONFIDENCE,
    bootstrap_intervals,
    bootstrap_seed,
    wilson,
)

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
              metrics: tuple[str, ...] = KEY_METRICS, *, seed: int = 0,
              confidence: float = CONFIDENCE, progress: Any = None) -> list[dict]:
    """One row per controller x metric: the counts of runs (all, completed, diverged, failed:
    diverged, or whole-run 3-D position RMSE above `max_rmse_pos`), the statistics of the
    completed runs with a finite value (`excluded` counts the completed runs without one), the
    failure and divergence rates over all runs, and their intervals at `confidence`: Wilson for
    the rates, the percentile bootstrap for mean, p95 and CVaR10 (analysis/intervals.py),
    seeded from `seed` (the study seed), the controller and the metric."""
    out = []
    for ci, c in enumerate(controllers):
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if r["status"] == "ok"]
        diverged = len(mine) - len(ok)
        failed = diverged + sum(1 for r in ok if r["rmse_pos"] > max_rmse_pos)
        rates = {"failure_rate": (failed, *wilson(failed, len(mine), confidence)),
                 "divergence_rate": (diverged, *wilson(diverged, len(mine), confidence))}
        for mi, m in enumerate(metrics):
            if progress is not None:
                progress(ci * len(metrics) + mi, len(controllers) * len(metrics),
                         f"analysis: intervals of {c} {m}")
            values = np.array([r[m] for r in ok], dtype=float)
            finite = values[np.isfinite(values)]
            stats = describe(finite)
            ints = bootstrap_intervals(finite, bootstrap_seed(seed, c, m), confidence)
            row = {"controller": c, "metric": m, "runs": len(mine), "completed": len(ok),
                   "diverged": diverged, "failed": failed, "n": stats.pop("n"),
                   "excluded": int(values.size - finite.size)}
            for k, v in stats.items():
                row[k] = v
                if k in ints:
                    row[f"{k}_low"], row[f"{k}_high"] = ints[k]
            for k, (count, low, high) in rates.items():
                row[k] = count / len(mine) if mine else math.nan
                row[f"{k}_low"], row[f"{k}_high"] = low, high
            row["confidence"] = confidence
            out.append(row)
    return out
