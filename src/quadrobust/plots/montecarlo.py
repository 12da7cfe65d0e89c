"""Monte Carlo and sweep figures (Figure objects, no pyplot)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from quadrobust.analysis.metric_table import METRICS
from quadrobust.plots.style import color as _color
from quadrobust.plots.style import label as _label
from quadrobust.plots.style import line_kwargs

DIVERGED_NOTE = " (blank: diverged)"

# (metric, panel title); the units from analysis/metric_table.py
DIST_METRICS = tuple((key, f"{title} [{METRICS[key].unit}]") for key, title in (
    ("rmse_pos", "3-D RMSE"), ("rmse_psi", "yaw RMSE"), ("tv_u_m", "TV u_m"),
    ("peak_omega", "peak Omega"), ("infeasible_time", "infeasible time"),
    ("max_tilt", "peak tilt")))


def distributions(rows: list[dict], controllers: list[str]) -> Figure:
    fig = Figure(figsize=(8, 4.6), layout="constrained")
    axes = fig.subplots(2, 3)
    for ax, (key, label) in zip(axes.flat, DIST_METRICS, strict=True):
        data = [[r[key] for r in rows if r["controller"] == c and r["status"] == "ok"]
                for c in controllers]
        parts = ax.boxplot(data, showfliers=True, patch_artist=True)
        for patch, c in zip(parts["boxes"], controllers, strict=True):
            patch.set_facecolor(_color(c, controllers.index(c)))
            patch.set_alpha(0.5)
        ax.set_xticks(range(1, len(controllers) + 1), [_label(c) for c in controllers])
        ax.set_title(label, fontsize=8)
        if all(len(d) and min(d) > 0 for d in data):
            ax.set_yscale("log")
    fig.suptitle("Distributions over the sampled plants (completed runs)", fontsize=9)
    return fig


def robustness_map(rows: list[dict], controllers: list[str], px: str, py: str,
                   metric: str = "rmse_pos") -> Figure:
    """The metric of every sampled plant over two sampled parameters, one colour scale (and
    colorbar) per controller: a shared one is set by the worst controller and flattens the
    others."""
    fig = Figure(figsize=(3.4 * len(controllers), 3.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(controllers), sharey=True))
    for ax, c in zip(axes, controllers, strict=True):
        mine = [r for r in rows if r["controller"] == c]
        ok = [r for r in mine if r["status"] == "ok"]
        bad = [r for r in mine if r["status"] != "ok"]
        sc = ax.scatter([r[px] for r in ok], [r[py] for r in ok], c=[r[metric] for r in ok],
                        s=8, cmap="viridis")
        if bad:
            ax.scatter([r[px] for r in bad], [r[py] for r in bad], marker="x", c="r", s=14,
                       label="diverged")
            ax.legend(fontsize=7)
        ax.set_title(_label(c), fontsize=8)
        ax.set_xlabel(px)
        if ok:
            fig.colorbar(sc, ax=ax, label=f"{metric} ({_label(c)})")
    axes[0].set_ylabel(py)
    return fig


def worst_runs(traces: dict[str, tuple[np.ndarray, np.ndarray, int]]) -> Figure:
    """Position error norm of the worst run of each controller: name -> (t, |e|, run index)."""
    fig = Figure(figsize=(7, 2.8), layout="constrained")
    ax = fig.add_subplot()
    for i, (c, (t, e, run)) in enumerate(traces.items()):
        kw = {**line_kwargs(c, i, len(t)), "label": f"{_label(c)} (run {run})"}
        ax.plot(t, e, **kw)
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
        kw = {**line_kwargs(c, i, len(mine)), "markevery": 1}
        ax.plot([r[px] for r in mine], [r[metric] if r["status"] == "ok" else np.nan
                                         for r in mine], **kw)
        bad = [r for r in mine if r["status"] != "ok"]
        if bad:  # at the foot of the (log) axis, where no value can be
            ax.plot([r[px] for r in bad], [0.03 + 0.04 * i] * len(bad), "x", color=_color(c, i),
                    transform=ax.get_xaxis_transform(), clip_on=False)
    ax.set_xlabel(px)
    ax.set_ylabel(metric)
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    diverged = any(r["status"] != "ok" for r in rows)
    ax.set_title("Sweep" + (" (x at the foot of the axis: diverged)" if diverged else ""),
                 fontsize=8)
    return fig


def sweep_maps(rows: list[dict], controllers: list[str], px: str, py: str,
               metric: str) -> Figure:
    """The metric over a two-parameter grid, one colour scale and colorbar per controller;
    a controller's title says "(blank: diverged)" only where one of its cells diverged."""
    fig = Figure(figsize=(3.6 * len(controllers), 3.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(controllers), sharey=True))
    xs = sorted({r[px] for r in rows})
    ys = sorted({r[py] for r in rows})
    for ax, c in zip(axes, controllers, strict=True):
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            if r["controller"] == c and r["status"] == "ok":
                grid[ys.index(r[py]), xs.index(r[px])] = r[metric]
        finite = grid[np.isfinite(grid)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        im = ax.pcolormesh(xs, ys, grid, shading="nearest", vmin=lo, vmax=hi if hi > lo
                           else lo + 1.0, cmap="viridis")
        note = DIVERGED_NOTE if np.isnan(grid).any() else ""
        ax.set_title(f"{_label(c)}{note}", fontsize=8)
        ax.set_xlabel(px)
        fig.colorbar(im, ax=ax, label=f"{metric} ({_label(c)})")
    axes[0].set_ylabel(py)
    return fig
