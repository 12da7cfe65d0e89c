"""Monte Carlo and sweep figures (Figure objects, no pyplot)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from quadrobust.plots.figures import _color, _label

DIST_METRICS = (("rmse_pos", "3-D RMSE [m]"), ("rmse_psi", "yaw RMSE [rad]"),
                ("tv_u_m", "TV u_m [N]"), ("peak_omega", "peak Omega [rad/s]"),
                ("infeasible_time", "infeasible time [s]"), ("max_tilt", "peak tilt [rad]"))


def distributions(rows: list[dict], controllers: list[str]) -> Figure:
    fig = Figure(figsize=(8, 4.6), layout="constrained")
    axes = fig.subplots(2, 3)
    for ax, (key, label) in zip(axes.flat, DIST_METRICS, strict=True):
        data = [[r[key] for r in rows if r["controller"] == c and r["status"] == "ok"]
                for c in controllers]
        parts = ax.boxplot(data, showfliers=True, patch_artist=True)
        for patch, c in zip(parts["boxes"], controllers, strict=True):
            patch.set_facecolor(_color(c, 0))
            patch.set_alpha(0.5)
        ax.set_xticks(range(1, len(controllers) + 1), [_label(c) for c in controllers])
        ax.set_title(label, fontsize=8)
        if all(len(d) and min(d) > 0 for d in data):
            ax.set_yscale("log")
    fig.suptitle("Distributions over the sampled plants (completed runs)", fontsize=9)
    return fig


def robustness_map(rows: list[dict], controllers: list[str], px: str, py: str,
                   metric: str = "rmse_pos") -> Figure:
    fig = Figure(figsize=(3.2 * len(controllers), 3.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(controllers), sharey=True))
    vals = np.array([r[metric] for r in rows if r["status"] == "ok"])
    vmin, vmax = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
    sc = None
    for ax, c in zip(axes, controllers, strict=True):
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if r["status"] == "ok"]
        bad = [r for r in mine if r["status"] != "ok"]
        sc = ax.scatter([r[px] for r in ok], [r[py] for r in ok], c=[r[metric] for r in ok],
                        s=8, vmin=vmin, vmax=vmax, cmap="viridis")
        if bad:
            ax.scatter([r[px] for r in bad], [r[py] for r in bad], marker="x", c="r", s=14,
                       label="diverged")
            ax.legend(fontsize=7)
        ax.set_title(_label(c), fontsize=8)
        ax.set_xlabel(px)
    axes[0].set_ylabel(py)
    if sc is not None:
        fig.colorbar(sc, ax=list(axes), label=metric)
    return fig


def worst_runs(traces: dict[str, tuple[np.ndarray, np.ndarray, int]]) -> Figure:
    """Position error norm of the worst run of each controller: name -> (t, |e|, run index)."""
    fig = Figure(figsize=(7, 2.8), layout="constrained")
    ax = fig.add_subplot()
    for i, (c, (t, e, run)) in enumerate(traces.items()):
        ax.plot(t, e, color=_color(c, i), label=f"{_label(c)} (run {run})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|e_pos| [m]")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title("Worst run of each controller (largest 3-D RMSE)", fontsize=8)
    return fig


def sweep_lines(rows: list[dict], controllers: list[str], px: str, metric: str) -> Figure:
    fig = Figure(figsize=(5, 3), layout="constrained")
    ax = fig.add_subplot()
    for i, c in enumerate(controllers):
        mine = sorted((r for r in rows if r["controller"] == c), key=lambda r: r[px])
        ax.plot([r[px] for r in mine], [r[metric] if r["status"] == "ok" else np.nan
                                         for r in mine], "o-", color=_color(c, i), ms=3,
                label=_label(c))
        bad = [r for r in mine if r["status"] != "ok"]
        if bad:
            ax.plot([r[px] for r in bad], [0] * len(bad), "x", color=_color(c, i))
    ax.set_xlabel(px)
    ax.set_ylabel(metric)
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.set_title("Sweep (x on the axis: diverged)", fontsize=8)
    return fig


def sweep_maps(rows: list[dict], controllers: list[str], px: str, py: str,
               metric: str) -> Figure:
    fig = Figure(figsize=(3.2 * len(controllers), 3.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(controllers), sharey=True))
    xs = sorted({r[px] for r in rows})
    ys = sorted({r[py] for r in rows})
    ok_vals = [r[metric] for r in rows if r["status"] == "ok"]
    vmin = min(ok_vals) if ok_vals else 0.0
    vmax = max(ok_vals) if ok_vals else 1.0
    im = None
    for ax, c in zip(axes, controllers, strict=True):
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            if r["controller"] == c and r["status"] == "ok":
                grid[ys.index(r[py]), xs.index(r[px])] = r[metric]
        im = ax.pcolormesh(xs, ys, grid, shading="nearest", vmin=vmin, vmax=vmax,
                           cmap="viridis")
        ax.set_title(f"{_label(c)} (blank: diverged)", fontsize=8)
        ax.set_xlabel(px)
    axes[0].set_ylabel(py)
    if im is not None:
        fig.colorbar(im, ax=list(axes), label=metric)
    return fig
