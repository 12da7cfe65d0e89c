"""Publication figures as matplotlib Figure objects (no pyplot, no global state, no display).

Each function takes the runs of one scenario (list of RunRecord) and returns a Figure: the
controllers overlaid, the reference dashed, disturbance onsets marked on the time axes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from quadrobust.analysis.metrics import errors
from quadrobust.analysis.runs import RunRecord
from quadrobust.io.names import safe_name

COLORS = {"bsc": "#1f77b4", "smc": "#d62728", "pidsmc": "#2ca02c", "pid": "#ff7f0e",
          "se3": "#9467bd", "stsmc": "#8c564b", "adrc": "#e377c2", "lqr": "#7f7f7f"}
ZORDER = {"smc": 1}  # the chattering input underneath, so the smooth ones stay visible
LABELS = {"bsc": "BsC", "smc": "SMC", "pidsmc": "PIDSMC", "pid": "PID (PX4)", "se3": "SE(3)",
          "stsmc": "STSMC", "adrc": "ADRC", "lqr": "LQR"}
MAX_POINTS = 6000
STYLE = {"font.size": 8, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.0}


def _color(name: str, i: int) -> str:
    return COLORS.get(name, f"C{i + 3}")


def _label(name: str) -> str:
    return LABELS.get(name, name)


def _decimate(n: int) -> slice:
    return slice(None, None, max(1, n // MAX_POINTS))


def _mark_events(ax, runs: list[RunRecord]) -> None:
    for ev in runs[0].events:
        if ev.kind == "disturbance":
            ax.axvline(ev.time, color="0.5", lw=0.6, ls=":", zorder=0)


def _figure(rows: int, cols: int, width: float = 7.0, height: float = 1.7,
            sharex: bool | str = True) -> Figure:
    import matplotlib as mpl

    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(width, height * rows), layout="constrained")
        fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig


def states(runs: list[RunRecord], title: str) -> Figure:
    """Positions and attitude angles against their references (chapter Figs. 3 and 6)."""
    fig = _figure(3, 2)
    axes = fig.axes
    names = [("x", "x_ref", "x [m]"), ("phi", "phi_ref", "phi [rad]"),
             ("y", "y_ref", "y [m]"), ("theta", "theta_ref", "theta [rad]"),
             ("z", "z_ref", "z [m]"), ("psi", "psi_ref", "psi [rad]")]
    for ax, (q, ref, label) in zip(axes, names, strict=True):
        for i, r in enumerate(runs):
            sl = _decimate(r.result.t.size)
            ax.plot(r.result.t[sl], r.result[q][sl], color=_color(r.controller, i),
                    label=_label(r.controller))
            if q in ("x", "y", "z", "psi") and i == 0:
                ax.plot(r.result.t[sl], r.result[ref][sl], "k--", lw=0.8, label="reference")
        ax.set_ylabel(label)
        _mark_events(ax, runs)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    axes[0].legend(loc="best", fontsize=7)
    fig.suptitle(f"{title}: time responses (phi, theta against their raw commands are in the "
                 "error figure)", fontsize=8)
    return fig


def inputs(runs: list[RunRecord], title: str, zoom: tuple[float, float]) -> Figure:
    """The four inputs (chapter Figs. 4 and 7), each with a zoom panel where chattering shows."""
    fig = _figure(4, 2, width=8.0, sharex="col")
    axes = fig.axes
    for row, (name, unit) in enumerate((("u_m", "N"), ("u_phi", "N m"), ("u_theta", "N m"),
                                        ("u_psi", "N m"))):
        full, zoomed = axes[2 * row], axes[2 * row + 1]
        for i, r in enumerate(runs):
            t, u = r.result.t, r.result[name]
            sl = _decimate(t.size)
            z = ZORDER.get(r.controller, 3)
            full.plot(t[sl], u[sl], color=_color(r.controller, i), label=_label(r.controller),
                      lw=0.7, zorder=z)
            m = (t >= zoom[0]) & (t <= zoom[1])
            zoomed.plot(t[m], u[m], color=_color(r.controller, i), lw=0.7, zorder=z)
        full.set_ylabel(f"{name} [{unit}]")
        zoomed.set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s (every sample)", fontsize=7)
        _mark_events(full, runs)
    axes[0].legend(loc="best", fontsize=7)
    axes[-2].set_xlabel("t [s]")
    axes[-1].set_xlabel("t [s]")
    axes[1].set_xlim(*zoom)
    fig.suptitle(f"{title}: control inputs", fontsize=8)
    return fig


def trajectory_3d(runs: list[RunRecord], title: str) -> Figure:
    """3-D trajectory against the reference (chapter Figs. 5 and 8)."""
    fig = Figure(figsize=(5.5, 4.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    r0 = runs[0].result
    sl = _decimate(r0.t.size)
    ax.plot(r0["x_ref"][sl], r0["y_ref"][sl], r0["z_ref"][sl], "k--", lw=0.8, label="reference")
    for i, r in enumerate(runs):
        res = r.result
        sl = _decimate(res.t.size)
        ax.plot(res["x"][sl], res["y"][sl], res["z"][sl], color=_color(r.controller, i),
                lw=0.9, label=_label(r.controller))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=7)
    ax.set_title(f"{title}: 3-D trajectory", fontsize=8)
    return fig


def tracking_errors(runs: list[RunRecord], title: str) -> Figure:
    fig = _figure(3, 2)
    axes = fig.axes
    labels = [("x", "e_x [m]"), ("phi", "phi - phi_d [rad]"), ("y", "e_y [m]"),
              ("theta", "theta - theta_d [rad]"), ("z", "e_z [m]"), ("psi", "e_psi [rad]")]
    for ax, (q, label) in zip(axes, labels, strict=True):
        for i, r in enumerate(runs):
            res = r.result
            sl = _decimate(res.t.size)
            if q in ("phi", "theta"):
                e = res[q] - res[f"{q}_ref"]
            else:
                e = errors({k: res[k] for k in ("x", "y", "z", "psi", "x_ref", "y_ref", "z_ref",
                                                 "psi_ref")})[q]
            ax.plot(res.t[sl], e[sl], color=_color(r.controller, i), label=_label(r.controller))
        ax.set_ylabel(label)
        _mark_events(ax, runs)
    axes[0].legend(fontsize=7)
    for ax in axes[-2:]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{title}: tracking errors", fontsize=8)
    return fig


def sliding_variables(runs: list[RunRecord], title: str) -> Figure:
    """s (SMC), sigma (PIDSMC) and BsC's e1 per channel."""
    fig = _figure(3, 2)
    axes = fig.axes
    for ax, ch in zip(axes, ("x", "phi", "y", "theta", "z", "psi"), strict=True):
        for i, r in enumerate(runs):
            res = r.result
            if f"s_{ch}" not in res.columns:
                continue
            sl = _decimate(res.t.size)
            ax.plot(res.t[sl], res[f"s_{ch}"][sl], color=_color(r.controller, i),
                    label=_label(r.controller), lw=0.7)
        ax.set_ylabel(f"s_{ch}")
        _mark_events(ax, runs)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{title}: sliding variables (SMC s, PIDSMC sigma, BsC e1)", fontsize=8)
    return fig


BAR_METRICS = (("rmse_pos", "3-D RMSE [m]"), ("rmse_psi", "yaw RMSE [rad]"),
               ("tv_u_m", "TV u_m [N]"), ("ci_u_phi", "CI u_phi [N m]"),
               ("energy_u_phi", "energy u_phi [N^2 m^2 s]"), ("peak_omega", "peak Omega [rad/s]"))


def metrics_bars(rows: list[dict], title: str) -> Figure:
    """One bar chart of the key metrics (log scale: chattering spans orders of magnitude)."""
    fig = _figure(2, 3, width=8.0, height=2.2, sharex=False)
    ctrls = [r["controller"] for r in rows]
    for ax, (key, label) in zip(fig.axes, BAR_METRICS, strict=True):
        vals = [r[key] for r in rows]
        finite = [isinstance(v, float) and bool(np.isfinite(v)) for v in vals]
        shown = [v if ok else 0.0 for v, ok in zip(vals, finite, strict=True)]
        ax.bar(range(len(rows)), shown, color=[_color(c, i) for i, c in enumerate(ctrls)])
        for i, ok in enumerate(finite):
            if not ok:  # a run that stopped at once or overflowed: say so, draw no bar
                ax.text(i, 0.0, "n/a", ha="center", va="bottom", fontsize=7)
        ax.set_xticks(range(len(rows)), [_label(c) for c in ctrls])
        if all(ok and v > 0 for v, ok in zip(vals, finite, strict=True)):
            ax.set_yscale("log")  # else a linear axis
        ax.set_title(label, fontsize=7)
    fig.suptitle(f"{title}: key metrics (whole run)", fontsize=8)
    return fig


PLOT_LIMIT = 1e150  # beyond it (a diverged run's last samples) a value is not drawn


def _drop_unplottable(fig: Figure) -> None:
    """A diverging run logs inf or values near the float range, on which matplotlib's tick
    computation fails: such points are not drawn (NaN), and the axes rescale to the rest."""
    for ax in fig.axes:
        changed = False
        for line in ax.get_lines():
            if hasattr(line, "get_data_3d"):
                data = [np.asarray(a, dtype=float) for a in line.get_data_3d()]
            else:
                data = [np.asarray(a, dtype=float) for a in line.get_data()]
            bad = np.zeros(data[0].shape, dtype=bool)
            for a in data:
                bad |= ~(np.abs(a) < PLOT_LIMIT)
            if bad.any():
                data = [np.where(bad, np.nan, a) for a in data]
                if hasattr(line, "set_data_3d"):
                    line.set_data_3d(*data)
                else:
                    line.set_data(*data)
                changed = True
        if changed:
            ax.relim()
            ax.autoscale_view()
            ys = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
            if not any(np.any(np.isfinite(y)) for y in ys) and not hasattr(ax, "get_zlim"):
                ax.set_ylim(-1.0, 1.0)  # nothing left to draw: a neutral axis


def save(fig: Figure, stem: Path, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    _drop_unplottable(fig)
    out = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        # no creation date in the file: the same figures give the same bytes (docs/cluster.md)
        meta = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(fmt)
        fig.savefig(path, dpi=130 if fmt == "png" else None, metadata=meta)
        out.append(path)
    return out


def zoom_window(runs: list[RunRecord]) -> tuple[float, float]:
    """0.5 s after the first disturbance onset (or the first 0.5 s after 5 s)."""
    onsets = [e.time for e in runs[0].events if e.kind == "disturbance"]
    t = runs[0].result.t
    t0 = onsets[0] if onsets else (min(5.0, float(t[-1]) / 2) if t.size else 0.0)
    return t0, t0 + 0.5


def scenario_figures(runs: list[RunRecord], rows: list[dict], folder: Path,
                     title: str) -> list[Path]:
    paths: list[Path] = []
    name = safe_name(runs[0].scenario)  # a name from a file never chooses the path
    paths += save(states(runs, title), folder / f"{name}_states")
    paths += save(inputs(runs, title, zoom_window(runs)), folder / f"{name}_inputs")
    paths += save(trajectory_3d(runs, title), folder / f"{name}_trajectory3d")
    paths += save(tracking_errors(runs, title), folder / f"{name}_errors")
    paths += save(sliding_variables(runs, title), folder / f"{name}_sliding")
    paths += save(metrics_bars(rows, title), folder / f"{name}_metrics")
    return paths
