"""Publication figures as matplotlib Figure objects (no pyplot, no global state, no display).

Each function takes the runs of one scenario (FigureRun, plots/data.py, or RunRecord) and
returns a Figure: the controllers overlaid in the style table of plots/style.py, the reference
on top in black dash-dot, disturbance onsets dotted and in the legend. The inputs, chattering
and rotor figures are in plots/controls.py, the sliding variables and metric bars in
plots/diagnostics.py, the writer (serial or in worker processes) in plots/writer.py.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from quadrobust.analysis.signal_table import SIGNALS
from quadrobust.plots import style as st
from quadrobust.plots.data import FigureRun, as_runs
from quadrobust.plots.saving import save  # noqa: F401  (the save every report module uses)

STYLE = st.RC
TITLE_WIDTH = 95  # characters of a suptitle line at 8 pt on a 7-inch figure


def wrap(a: np.ndarray) -> np.ndarray:
    """An angle wrapped to (-pi, pi], as analysis/metrics.py wraps e_psi (spec §7); here so
    that a figure worker does not import scipy.signal with the metrics."""
    return a - 2 * np.pi * np.ceil((a - np.pi) / (2 * np.pi))


def _color(name: str, i: int) -> str:
    return st.color(name, i)


def _label(name: str) -> str:
    return st.label(name)


def _decimate(n: int) -> slice:
    return st.stride(n)


def _figure(rows: int, cols: int, width: float = 7.0, height: float = 1.7,
            sharex: bool | str = True) -> Figure:
    import matplotlib as mpl

    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(width, height * rows), layout="constrained")
        fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig


def suptitle(fig: Figure, text: str) -> None:
    """A title wrapped to the figure's width (a long one was clipped at both edges)."""
    fig.suptitle(textwrap.fill(text, TITLE_WIDTH), fontsize=8)


def mark_onsets(ax: Any, runs: list[FigureRun]) -> None:
    for k, t in enumerate(runs[0].onsets):
        ax.axvline(t, **{**st.ONSET, "label": st.ONSET["label"] if k == 0 else "_nolegend_"})


def legend_below(fig: Figure, axes: list[Any], extra: list[Any] = ()) -> None:
    """One legend for the figure, under the axes: every labelled artist once."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    for h in extra:
        if h.get_label() not in labels:
            handles.append(h)
            labels.append(h.get_label())
    if st.ONSET["label"] in labels:  # after the controllers, not between them
        k = labels.index(st.ONSET["label"])
        handles.append(handles.pop(k))
        labels.append(labels.pop(k))
    if handles:
        cols = legend_columns(labels, fig.get_figwidth())
        fig.legend(handles, labels, loc="outside lower center", ncols=cols, fontsize=7,
                   frameon=False)


def legend_columns(labels: list[str], width_in: float) -> int:
    """The most columns whose labels fit across the figure: matplotlib fills the columns
    top-down, so a column is as wide as its longest label (7 pt text of ~0.62 em a
    character: ~115 characters on a 7-inch figure, 8 more per entry for the sample and gap)."""
    room = width_in * 72 / (7 * 0.62)
    for cols in range(len(labels), 1, -1):
        # matplotlib's split: the first n % cols columns hold one entry more
        big, extra = divmod(len(labels), cols)
        sizes = [big + 1 if k < extra else big for k in range(cols)]
        starts = np.cumsum([0, *sizes])
        widths = [max(len(lab) for lab in labels[a:b]) + 8
                  for a, b in zip(starts[:-1], starts[1:], strict=True) if b > a]
        if sum(widths) <= room:
            return cols
    return 1


def draw_reference(ax: Any, t: np.ndarray, y: np.ndarray) -> None:
    sl = st.stride(t.size)
    ax.plot(t[sl], y[sl], **st.REFERENCE)


# (signal, reference, axis label); the units from analysis/signal_table.py
STATE_PANELS = [(q, f"{q}_ref", f"{q} [{SIGNALS[q][0]}]")
                for q in ("x", "phi", "y", "theta", "z", "psi")]


def states(runs: list[Any], title: str) -> Figure:
    """Positions and attitude angles against their references (chapter Figs. 3 and 6); beside
    phi and theta the outer loop's commands phi_d, theta_d of each controller."""
    runs = as_runs(runs)
    fig = _figure(3, 2, height=1.8)
    axes = fig.axes
    cmd_proxy = Line2D([], [], color="0.3", lw=0.9, ls=":",
                       label="commands phi_d, theta_d (dotted, controller's colour)")
    for ax, (q, ref, ylabel) in zip(axes, STATE_PANELS, strict=True):
        for i, r in enumerate(runs):
            st.draw_signal(ax, r.t, r[q], r.controller, i)
            if q in ("phi", "theta") and r.has(ref) and np.any(np.isfinite(r[ref])):
                st.draw_signal(ax, r.t, r[ref], r.controller, i, lw=0.9, with_label=False,
                               overrides={"ls": ":", "marker": "", "zorder": 1.5},
                               envelope=False)
        if q not in ("phi", "theta"):
            draw_reference(ax, runs[0].t, runs[0][ref])
        ax.set_ylabel(ylabel)
        mark_onsets(ax, runs)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    legend_below(fig, axes, [cmd_proxy])
    note = st.envelope_note([r.controller for r in runs],
                            [[r[q] for q, _, _ in STATE_PANELS] for r in runs])
    suptitle(fig, f"{title}: time responses{note}")
    return fig


def trajectory_3d(runs: list[Any], title: str) -> Figure:
    """3-D trajectory against the reference (chapter Figs. 5 and 8)."""
    import matplotlib as mpl

    runs = as_runs(runs)
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(5.5, 4.8), layout="constrained")
        ax = fig.add_subplot(projection="3d")
    for i, r in enumerate(runs):
        sl = st.stride(r.t.size)
        kw = st.line_kwargs(r.controller, i, r.t[sl].size, lw=1.0)
        ax.plot(r["x"][sl], r["y"][sl], r["z"][sl], **kw)
    r0 = runs[0]
    sl = st.stride(r0.t.size)
    ax.plot(r0["x_ref"][sl], r0["y_ref"][sl], r0["z_ref"][sl], **st.REFERENCE)
    ax.computed_zorder = False  # draw in zorder: the reference on top
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(textwrap.fill(f"{title}: 3-D trajectory", 70), fontsize=8)
    return fig


ERROR_PANELS = [(q, f"{symbol} [{SIGNALS[q][0]}]") for q, symbol in (
    ("x", "e_x"), ("phi", "phi - phi_d"), ("y", "e_y"), ("theta", "theta - theta_d"),
    ("z", "e_z"), ("psi", "e_psi"))]


def tracking_errors(runs: list[Any], title: str) -> Figure:
    runs = as_runs(runs)
    fig = _figure(3, 2, height=1.8)
    axes = fig.axes
    errors: list[list[np.ndarray]] = [[] for _ in runs]
    for ax, (q, ylabel) in zip(axes, ERROR_PANELS, strict=True):
        for i, r in enumerate(runs):
            if q == "psi":
                e = wrap(r["psi"] - r["psi_ref"])  # e_psi wrapped (spec §7)
            else:
                e = r[q] - r[f"{q}_ref"]
            errors[i].append(e)
            st.draw_signal(ax, r.t, e, r.controller, i)
        ax.axhline(0.0, color="0.6", lw=0.5, zorder=0.4)
        ax.set_ylabel(ylabel)
        mark_onsets(ax, runs)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    legend_below(fig, axes)
    note = st.envelope_note([r.controller for r in runs], errors)
    suptitle(fig, f"{title}: tracking errors e = actual - reference (phi, theta against the "
             f"outer loop's commands){note}")
    return fig


def scenario_figures(runs: list[Any], rows: list[dict], folder: Path, title: str,
                     **kwargs: Any) -> list[Path]:
    """Every figure of one scenario's runs (plots/writer.py)."""
    from quadrobust.plots.writer import scenario_figures as write

    return write(runs, rows, folder, title, **kwargs)
