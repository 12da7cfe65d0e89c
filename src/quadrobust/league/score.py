"""Scoring and ranking of a league table, and the ranking's sensitivity to the weights.

The aggregation (docs/league.md): for each entry s and metric m the controllers are ranked
1..n by value, lower better, ties sharing the mean of their ranks and a missing value (NaN: the
controller failed every run of the entry) ranked last. The entry score of controller c is the
weighted mean of its ranks, S[c, s] = sum_m w_m R[c, s, m] / sum_m w_m; the overall score is the
mean over entries, O[c] = mean_s S[c, s]; lower is better, and the overall rank orders O (ties
broken by name, so the table is deterministic). Ranks make the metrics commensurable without
choosing their units or scales; a league of one entry is that entry's ranking.

Sensitivity: O is linear in the weights, O(w) = M w / sum(w) with M[c, m] = mean_s R[c, s, m],
so the ranking under any weights is cheap. Two analyses: each metric left out in turn (its
weight set to 0), and `draws` weight vectors drawn uniformly on the simplex (Dirichlet(1)):
each controller's share of first places, mean rank and range, and the mean Kendall tau between
the drawn rankings and the stated one.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.stats import kendalltau, rankdata


def metric_ranks(values: np.ndarray) -> np.ndarray:
    """R[c, s, m] of V[c, s, m]: ranks over controllers, ties averaged, NaN last."""
    v = np.where(np.isnan(values), np.inf, values)
    return rankdata(v, axis=0, method="average")


def ordering(score: np.ndarray, names: list[str]) -> list[int]:
    """Controller indices best first: by score, then by name."""
    return sorted(range(len(names)), key=lambda i: (score[i], names[i]))


def positions(score: np.ndarray, names: list[str]) -> np.ndarray:
    """The overall place (1 = best) of each controller."""
    place = np.empty(len(names), dtype=int)
    for k, i in enumerate(ordering(score, names)):
        place[i] = k + 1
    return place


def aggregate(values: np.ndarray, weights: np.ndarray, names: list[str]) -> dict[str, Any]:
    """Ranks, entry scores, overall scores and places of a table V[c, s, m]. The weights are
    divided by their largest first (the scores do not change; the sums cannot overflow)."""
    w = np.asarray(weights, dtype=float)
    w = w / w.max()
    ranks = metric_ranks(values)
    entry_score = ranks @ w / w.sum()
    entry_place = np.stack([positions(entry_score[:, s], names)
                            for s in range(values.shape[1])], axis=1)
    overall = entry_score.mean(axis=1)
    return {"ranks": ranks, "entry_score": entry_score, "entry_place": entry_place,
            "overall": overall, "place": positions(overall, names)}


def sensitivity(values: np.ndarray, weights: np.ndarray, names: list[str], metrics: tuple[str, ...],
                draws: int, seed: int) -> dict[str, Any]:
    """The ranking without each metric, and under `draws` random weight vectors."""
    w = np.asarray(weights, dtype=float)
    w = w / w.max()
    base = aggregate(values, w, names)
    mean_ranks = metric_ranks(values).mean(axis=1)  # M[c, m]
    leave_out = {}
    for k, m in enumerate(metrics):
        w2 = w.copy()
        w2[k] = 0.0
        if w2.sum() <= 0.0:
            continue
        order = ordering(mean_ranks @ w2 / w2.sum(), names)
        leave_out[m] = [names[i] for i in order]
    out: dict[str, Any] = {"leave_one_out": leave_out, "draws": draws}
    if draws <= 0:
        return out
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x5E5,)))
    ws = rng.dirichlet(np.ones(len(metrics)), size=draws)
    scores = ws @ mean_ranks.T  # (draws, controllers); rows already sum to 1
    places = np.stack([positions(s, names) for s in scores])
    taus = [kendalltau(base["place"], p).statistic if len(names) > 1 else 1.0 for p in places]
    out.update({
        "first_share": {n: float(np.mean(places[:, i] == 1)) for i, n in enumerate(names)},
        "mean_place": {n: float(np.mean(places[:, i])) for i, n in enumerate(names)},
        "place_range": {n: [int(places[:, i].min()), int(places[:, i].max())]
                        for i, n in enumerate(names)},
        "same_ranking_share": float(np.mean(np.all(places == base["place"], axis=1))),
        "mean_kendall_tau": float(np.nanmean(taus)),
    })
    return out
