"""Monte Carlo and sweep figures (Figure objects, no pyplot)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quadrobust.analysis.metric_table import METRICS
from quadrobust.plots.style import RC, line_kwargs, style
from quadrobust.plots.style import color as _color
from quadrobust.plots.style import label as _label

DIVERGED_NOTE = " (blank: diverged)"


def metric_label(name: str) -> str:
    """'3-D RMSE [m]' for 'rmse_pos': the metric table's label and unit (a bare key on an axis
    or a colorbar had no unit)."""
    m = METRICS.get(name)
    return f"{m.label} [{m.unit}]" if m else name


def axis_label(name: str) -> str:
    """A sampled or swept quantity with its unit: a vehicle parameter's, an initial state's,
    '-' for the disturbance scale, s for the motor time constant; a gain keeps its bare name
    (its unit depends on the controller)."""
    from quadrobust.analysis.signal_table import SIGNALS
    from quadrobust.model.vehicle import UNITS

    if name in UNITS:
        return f"{name} [{UNITS[name]}]"
    if name == "disturbance_scale":
        return f"{name} [-]"
    if name == "motor_time_constant":
        return f"{name} [s]"
    if name.startswith("x0_"):
        state = name[3:]
        base = SIGNALS.get(state.removeprefix("d"))
        if base is not None:
            return f"{name} [{base[0]}/s]" if state.startswith("d") else f"{name} [{base[0]}]"
    return name


def _styled(fn: Callable[..., Figure]) -> Callable[..., Figure]:
    """Builds the figure inside the style table's rc settings (its colorbars and tick labels
    too: a colorbar made outside them had 10-pt text beside 8-pt axes)."""
    @functools.wraps(fn)
    def inner(*args: Any, **kwargs: Any) -> Figure:
        import matplotlib as mpl

        with mpl.rc_context(RC):
            return fn(*args, **kwargs)
    return inner


def _figure(width: float, height: float) -> Figure:
    return Figure(figsize=(width, height), layout="constrained")


def _plain_log(ax: Any) -> None:
    """Log-axis ticks as plain numbers (0.5, 2e+03), not 5 x 10^-1; the minor ticks labelled
    only where the axis spans less than a decade (else their labels ran into each other)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    f = FuncFormatter(lambda v, _: f"{v:.3g}")
    ax.yaxis.set_major_formatter(f)
    lo, hi = ax.get_ylim()
    ax.yaxis.set_minor_formatter(f if lo > 0 and hi / lo < 10 else NullFormatter())

# (metric, panel title); the units from analysis/metric_table.py
DIST_METRICS = tuple((key, f"{title} [{METRICS[key].unit}]") for key, title in (
    ("rmse_pos", "3-D RMSE"), ("rmse_psi", "yaw RMSE"), ("tv_u_m", "TV u_m"),
    ("peak_omega", "peak Omega"), ("infeasible_time", "infeasible time"),
    ("max_tilt", "peak tilt")))


@_styled
def distributions(rows: list[dict], controllers: list[str]) -> Figure:
    """One box per controller and metric over the completed runs: the controller's colour and
    hatch, the median black (an orange median sat unseen on SMC's orange box), a log axis
    where every value is positive."""
    fig = _figure(8, 4.6)
    axes = fig.subplots(2, 3)
    for ax, (key, label) in zip(axes.flat, DIST_METRICS, strict=True):
        data = [[r[key] for r in rows if r["controller"] == c and r["status"] == "ok"
                 and r.get(key) is not None and np.isfinite(r[key])] for c in controllers]
        parts = ax.boxplot(data, showfliers=True, patch_artist=True,
                           medianprops={"color": "black", "lw": 1.2},
                           flierprops={"marker": ".", "ms": 4})
        for i, (patch, c) in enumerate(zip(parts["boxes"], controllers, strict=True)):
            s = style(c, i)
            patch.set_facecolor(s.color)
            patch.set_alpha(0.6)
            patch.set_hatch(s.hatch)
        ax.set_xticks(range(1, len(controllers) + 1), [_label(c) for c in controllers])
        ax.set_title(label, fontsize=8)
        if all(len(d) and min(d) > 0 for d in data):
            ax.set_yscale("log")
            _plain_log(ax)
    fig.suptitle("Distributions over the sampled plants (completed runs; box: quartiles, "
                 "black line: median, whiskers: 1.5 IQR)", fontsize=8)
    return fig


@_styled
def robustness_map(rows: list[dict], controllers: list[str], px: str, py: str,
                   metric: str = "rmse_pos") -> Figure:
    """The metric of every sampled plant over two sampled parameters, one colour scale (and
    colorbar) per controller: a shared one is set by the worst controller and flattens the
    others."""
    fig = _figure(3.4 * len(controllers), 3.0)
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
        ax.set_xlabel(axis_label(px))
        if ok:
            fig.colorbar(sc, ax=ax, label=f"{metric_label(metric)}, {_label(c)}")
    axes[0].set_ylabel(axis_label(py))
    fig.suptitle(f"{metric_label(metric)} of every sampled plant, one colour scale per "
                 "controller", fontsize=8)
    return fig


@_styled
def worst_runs(traces: dict[str, tuple[np.ndarray, np.ndarray, int]]) -> Figure:
    """Position error norm of the worst run of each controller: name -> (t, |e|, run index)."""
    fig = _figure(7, 2.8)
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


_FOOT, _FOOT_STEP = 0.03, 0.04  # the diverged marks' heights, as fractions of the axis


def _clear_the_foot(ax: Any, values: list[float], n_controllers: int) -> None:
    """Lower a log axis's bottom so that no value lies in the strip of the diverged marks
    (below _FOOT + _FOOT_STEP n + a margin): a mark there read as a value of another line."""
    finite = [v for v in values if np.isfinite(v) and v > 0.0]
    if not finite:
        return
    lo, hi = ax.get_ylim()
    strip = _FOOT + _FOOT_STEP * n_controllers + 0.02
    low = math.log(min(finite))
    if (low - math.log(lo)) / (math.log(hi) - math.log(lo)) < strip:
        ax.set_ylim(math.exp((low - strip * math.log(hi)) / (1.0 - strip)), hi)


@_styled
def sweep_lines(rows: list[dict], controllers: list[str], px: str, metric: str) -> Figure:
    fig = _figure(5, 3)
    ax = fig.add_subplot()
    for i, c in enumerate(controllers):
        mine = sorted((r for r in rows if r["controller"] == c), key=lambda r: r[px])
        kw = {**line_kwargs(c, i, len(mine)), "markevery": 1}
        ax.plot([r[px] for r in mine], [r[metric] if r["status"] == "ok" else np.nan
                                         for r in mine], **kw)
        bad = [r for r in mine if r["status"] != "ok"]
        if bad:  # at the foot of the (log) axis, each controller at its own height
            ax.plot([r[px] for r in bad], [_FOOT + _FOOT_STEP * i] * len(bad), "x",
                    color=_color(c, i), transform=ax.get_xaxis_transform(), clip_on=False)
    ax.set_xlabel(axis_label(px))
    ax.set_ylabel(metric_label(metric))
    ax.set_yscale("log")
    if any(r["status"] != "ok" for r in rows):
        _clear_the_foot(ax, [r[metric] for r in rows if r["status"] == "ok"], len(controllers))
    _plain_log(ax)
    ax.legend(fontsize=7)
    diverged = any(r["status"] != "ok" for r in rows)
    ax.set_title(f"Sweep of {px}: {metric_label(metric)}"
                 + (" (x at the foot of the axis: diverged)" if diverged else ""), fontsize=8)
    return fig


@_styled
def sweep_maps(rows: list[dict], controllers: list[str], px: str, py: str,
               metric: str) -> Figure:
    """The metric over a two-parameter grid, one colour scale and colorbar per controller;
    a controller's title says "(blank: diverged)" only where one of its cells diverged."""
    import matplotlib as mpl

    fig = _figure(3.6 * len(controllers), 3.0)
    with mpl.rc_context({**RC, "axes.grid": False}):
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
        ax.set_xlabel(axis_label(px))
        fig.colorbar(im, ax=ax, label=f"{metric_label(metric)}, {_label(c)}")
    axes[0].set_ylabel(axis_label(py))
    fig.suptitle(f"Sweep: {metric_label(metric)} over {px} x {py}, one colour scale per "
                 "controller", fontsize=8)
    return fig
