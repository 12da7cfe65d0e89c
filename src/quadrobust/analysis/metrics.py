"""Performance metrics of spec §7 (exact formulas), computed from a run's logged signals.

Conventions (spec §7): samples t_k = k Ts; errors e_j = q_j - r_j for x, y, z and psi (wrapped);
integrals by the rectangle rule, Ts * sum, identically for every controller. Windows are
[t_a, t_b); time-weighted integrals measure time from the window start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

AXES = ("x", "y", "z", "psi")
INPUTS = ("u_m", "u_phi", "u_theta", "u_psi")
EPS_ABS = {"x": 0.02, "y": 0.02, "z": 0.02, "psi": 0.01}  # m, m, m, rad (spec §7)
CHATTER_CUTOFF_HZ = 5.0
DISTURBANCE_WINDOW = 5.0  # s after an onset for the peak deviation


def wrap(a: np.ndarray) -> np.ndarray:
    return a - 2 * np.pi * np.ceil((a - np.pi) / (2 * np.pi))


def errors(sig: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """e_j = q_j - r_j; the yaw error wrapped to (-pi, pi]."""
    out = {a: sig[a] - sig[f"{a}_ref"] for a in ("x", "y", "z")}
    out["psi"] = wrap(sig["psi"] - sig["psi_ref"])
    return out


def rmse(e: np.ndarray) -> float:
    if not e.size:
        return float("nan")
    with np.errstate(over="ignore"):  # a diverging run's huge errors: inf, not a warning
        return float(np.sqrt(np.mean(e**2)))


def iae(e: np.ndarray, dt: float) -> float:
    return float(dt * np.sum(np.abs(e)))


def ise(e: np.ndarray, dt: float) -> float:
    return float(dt * np.sum(e**2))


def itae(t: np.ndarray, e: np.ndarray, dt: float) -> float:
    return float(dt * np.sum((t - t[0]) * np.abs(e))) if e.size else float("nan")


def settling_time(t: np.ndarray, e: np.ndarray, eps: float) -> float:
    """min tau >= 0 with |e| <= eps on [t0 + tau, end); NaN ("not settled") if the last sample is
    outside the band."""
    if e.size == 0 or abs(e[-1]) > eps:
        return float("nan")
    outside = np.flatnonzero(np.abs(e) > eps)
    if outside.size == 0:
        return 0.0
    return float(t[outside[-1] + 1] - t[0])


def overshoot(e: np.ndarray) -> float:
    """100 % max(0, max(-sgn(e0) e)) / |e0| (spec §7); NaN when e0 = 0."""
    e0 = e[0]
    if e0 == 0:
        return float("nan")
    return float(100.0 * max(0.0, np.max(-np.sign(e0) * e)) / abs(e0))


def rise_time(t: np.ndarray, e: np.ndarray) -> float:
    """10-90 % rise time of the decay of |e| from |e(t_ev)|."""
    a = np.abs(e)
    a0 = a[0]
    if a0 == 0:
        return float("nan")
    i90 = np.flatnonzero(a <= 0.9 * a0)
    i10 = np.flatnonzero(a <= 0.1 * a0)
    if i90.size == 0 or i10.size == 0:
        return float("nan")
    return float(t[i10[0]] - t[i90[0]])


def total_variation(u: np.ndarray) -> float:
    return float(np.sum(np.abs(np.diff(u))))


def chattering_index(u: np.ndarray, dt: float, cutoff: float = CHATTER_CUTOFF_HZ) -> float:
    """RMS of u minus its zero-phase 4th-order Butterworth low-pass at `cutoff` (spec §7).

    The signal is padded by odd extension over three filter periods (3/cutoff), so that the
    start-up transient of the forward-backward filter does not count as chattering."""
    if u.size < 30:
        return float("nan")
    sos = butter(4, cutoff, btype="low", fs=1.0 / dt, output="sos")
    padlen = min(u.size - 1, int(round(3.0 / (cutoff * dt))))
    return float(np.sqrt(np.mean((u - sosfiltfilt(sos, u, padlen=padlen)) ** 2)))


def high_frequency_fraction(u: np.ndarray, dt: float, cutoff: float = CHATTER_CUTOFF_HZ) -> float:
    """Energy share above `cutoff` of the detrended input (spec §7)."""
    if u.size < 4:
        return float("nan")
    n = np.arange(u.size)
    x = u - np.polyval(np.polyfit(n, u, 1), n)
    spec = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(u.size, dt)
    total = spec[f > 0].sum()
    return float(spec[f > cutoff].sum() / total) if total > 0 else 0.0


def switching_rate(u: np.ndarray, duration: float) -> float:
    """Sign changes of Delta u per second."""
    du = np.diff(u)
    du = du[du != 0]
    return float(np.count_nonzero(np.diff(np.sign(du))) / duration) if duration > 0 else 0.0


@dataclass(frozen=True)
class Event:
    """A moment the run is judged at: kind is "start", "step" (reference step), "kink"
    (reference kink) or "disturbance" (onset of channel `channel`)."""

    time: float
    kind: str
    label: str
    channel: str = ""


def _amax(a: np.ndarray) -> float:
    """max of an array, NaN when a window holds no sample (a run stopped at once)."""
    return float(np.max(a)) if a.size else float("nan")


def window_metrics(sig: dict[str, np.ndarray], dt: float, mask: np.ndarray,
                   mass_gravity: float, omega_max: float,
                   omega_min: float = 0.0) -> dict[str, float]:
    """All window metrics of spec §7 over the samples in `mask`. A commanded Omega^2 outside
    [omega_min^2, omega_max^2] is infeasible, as the kernel counts it (engine/kernel.py)."""
    t = sig["t"][mask]
    err = {a: v[mask] for a, v in errors(sig).items()}
    dur = float(mask.sum() * dt)
    m: dict[str, float] = {"duration": dur}
    for a in AXES:
        e = err[a]
        m[f"rmse_{a}"] = rmse(e)
        m[f"iae_{a}"] = iae(e, dt)
        m[f"ise_{a}"] = ise(e, dt)
        m[f"itae_{a}"] = itae(t, e, dt)
        m[f"emax_{a}"] = float(np.max(np.abs(e))) if e.size else float("nan")
        tail = t >= t[-1] - 2.0 if t.size else t
        m[f"ess_{a}"] = float(np.mean(e[tail])) if e.size else float("nan")
    pos2 = err["x"] ** 2 + err["y"] ** 2 + err["z"] ** 2
    m["rmse_pos"] = float(np.sqrt(np.mean(pos2))) if pos2.size else float("nan")
    m["emax_pos"] = float(np.sqrt(_amax(pos2)))
    for name in INPUTS:
        u = sig[name][mask]
        m[f"energy_{name}"] = float(dt * np.sum((u - mass_gravity) ** 2 if name == "u_m" else u**2))
        m[f"tv_{name}"] = total_variation(u)
        m[f"tv_rate_{name}"] = m[f"tv_{name}"] / dur if dur else float("nan")
        m[f"ci_{name}"] = chattering_index(u, dt)
        m[f"hf_{name}"] = high_frequency_fraction(u, dt)
        m[f"switch_rate_{name}"] = switching_rate(u, dur)
        m[f"umax_{name}"] = _amax(np.abs(u))
    m["energy_u_m_raw"] = float(dt * np.sum(sig["u_m"][mask] ** 2))
    rotors = np.stack([sig[f"w{i}"][mask] for i in range(1, 5)])
    # the commanded squared speeds (signed: w_cmd |w_cmd|); logs without them: the applied ones
    cmd = [f"w{i}_cmd" if f"w{i}_cmd" in sig else f"w{i}" for i in range(1, 5)]
    sq = np.stack([sig[c][mask] * np.abs(sig[c][mask]) for c in cmd])
    rotors = np.abs(rotors)
    over = np.any((sq > omega_max**2) | (sq < omega_min**2), axis=0)
    m["infeasible_time"] = float(dt * np.count_nonzero(over))
    m["infeasible_fraction"] = m["infeasible_time"] / dur if dur else float("nan")
    m["peak_omega"] = _amax(rotors)
    m["peak_omega_ratio"] = m["peak_omega"] / omega_max
    m["max_tilt"] = _amax(np.hypot(sig["phi"][mask], sig["theta"][mask]))
    for a in ("x", "y", "z", "phi", "theta", "psi"):
        if f"s_{a}" in sig:
            m[f"rms_s_{a}"] = rmse(sig[f"s_{a}"][mask])
    return m


def event_metrics(sig: dict[str, np.ndarray], events: list[Event], end: float) -> list[dict]:
    """Per event and axis: settling time, overshoot and rise time (start, step); peak deviation
    and recovery time (disturbance); steady-state error before the next event (all)."""
    t = sig["t"]
    err = errors(sig)
    times = sorted({e.time for e in events} | {end})
    rows = []
    for ev in events:
        t_next = min(x for x in times if x > ev.time + 1e-12) if any(
            x > ev.time + 1e-12 for x in times) else end
        seg = (t >= ev.time - 1e-9) & (t < t_next - 1e-9)
        if seg.sum() < 2:
            continue
        ts = t[seg]
        for a in AXES:
            e = err[a][seg]
            tail = ts >= ts[-1] - 2.0
            row = {"time": ev.time, "kind": ev.kind, "event": ev.label, "axis": a,
                   "ess": float(np.mean(e[tail]))}
            if ev.kind in ("start", "step"):
                eps = max(0.02 * abs(e[0]), EPS_ABS[a])
                row["settling_time"] = settling_time(ts, e, eps)
                row["overshoot_pct"] = overshoot(e)
                row["rise_time"] = rise_time(ts, e)
            if ev.kind == "disturbance":
                before = err[a][np.flatnonzero(t < ev.time - 1e-9)[-1]] if ev.time > 0 else 0.0
                win = ts <= ev.time + DISTURBANCE_WINDOW
                row["peak_deviation"] = float(np.max(np.abs(e[win] - before)))
                final = row["ess"]
                row["recovery_time"] = settling_time(ts, e - final, EPS_ABS[a])
            rows.append(row)
    return rows
