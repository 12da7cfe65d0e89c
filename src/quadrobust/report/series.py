"""Specs of the interactive time series of report.html: the states against the reference and
the inputs of one scenario, one trace per controller plus the reference.

A trace longer than 2 * BUCKETS samples is decimated by min/max buckets: the run is cut into
BUCKETS equal spans and each span keeps its smallest and its largest sample, in time order, so a
chattering input keeps its envelope (a plain every-k-th sample would alias it). Values travel
as 16-bit integers over each trace's range (encode). The spec is plain JSON data;
render_html.py draws it with Plotly.
"""

from __future__ import annotations

import base64
import math
from typing import Any

import numpy as np

from quadrobust.analysis.runs import RunRecord
from quadrobust.analysis.signal_table import signal_unit
from quadrobust.plots.style import PLOT_LIMIT

BUCKETS = 1000  # per trace: at most 2 * BUCKETS points
# (signal, its reference, label, unit); units from the one signal table
STATES = tuple((q, f"{q}_ref", q, signal_unit(q))
               for q in ("x", "phi", "y", "theta", "z", "psi"))
INPUTS = tuple((u, None, u, signal_unit(u)) for u in ("u_m", "u_phi", "u_theta", "u_psi"))
# the chapter's figures draw the references of the positions and of the yaw (phi_d, theta_d
# are internal commands); the same here
REFERENCED = ("x", "y", "z", "psi")


def min_max_decimate(y: np.ndarray, buckets: int = BUCKETS) -> tuple[np.ndarray, int]:
    """(points, samples per bucket): every sample when there are at most 2 * buckets of them,
    else the min and max of each of `buckets` equal spans in time order (the last span takes
    the remainder)."""
    n = y.size
    if n <= 2 * buckets:
        return y, 0
    k = math.ceil(n / buckets)
    nb = math.ceil(n / k)
    pad = np.full(nb * k, np.nan)
    pad[:n] = y
    spans = pad.reshape(nb, k)
    ok = np.isfinite(spans)  # gaps (padding, a diverged run's overflow) never win
    lo = np.argmin(np.where(ok, spans, np.inf), axis=1)
    hi = np.argmax(np.where(ok, spans, -np.inf), axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(nb)
    out = np.empty(2 * nb)
    out[0::2] = spans[rows, first]
    out[1::2] = spans[rows, second]
    return out, k


def encode(y: np.ndarray) -> dict[str, Any]:
    """y as 16-bit integers, base64 (little-endian): y = y0 + q * dy with q in [-32767, 32767]
    spanning the finite values (65535 levels: a step of 1.5e-5 of the range); q = -32768 is a
    gap (a non-finite value). About 2.7 characters per value instead of ~8 as JSON text."""
    ok = np.isfinite(y)
    lo, hi = (float(y[ok].min()), float(y[ok].max())) if ok.any() else (0.0, 0.0)
    y0, dy = (lo + hi) / 2, (hi - lo) / 65534 or 1.0
    q = np.full(y.size, -32768, dtype="<i2")
    q[ok] = np.clip(np.round((y[ok] - y0) / dy), -32767, 32767).astype("<i2")
    return {"y0": y0, "dy": dy, "q": base64.b64encode(q.tobytes()).decode("ascii")}


def decode(trace: dict[str, Any]) -> np.ndarray:
    """The values of an encoded trace (NaN in its gaps): what the page's driver computes."""
    q = np.frombuffer(base64.b64decode(trace["q"]), dtype="<i2").astype(float)
    return np.where(q == -32768, np.nan, trace["y0"] + q * trace["dy"])


def _trace(t: np.ndarray, y: np.ndarray, name: str, color: str, dash: str,
           dt: float) -> dict[str, Any]:
    pts, k = min_max_decimate(y)
    t0 = float(t[0]) if t.size else 0.0
    if k:
        step = k * dt / 2  # two points per bucket of k samples
        t0 += step / 2
    else:
        step = dt
    return {"name": name, "color": color, "dash": dash, "t0": round(t0, 9),
            "step": round(step, 12), **encode(pts)}


def resolution(records: list[RunRecord]) -> str:
    """The caption's sentence on how the traces were decimated."""
    n = max(r.result.t.size for r in records)
    dt = records[0].loaded.config.simulation.control_period
    if n <= 2 * BUCKETS:
        return f"Every sample ({dt * 1e3:g} ms)."
    k = math.ceil(n / BUCKETS)
    return (f"Resolution: the minimum and maximum of every {k * dt * 1e3:g} ms ({k} samples of "
            f"{dt * 1e3:g} ms), so chattering keeps its envelope; every sample is in runs/.")


def series_spec(records: list[RunRecord], which: str, caption: str, group: str,
                labels: dict[str, str], colors: dict[str, str]) -> dict[str, Any]:
    """The spec of the states ("states") or inputs ("inputs") of `records`, one scenario."""
    panels_of = STATES if which == "states" else INPUTS
    dt = records[0].loaded.config.simulation.control_period
    panels = []
    for q, ref, label, unit in panels_of:
        # a diverged run's last samples (beyond PLOT_LIMIT) are gaps, as in the figures
        traces = [_trace(r.result.t, np.where(np.abs(r.result[q]) < PLOT_LIMIT, r.result[q],
                                              np.nan),
                         labels.get(r.controller, r.controller),
                         colors.get(r.controller, "#444444"), "solid", dt)
                  for r in records]
        if ref and q in REFERENCED and ref in records[0].result.columns:
            r0 = records[0].result
            traces.append(_trace(r0.t, r0[ref], "reference", "#000000", "dash", dt))
        panels.append({"label": f"{label} [{unit}]", "traces": traces})
    onsets = sorted({float(e.time) for e in records[0].events if e.kind == "disturbance"})
    ends = [float(r.result.t[-1]) for r in records if r.result.t.size]
    t_start = min((float(r.result.t[0]) for r in records if r.result.t.size), default=0.0)
    # the time axis over the whole run from its start (Plotly's own range began at the first
    # bucket's midpoint, so t = 0 had no tick)
    return {"kind": which, "group": group, "columns": 2 if which == "states" else 1,
            "panels": panels, "onsets": onsets, "xrange": [t_start, max(ends, default=1.0)],
            "xlabel": "t [s]", "caption": caption}
