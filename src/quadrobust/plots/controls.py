"""Figures of what the controllers command: the four inputs over the whole run, a chattering
zoom where switching shows as a signal, and the rotor speeds against the vehicle's limits."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from quadrobust.analysis.signal_table import SIGNALS
from quadrobust.plots import style as st
from quadrobust.plots.data import FigureRun, as_runs
from quadrobust.plots.figures import _figure, legend_below, mark_onsets, suptitle

# (input, axis label); the units from analysis/signal_table.py
INPUTS = tuple((n, f"{n} [{SIGNALS[n][0]}]") for n in ("u_m", "u_phi", "u_theta", "u_psi"))
CHATTER_WINDOW = 0.2  # s: long enough for tens of switching periods at 1 kHz, short to see them


def zoom_window(runs: list[Any], length: float = CHATTER_WINDOW) -> tuple[float, float]:
    """`length` seconds from the first disturbance onset (or from 5 s, or mid-run if shorter)."""
    runs = as_runs(runs)
    t = runs[0].t
    onsets = runs[0].onsets
    t0 = onsets[0] if onsets else (min(5.0, float(t[-1]) / 2) if t.size else 0.0)
    return t0, t0 + length


def inputs(runs: list[Any], title: str) -> Figure:
    """The four inputs over the whole run (chapter Figs. 4 and 7); a switching input as its
    min-max envelope per bin under its bin mean, the smooth ones as lines on top."""
    runs = as_runs(runs)
    fig = _figure(4, 1, width=7.5, height=1.6)
    for ax, (name, ylabel) in zip(fig.axes, INPUTS, strict=True):
        for i, r in enumerate(runs):
            st.draw_signal(ax, r.t, r[name], r.controller, i, lw=1.0)
        ax.set_ylabel(ylabel)
        mark_onsets(ax, runs)
    fig.axes[-1].set_xlabel("t [s]")
    # named from all four inputs: a controller whose u_psi alone switches is shaded there too
    note = st.envelope_note([r.controller for r in runs],
                            [[r[name] for name, _ in INPUTS] for r in runs])
    legend_below(fig, fig.axes)
    suptitle(fig, f"{title}: control inputs{note} (chattering zoom: the chattering figure)")
    return fig


def chattering(runs: list[Any], title: str, window: tuple[float, float] | None = None) -> Figure:
    """The four inputs over a short window, every sample as the zero-order hold applies it:
    SMC's switching is a signal here, not a band."""
    runs = as_runs(runs)
    t0, t1 = window or zoom_window(runs)
    fig = _figure(4, 1, width=7.5, height=1.5)
    for ax, (name, ylabel) in zip(fig.axes, INPUTS, strict=True):
        for i, r in enumerate(runs):
            m = (r.t >= t0) & (r.t <= t1)
            kw = st.line_kwargs(r.controller, i, int(m.sum()), lw=0.9)
            ax.plot(r.t[m], r[name][m], drawstyle="steps-post", **kw)
        ax.set_ylabel(ylabel)
        ax.set_xlim(t0, t1)
        for t in runs[0].onsets:
            if t0 <= t <= t1:
                ax.axvline(t, **st.ONSET)
    fig.axes[-1].set_xlabel("t [s]")
    legend_below(fig, fig.axes)
    where = "after the disturbance onset at" if t0 in runs[0].onsets else "from"
    suptitle(fig, f"{title}: chattering zoom, {t1 - t0:g} s {where} t = {t0:g} s, every "
             "sample (zero-order hold)")
    return fig


def _infeasible(r: FigureRun, j: int) -> np.ndarray:
    """Samples where rotor j's commanded speed lies outside [omega_min, omega_max]."""
    w = r[f"w{j}_cmd"] if r.has(f"w{j}_cmd") else r[f"w{j}"]
    with np.errstate(invalid="ignore"):
        return (w > r.omega_max) | (w < r.omega_min)


def _shade(ax: Any, t: np.ndarray, mask: np.ndarray) -> None:
    """Shade the intervals of `mask` over the axis's height: one polygon, binned so that a
    command switching in and out every sample is still one band, not thousands of spans."""
    if not mask.any():
        return
    tm, _, hi, _ = st.bins(t, mask.astype(float))
    ax.fill_between(tm, 0, 1, where=hi > 0, step="mid", transform=ax.get_xaxis_transform(),
                    **st.INFEASIBLE)


def share_text(pct: float) -> str:
    """A share of the run in per cent: '0 %' only where it is none (a 0.4 % spike of
    infeasible commands was shown as '0 %'), '< 0.1 %' for a trace, else 2 digits."""
    if pct <= 0.0:
        return "0 %"
    if pct < 0.1:
        return "< 0.1 %"
    return f"{pct:.2g} %" if pct < 10 else f"{pct:.0f} %"


def rotors(runs: list[Any], title: str) -> Figure:
    """w1..w4 of each controller (applied, and commanded where they differ) with the vehicle's
    rotor limits as horizontal lines and the intervals of an infeasible command shaded."""
    runs = as_runs(runs)
    fig = _figure(4, len(runs), width=max(7.0, 2.6 * len(runs)), height=1.5, sharex=True)
    axes = np.array(fig.axes).reshape(4, len(runs))
    enforced = [r.limits_enabled for r in runs]
    lim_label = "rotor limits omega_min, omega_max" + (
        "" if all(enforced) else " (not enforced in these runs)" if not any(enforced)
        else " (not enforced in some runs)")
    for col, r in enumerate(runs):
        any_bad = np.zeros(r.t.shape, dtype=bool)
        for j in range(1, 5):
            ax = axes[j - 1, col]
            bad = _infeasible(r, j)
            any_bad |= bad
            _shade(ax, r.t, bad)
            if r.has(f"w{j}_cmd") and not np.allclose(r[f"w{j}_cmd"], r[f"w{j}"],
                                                      rtol=1e-9, atol=1e-9, equal_nan=True):
                st.draw_signal(ax, r.t, r[f"w{j}_cmd"], r.controller, col, lw=0.6,
                               overrides={"color": "0.25", "ls": "-", "marker": "",
                                          "label": "commanded w*_cmd", "zorder": 2.5})
            st.draw_signal(ax, r.t, r[f"w{j}"], r.controller, col, lw=1.0,
                           overrides={"label": f"{st.label(r.controller)} applied"})
            for k, level in enumerate((r.omega_min, r.omega_max)):
                ax.axhline(level, **st.LIMIT, label=lim_label if k == 0 else "_nolegend_")
            if col == 0:
                ax.set_ylabel(f"w{j} [rad/s]")
        share = 100.0 * any_bad.mean() if any_bad.size else 0.0
        axes[0, col].set_title(f"{st.label(r.controller)}: infeasible {share_text(share)} of "
                               "the run", fontsize=7)
        axes[-1, col].set_xlabel("t [s]")
    extra = [Patch(label="command outside the limits", **{k: v for k, v in st.INFEASIBLE.items()
                                                          if k != "zorder"})]
    legend_below(fig, list(axes.flat), extra)
    suptitle(fig, f"{title}: rotor speeds against the vehicle's limits (omega_min "
             f"{runs[0].omega_min:g}, omega_max {runs[0].omega_max:.4g} rad/s)")
    return fig
