"""The controllers' own diagnostics (sliding variables, one axis per quantity with its unit) and
the bar chart of the key metrics (linear axes with the values written on the bars)."""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quadrobust.analysis.metric_table import METRICS
from quadrobust.analysis.signal_table import SLIDING_UNITS
from quadrobust.plots import style as st
from quadrobust.plots.data import STATE, as_runs
from quadrobust.plots.figures import _figure, legend_below, mark_onsets, suptitle

# controller -> (symbol, definition) of what it logs as s_* (plain text:
# mathtext costs a parse per label and per renderer)
# (docs/controllers.md; control/smc.py, pidsmc.py, bsc.py)
# the error signs differ (docs/model.md §0): BsC keeps the chapter's e = r - q, SMC and PIDSMC
# e = q - r, so the same offset shows with opposite signs in their columns
SLIDING = {
    "smc": ("s", "s = de + lambda e, e = q - r (Eq. 26)"),
    "stsmc": ("s", "s = de + lambda e, e = q - r (Eq. 26)"),
    "pidsmc": ("\u03c3", "sigma = K_P e + K_I int e + K_D de, e = q - r (Eq. 40), K_D "
                        "dimensionless"),
    "bsc": ("e1", "e1 = de + c1 e, e = r - q (Eq. 4)"),
}
# each is a rate of the channel's error: m/s for positions, rad/s for angles
# (analysis/signal_table.py SLIDING_UNITS)
GREEK = {"x": "x", "y": "y", "z": "z", "phi": "\u03c6", "theta": "\u03b8", "psi": "\u03c8"}
RATE_UNIT = SLIDING_UNITS


def sliding_variables(runs: list[Any], title: str) -> Figure:
    """SMC's s, PIDSMC's sigma and BsC's e1 per channel: one column per controller (they are
    different quantities), one row per channel, the unit on every axis."""
    runs = [r for r in as_runs(runs) if r.controller in SLIDING and r.has("s_x")]
    cols = max(1, len(runs))
    fig = _figure(6, cols, width=max(6.0, 2.9 * cols), height=1.2, sharex=True)
    axes = np.array(fig.axes).reshape(6, cols)
    if not runs:
        for ax in axes.flat:
            ax.set_ylabel("no sliding variable [-]")
        suptitle(fig, f"{title}: no controller here logs a sliding variable")
        return fig
    for col, r in enumerate(runs):
        sym, definition = SLIDING[r.controller]
        for row, ch in enumerate(STATE):
            ax = axes[row, col]
            st.draw_signal(ax, r.t, r[f"s_{ch}"], r.controller, col, lw=0.9)
            ax.axhline(0.0, color="0.6", lw=0.5, zorder=0.4)
            ax.set_ylabel(f"{sym}_{GREEK[ch]} [{RATE_UNIT[ch]}]")
            mark_onsets(ax, runs)
        axes[0, col].set_title(textwrap.fill(f"{st.label(r.controller)}: {definition}", 44),
                               fontsize=6.5)
        axes[-1, col].set_xlabel("t [s]")
    legend_below(fig, list(axes.flat))
    suptitle(fig, f"{title}: sliding variables, one axis per controller and channel")
    return fig


# (metric, panel title); the units from analysis/metric_table.py
BAR_METRICS = tuple((key, f"{title} [{METRICS[key].unit}]") for key, title in (
    ("rmse_pos", "3-D RMSE"), ("rmse_psi", "yaw RMSE"), ("tv_u_m", "TV u_m"),
    ("ci_u_phi", "CI u_phi"), ("energy_u_phi", "energy u_phi"), ("peak_omega", "peak Omega")))


def _value(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and np.isfinite(v) else float("nan")


def metrics_bars(rows: list[dict], title: str) -> Figure:
    """The key metrics over the whole run on linear axes from zero, the value on each bar, so
    that 716 and 729 look as close as they are."""
    fig = _figure(2, 3, width=8.0, height=2.3, sharex=False)
    ctrls = [r["controller"] for r in rows]
    for ax, (key, ylabel) in zip(fig.axes, BAR_METRICS, strict=True):
        vals = [_value(r.get(key)) for r in rows]
        shown = [v if np.isfinite(v) else 0.0 for v in vals]
        for i, (c, v) in enumerate(zip(ctrls, shown, strict=True)):
            s = st.style(c, i)
            ax.bar(i, v, color=s.color, edgecolor="black", lw=0.6,
                   hatch=s.hatch, zorder=2)
        top = max((abs(v) for v in shown), default=0.0) or 1.0
        for i, v in enumerate(vals):  # the value, or n/a for a run without one
            text = f"{v:.4g}" if np.isfinite(v) else "n/a"
            ax.text(i, (v if np.isfinite(v) else 0.0) + 0.02 * top, text, ha="center",
                    va="bottom", fontsize=6.5)
        ax.set_ylim(min(0.0, min(shown, default=0.0)), 1.15 * top)
        ax.set_xticks(range(len(rows)), [st.label(c) for c in ctrls], fontsize=7)
        ax.set_title(ylabel, fontsize=7)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
    suptitle(fig, f"{title}: key metrics (whole run, linear axes from zero)")
    return fig

