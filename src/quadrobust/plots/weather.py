"""Figures of the weather and the sensors: the wind along a run, the generated turbulence's
spectrum against the analytic one, and the true and measured signals overlaid."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from quadrobust.analysis.signal_table import signal_unit
from quadrobust.io.names import safe_name
from quadrobust.plots.data import as_runs
from quadrobust.plots.figures import _color, _decimate, _figure, _label, legend_below, save, suptitle

if TYPE_CHECKING:  # a figure worker imports this module: no engine, no compiled controllers
    from quadrobust.analysis.runs import RunRecord

SPECTRUM_SAMPLES = 2_000_000  # a record of ~2e3 s at 1 kHz: hundreds of correlation times


def wind_along_run(runs: list[RunRecord], title: str) -> Figure:
    """The air velocity of the first run (every controller meets the same wind): the three
    components and the speed, turbulent and mean (with gusts) overlaid."""
    from quadrobust.scenario.compile import compile_scenario

    r = runs[0]
    res = r.result
    comp = compile_scenario(r.loaded)
    t = res.t
    k = np.rint(t / comp.control_period).astype(int)
    mean = comp.weather.wind[k, :3] + comp.weather.wind[k, 3:]
    fig = _figure(4, 1, width=7.0, height=1.5)
    sl = _decimate(t.size)
    for ax, j, name in zip(fig.axes[:3], range(3), ("x", "y", "z"), strict=False):
        ax.plot(t[sl], res[f"wind_{name}"][sl], color="C0", lw=0.6, label="wind (total)")
        ax.plot(t[sl], mean[sl, j], color="k", lw=1.2, ls="--", label="mean wind + gusts")
        ax.set_ylabel(f"w_{name} [m/s]")
    total = np.sqrt(sum(res[f"wind_{c}"] ** 2 for c in "xyz"))
    ax = fig.axes[3]
    ax.plot(t[sl], total[sl], color="C0", lw=0.6, label="|w| (total)")
    ax.plot(t[sl], np.linalg.norm(mean, axis=1)[sl], color="k", lw=1.2, ls="--",
            label="|mean + gusts|")
    ax.set_ylabel("|w| [m/s]")
    ax.set_xlabel("t [s]")
    fig.axes[0].legend(fontsize=7, loc="best")
    fig.axes[3].legend(fontsize=7, loc="best")
    suptitle(fig, f"{title}: wind (air velocity, world frame) along the run")
    return fig


def turbulence_spectrum(runs: list[RunRecord], title: str) -> Figure | None:
    """Welch's estimate of a long record of the scenario's own turbulence generator against
    the analytic spectrum of each component (W1-W4); None without turbulence."""
    from scipy import signal

    from quadrobust.model import weather as wx
    from quadrobust.scenario.compile import compile_scenario

    comp = compile_scenario(runs[0].loaded)
    turb = comp.weather.turbulence
    if not turb:
        return None
    dt = comp.control_period
    y = wx.turbulence_series(np.ascontiguousarray(comp.weather.weather), SPECTRUM_SAMPLES)
    frame = comp.weather.weather[wx.WEATHER.span("frame")].reshape(3, 3)
    uvw = y @ frame  # world -> (u, v, w) components
    fig = _figure(1, 3, width=8.0, height=2.6, sharex=False)
    for j, (ax, comp_name) in enumerate(zip(fig.axes, wx.COMPONENTS, strict=True)):
        f, pxx = signal.welch(uvw[:, j], fs=1 / dt, nperseg=2**18)
        keep = (f > 0) & (f < 0.05 / dt)
        omega = 2 * np.pi * f[keep]
        analytic = 2 * np.pi * wx.spectrum(str(turb["model"]), comp_name,
                                           float(turb["sigma"][j]), float(turb["length"][j]),
                                           float(turb["airspeed"]), omega)
        ax.loglog(f[keep], pxx[keep], color="C0", lw=0.6, label="generated (Welch)")
        ax.loglog(f[keep], analytic, color="k", lw=1.2, ls="--", label="analytic")
        ax.set_xlabel("f [Hz]")
        ax.set_title(f"{comp_name}: sigma {float(turb['sigma'][j]):.3g} m/s, "
                     f"L {float(turb['length'][j]):.3g} m", fontsize=7)
    fig.axes[0].set_ylabel("PSD [(m/s)^2/Hz]")
    fig.axes[0].legend(fontsize=7)
    suptitle(fig, f"{title}: {turb['model']} turbulence, airspeed "
             f"{float(turb['airspeed']):.3g} m/s, altitude {float(turb['altitude']):.3g} m")
    return fig


MEASURED = tuple((q, signal_unit(q)) for q in ("x", "phi", "y", "theta", "z", "psi"))


def measured_overlay(run: Any, title: str, window: float = 1.0) -> Figure:
    """The true signals and what the controller saw (noise, bias, latency, hold), over a
    `window` of seconds in the middle of the run, every sample (run: a RunRecord or the
    FigureRun of plots/data.py)."""
    run = as_runs([run])[0]
    res = run
    t = run.t
    mid = 0.5 * float(t[-1])
    m = (t >= mid - window / 2) & (t <= mid + window / 2)
    fig = _figure(3, 2)
    for ax, (q, unit) in zip(fig.axes, MEASURED, strict=True):
        ax.plot(t[m], res[f"{q}_meas"][m], color=_color(run.controller, 0), lw=0.5,
                marker=".", ms=1.5, label="measured (controller's view)")
        ax.plot(t[m], res[q][m], color="k", lw=1.0, label="true", zorder=5)
        err = res[f"{q}_meas"] - res[q]  # noise, bias and the latency's lag, whole run
        ax.set_title(f"measured - true, whole run: mean {err.mean():.2g}, std "
                     f"{err.std():.2g} {unit}", fontsize=6.5)
        ax.set_ylabel(f"{q} [{unit}]")
    for ax in fig.axes[-2:]:
        ax.set_xlabel("t [s]")
    legend_below(fig, fig.axes[:1])
    suptitle(fig, f"{title}. {_label(run.controller)}: true and measured signals, {window:g} s "
             "at mid-run, every sample (measured - true: noise, bias and the latency's lag)")
    return fig


def weather_figures(runs: list[RunRecord], folder: Path, title: str,
                    measured: bool = True) -> list[Path]:
    """The wind and spectrum figures of a scenario with wind, and the measured overlays of one
    with sensors (`measured`)."""
    paths: list[Path] = []
    name = safe_name(runs[0].scenario)
    cols = runs[0].result.columns
    if "wind_x" in cols:
        paths += save(wind_along_run(runs, title), folder / f"{name}_wind")
        fig = turbulence_spectrum(runs, title)
        if fig is not None:
            paths += save(fig, folder / f"{name}_turbulence_spectrum")
    if measured and "x_meas" in cols:
        for r in runs:
            paths += save(measured_overlay(r, title),
                          folder / f"{name}_{safe_name(r.controller)}_measured")
    return paths
