"""Wind as an air velocity: Dryden and von Karman turbulence, discrete 1-cosine gusts.

The wind w(t) (world frame, m/s) is the mean wind, plus the gusts, plus the turbulence. It acts
through the plants' drag: their drag terms take the air-relative velocity v - w (chapter plant:
-k_d (v - w) / m; rigid body: the linear drag and the rotor drag of each hub's air velocity), so
the wind is a force that depends on the vehicle's state. Every component is sampled at the
control instants and held over the control period, like the inputs (zero-order hold).

Turbulence (MIL-F-8785C, low-altitude form; docs/equations.md W1-W8). Each component u (along
the horizontal mean wind), v (horizontal, to its left) and w (up) is white noise through a
shaping filter H(s) of the vehicle's airspeed V and the scale length L (Taylor's frozen
turbulence, omega = V Omega), with one-sided spectra in omega (rad/s), integral sigma^2:

  Dryden      Phi_u = sigma_u^2 2 L_u / (pi V) / (1 + (L_u w / V)^2)                    (W1)
              Phi_v = sigma_v^2 L_v / (pi V) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2 (W2)
  von Karman  Phi_u = sigma_u^2 2 L_u / (pi V) / (1 + (1.339 L_u w / V)^2)^(5/6)         (W3)
              Phi_v = sigma_v^2 L_v / (pi V) (1 + 8/3 (1.339 L_v w / V)^2)
                      / (1 + (1.339 L_v w / V)^2)^(11/6)                                  (W4)

(w as v with L_w). Dryden's filters are exact (W5); von Karman's spectrum is irrational and
flies through MIL-HDBK-1797's rational approximations (W6), scaled to the stated variance. The
filter is discretised exactly at the control period (Van Loan's method, W7): the sampled
turbulence has exactly the continuous process's covariance at the samples, and each run starts
in the stationary distribution. The draws come from the run's stream (model/random_streams.py).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numba import njit
from scipy import linalg, signal

from quadrobust.layouts import Layout
from quadrobust.model.random_streams import key_from, normal

FT = 0.3048  # m per foot
KNOT = 0.514444  # m/s per knot
# MIL-F-8785C low altitude: sigma_w = 0.1 W20, W20 the wind speed at 20 ft (knots)
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
LOW_ALTITUDE_MIN = 10.0 * FT  # the low-altitude form is stated for 10 ft <= h < 1000 ft
LOW_ALTITUDE_MAX = 1000.0 * FT
MAX_ORDER = 3  # von Karman's lateral filter is third order
COMPONENTS = ("u", "v", "w")
DRAWS_PER_SAMPLE = len(COMPONENTS) * MAX_ORDER  # fixed: a draw's counter names its sample

WEATHER = Layout("Weather", [
    ("key", 4),  # the run's turbulence stream (random_streams.key_from)
    "turbulence_on",
    ("sigma", ("sigma_u", "sigma_v", "sigma_w")),  # m/s
    "gust_scale",  # multiplies every gust's amplitude (1 as the scenario states them)
    ("frame", 9),  # world components of the u, v, w axes: frame[3 i + j] = axis j, world i
    ("ad", 3 * MAX_ORDER * MAX_ORDER),  # per component, the discrete filter x+ = Ad x + Ld n
    ("ld", 3 * MAX_ORDER * MAX_ORDER),
    ("c", 3 * MAX_ORDER),  # unit-variance output y = c x
    ("lstat", 3 * MAX_ORDER * MAX_ORDER),  # a factor of the stationary covariance (x_0)
    ("order", 3),  # each filter's order (the draws it needs per sample)
])
WX = WEATHER.at
N_WEATHER = WEATHER.size


def low_altitude_turbulence(altitude: float, w20: float) -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude intensities and scale lengths (u, v, w) in SI units at an
    altitude in metres (10 ft <= h < 1000 ft) for the wind speed W20 (m/s) at 20 ft (W8):
    L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20,
    sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 (h in feet in the forms)."""
    h = altitude / FT
    base = 0.177 + 0.000823 * h
    lu = h / base**1.2 * FT
    sw = 0.1 * w20
    su = sw / base**0.4
    return np.array([su, su, sw]), np.array([lu, lu, h * FT])


def shaping_filter(model: str, component: str, length: float, airspeed: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of the unit-intensity shaping filter H(s) (W5, W6), highest
    power first; driven by white noise of intensity pi its output has the spectrum W1-W4."""
    t = length / airspeed
    if model == "dryden":
        if component == "u":  # W5: sqrt(2 L/(pi V)) / (1 + T s)
            return np.array([math.sqrt(2 * t / math.pi)]), np.array([t, 1.0])
        # sqrt(L/(pi V)) (1 + sqrt(3) T s) / (1 + T s)^2
        g = math.sqrt(t / math.pi)
        return np.array([g * math.sqrt(3.0) * t, g]), np.array([t * t, 2 * t, 1.0])
    if model == "von_karman":  # W6 (MIL-HDBK-1797; T_v = L_v/V with 8785C's L_v = L_u)
        if component == "u":
            g = math.sqrt(2 * t / math.pi)
            return g * np.array([0.25 * t, 1.0]), np.array([0.1987 * t * t, 1.357 * t, 1.0])
        g = math.sqrt(t / math.pi)
        return (g * np.array([0.3398 * t * t, 2.7478 * t, 1.0]),
                np.array([0.1539 * t**3, 1.9754 * t * t, 2.9958 * t, 1.0]))
    raise ValueError(f"unknown turbulence model '{model}'")


def spectrum(model: str, component: str, sigma: float, length: float, airspeed: float,
             omega: np.ndarray) -> np.ndarray:
    """The analytic one-sided spectrum Phi(omega) (m^2/s^2 per rad/s) of W1-W4."""
    x = length * np.asarray(omega, dtype=np.float64) / airspeed
    if model == "dryden":
        if component == "u":
            return sigma**2 * 2 * length / (math.pi * airspeed) / (1 + x * x)
        return sigma**2 * length / (math.pi * airspeed) * (1 + 3 * x * x) / (1 + x * x) ** 2
    a = 1.339 * x
    if component == "u":
        return sigma**2 * 2 * length / (math.pi * airspeed) / (1 + a * a) ** (5 / 6)
    return sigma**2 * length / (math.pi * airspeed) * (1 + 8 / 3 * a * a) / (1 + a * a) ** (11 / 6)


def _factor(q: np.ndarray) -> np.ndarray:
    """A square factor F F^T = q of a symmetric positive semi-definite matrix."""
    vals, vecs = np.linalg.eigh(0.5 * (q + q.T))
    return vecs * np.sqrt(np.clip(vals, 0.0, None))


def discrete_filter(num: np.ndarray, den: np.ndarray, dt: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of y = H(s) n, n white of intensity pi, at the period dt (W7):
    x_{k+1} = Ad x_k + Ld e_k with e_k ~ N(0, I), y_k = c x_k, and a factor of the stationary
    covariance P; c is scaled so that var(y) = c P c^T = 1 exactly."""
    a, b, c, d = signal.tf2ss(num, den)
    if np.any(d != 0.0):
        raise ValueError("the shaping filter must be strictly proper")
    n = a.shape[0]
    bqb = math.pi * (b @ b.T)
    # Van Loan (1978): expm([[-A, BQB'], [0, A']] dt) = [[., G12], [0, G22]], Ad = G22',
    # Qd = Ad G12 = int_0^dt e^{A s} BQB' e^{A' s} ds
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = bqb
    m[n:, n:] = a.T
    g = linalg.expm(m * dt)
    ad = g[n:, n:].T
    qd = ad @ g[:n, n:]
    p = linalg.solve_continuous_lyapunov(a, -bqb)
    c = c.reshape(-1)
    var = float(c @ p @ c)
    if not (math.isfinite(var) and var > 0.0):
        raise ValueError(f"the shaping filter's variance is {var:.3g}")
    c = c / math.sqrt(var)
    ld = _factor(qd)
    # the discrete recursion must hold the same stationary variance (1): a check of the whole
    # discretisation, which loses accuracy for time scales far from the period
    with warnings.catch_warnings():  # ill-conditioned near Ad = I: the check below decides
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        pd = linalg.solve_discrete_lyapunov(ad, ld @ ld.T)
    check = float(c @ pd @ c)
    if not (np.all(np.isfinite(ad)) and abs(check - 1.0) < 1e-6):
        raise ValueError(f"the discretised filter's stationary variance is {check:.6g}, not 1")
    return ad, ld, c, _factor(p)


def turbulence_frame(direction: np.ndarray) -> np.ndarray:
    """Columns: the u axis (horizontal, along `direction`'s horizontal part; x if it has none),
    v (horizontal, to its left) and w (up), in world coordinates."""
    hx, hy = float(direction[0]), float(direction[1])
    n = math.hypot(hx, hy)
    eu = np.array([hx / n, hy / n, 0.0]) if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    ew = np.array([0.0, 0.0, 1.0])
    return np.column_stack([eu, np.cross(ew, eu), ew])


def pack_turbulence(wp: np.ndarray, model: str, sigma: np.ndarray, lengths: np.ndarray,
                    airspeed: float, frame: np.ndarray, dt: float) -> None:
    """Fill the turbulence entries of a weather vector (WEATHER) in place."""
    wp[WX.turbulence_on] = 1.0
    wp[WEATHER.span("sigma")] = sigma
    wp[WEATHER.span("frame")] = frame.reshape(-1)
    o = MAX_ORDER
    for j, comp in enumerate(COMPONENTS):
        ad, ld, c, ls = discrete_filter(*shaping_filter(model, comp, lengths[j], airspeed), dt)
        n = ad.shape[0]
        for key, mat in (("ad", ad), ("ld", ld), ("lstat", ls)):
            block = np.zeros((o, o))
            block[:n, :n] = mat
            s = WEATHER.span(key)
            wp[s.start + j * o * o : s.start + (j + 1) * o * o] = block.reshape(-1)
        cc = np.zeros(o)
        cc[:n] = c
        wp[WX.c + j * o : WX.c + (j + 1) * o] = cc
        wp[WX.order + j] = n


def gust_profile(t: np.ndarray, onset: float, length: float, hold: bool) -> np.ndarray:
    """Unit 1-cosine gust (W9): 0 before the onset; (1 - cos(pi s / length)) / 2 over the rise
    s in [0, length] and then 1 (MIL-F-8785C's discrete gust, `hold`), or
    (1 - cos(2 pi s / length)) / 2 over [0, length] and then 0 (a pulse)."""
    s = np.asarray(t, dtype=np.float64) - onset
    inside = (s >= 0.0) & (s <= length)
    if hold:
        return np.where(s > length, 1.0, np.where(inside, 0.5 * (1 - np.cos(np.pi * s / length)),
                                                  0.0))
    return np.where(inside, 0.5 * (1 - np.cos(2 * np.pi * s / length)), 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def turbulence_start(wp, x):
    """Draw the filters' states x (3 blocks of MAX_ORDER) from their stationary distribution,
    with draws 0..8 of the run's stream (draw 3 j + s for component j, entry s)."""
    k1, k2 = key_from(wp, WX.key)
    o = MAX_ORDER
    for j in range(3):
        n = int(wp[WX.order + j])
        for r in range(o):
            x[j * o + r] = 0.0
        for s in range(n):
            e = normal(k1, k2, np.uint64(j * o + s))
            for r in range(n):
                x[j * o + r] += wp[WX.lstat + j * o * o + r * o + s] * e


@njit(cache=True, error_model="numpy", inline="always")
def turbulence_output(wp, x, scratch, out):
    """The turbulence of the filters' state x into out (world frame, m/s: frame (sigma_j y_j),
    y_j = c_j x_j over all MAX_ORDER entries: the padding is zero)."""
    o = MAX_ORDER
    for j in range(3):
        y = 0.0
        for r in range(o):
            y += wp[WX.c + j * o + r] * x[j * o + r]
        scratch[j] = wp[WX.sigma + j] * y
    for i in range(3):
        out[i] = wp[WX.frame + 3 * i] * scratch[0] + wp[WX.frame + 3 * i + 1] * scratch[1] \
            + wp[WX.frame + 3 * i + 2] * scratch[2]


@njit(cache=True, error_model="numpy", inline="always")
def filter_advance(wp, k, x, scratch, j, n):
    """Component j's filter from sample k to k + 1 over its first n entries: x <- Ad x + Ld e
    with the draws 9 (k + 1) + 3 j + s (fixed slots: a draw's counter names its sample and
    entry whatever the filters' orders). n is the filter's order, or (in the lane batch) the
    largest order of a block's lanes: the zero padding of Ad and Ld leaves the entries beyond a
    lane's own order at zero and adds only zeros to the others."""
    k1, k2 = key_from(wp, WX.key)
    o = MAX_ORDER
    base = np.uint64(DRAWS_PER_SAMPLE) * np.uint64(k + 1)
    for r in range(n):  # Ad x
        acc = 0.0
        for s in range(n):
            acc += wp[WX.ad + j * o * o + r * o + s] * x[j * o + s]
        scratch[3 + r] = acc
    for s in range(n):  # + Ld e
        e = normal(k1, k2, base + np.uint64(j * o + s))
        for r in range(n):
            scratch[3 + r] += wp[WX.ld + j * o * o + r * o + s] * e
    for r in range(n):
        x[j * o + r] = scratch[3 + r]


@njit(cache=True, error_model="numpy", inline="always")
def turbulence_sample(wp, k, x, scratch, out):
    """Turbulence of sample k into out, then advance the filters to sample k + 1
    (turbulence_output, filter_advance with each filter's own order). scratch: 6 entries."""
    turbulence_output(wp, x, scratch, out)
    for j in range(3):
        filter_advance(wp, k, x, scratch, j, int(wp[WX.order + j]))


@njit(cache=True, error_model="numpy")
def turbulence_series(wp, n):
    """n samples (n, 3) of the turbulence a run with weather vector wp meets, world frame:
    the engine's own generator (the spectrum figure, the tests)."""
    x = np.zeros(3 * MAX_ORDER)
    scratch = np.zeros(6)
    out = np.zeros((n, 3))
    turbulence_start(wp, x)
    for k in range(n):
        turbulence_sample(wp, k, x, scratch, out[k])
    return out
