"""Linearisation of quadrobust's own plants, as python-control StateSpace models.

The linear model is that of the 12-entry Euler view every plant offers the controllers
(model/layout.py: x, y, z, phi, theta, psi and their rates), with the four inputs u = (u_m,
u_phi, u_theta, u_psi) as deviations from the trim input, the rotors at the speeds the inverse
mixer gives for u (no motor lag; model/mixer.py), no disturbance and calm air:

    d(delta view)/dt = A delta view + B delta u,      A = dF/dview,  B = dF/du  at the trim

F is the plant's own derivative, evaluated by its own kernel (model/plant.py for the chapter
plant; model/plants/rigid_body.py for the rigid body, with the Euler view's second derivatives
from the body rates by the exact kinematics below), and A, B are central differences of F
(relative step 1e-6; the error is O(h^2) ~ 1e-12 of the terms, tested against the closed form
at hover). A trim is hover, or flight at a constant velocity and yaw (trim()).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from quadrobust.errors import ConfigError
from quadrobust.model import layout as L
from quadrobust.model.actuators import signed_squares
from quadrobust.model.mixer import mixed, residual_speed, unmix
from quadrobust.model.plant import derivative as chapter_derivative
from quadrobust.model.plant import rotor_drag_rate
from quadrobust.model.vehicle import Vehicle, load_vehicle

PLANTS = ("chapter", "rigid_body")
CALM = (0.0, 0.0, 0.0)
STEP = 1e-6


@dataclass(frozen=True)
class Trim:
    """An equilibrium of the Euler view: `view` (12) and the input `u` (4) that holds it."""

    view: np.ndarray
    u: np.ndarray


def _params(vehicle: Vehicle | str | np.ndarray) -> np.ndarray:
    if isinstance(vehicle, np.ndarray):
        if vehicle.shape != (L.N_PARAMS,):
            raise ConfigError("vehicle", f"a packed vehicle has {L.N_PARAMS} entries, got shape "
                              f"{vehicle.shape}")
        p = np.ascontiguousarray(vehicle, dtype=np.float64)
        positive = [p[L.P.mass], p[L.P.gravity], p[L.P.arm], p[L.P.thrust], p[L.P.drag],
                    *p[L.PARAMS.span("inertia")]]
        if not np.all(np.isfinite(p)) or min(positive) <= 0.0:
            raise ConfigError("vehicle", "a packed vehicle must be finite, with a positive mass, "
                              "gravity, arm, thrust and drag factors and inertias "
                              "(Vehicle.pack() makes one)")
        return p
    if isinstance(vehicle, str):
        vehicle = load_vehicle(vehicle)
    if not isinstance(vehicle, Vehicle):
        raise ConfigError("vehicle", "expected a Vehicle, a preset name or a packed vehicle, "
                          f"got {type(vehicle).__name__}")
    return vehicle.pack()


def _rotors(u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Rotor speeds (signed) of the inputs u: the inverse mix, the square root of each w^2."""
    wsq = np.zeros(4)
    unmix(np.ascontiguousarray(u, dtype=np.float64), p, wsq)
    return np.sign(wsq) * np.sqrt(np.abs(wsq))


def _euler_accelerations(view: np.ndarray, omega: np.ndarray, domega: np.ndarray) -> np.ndarray:
    """d/dt of the Euler rates E(eta, omega) (the rigid-body plant's observe):
    E = (wx + tan(th) a, cf wy - sf wz, a / cos(th)), a = sf wy + cf wz; differentiated
    exactly along (d eta/dt, d omega/dt)."""
    phi, theta = view[L.V.q + L.PHI], view[L.V.q + L.THETA]
    dphi, dtheta = view[L.V.dq + L.PHI], view[L.V.dq + L.THETA]
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    wx, wy, wz = omega
    dwx, dwy, dwz = domega
    a = sf * wy + cf * wz
    da = cf * dphi * wy - sf * dphi * wz + sf * dwy + cf * dwz
    return np.array([dwx + dtheta * a / (ct * ct) + st / ct * da,
                     -sf * dphi * wy + cf * dwy - cf * dphi * wz - sf * dwz,
                     da / ct + a * st * dtheta / (ct * ct)])


def view_derivative(plant: str, p: np.ndarray, view: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d(view)/dt of `plant` at the Euler view and the inputs u (rotors at the mixer's speeds,
    no disturbance, calm air)."""
    view = np.ascontiguousarray(view, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    rotors = _rotors(u, p)
    varpi = float(residual_speed(rotors))
    if plant == "chapter":
        out = np.zeros(L.N_STATE)
        chapter_derivative(view, u, np.zeros(6), varpi, p, out,
                           float(rotor_drag_rate(rotors, p)), CALM)
        return out
    from quadrobust.model.plants import rigid_body as rb

    y = rb.initial_state(view[None, :], p[None, :])[0]
    y[rb.STATE.span("rotors")] = rotors
    dy = np.zeros(rb.N_STATE)
    rb.derivative(y, rotors.copy(), np.array(mixed(signed_squares(rotors), p)), varpi, CALM,
                  np.zeros(6), p, dy)
    out = np.zeros(L.N_STATE)
    out[:6] = view[6:]
    out[6:9] = dy[rb.STATE.span("velocity")]
    out[9:12] = _euler_accelerations(view, y[rb.STATE.span("rates")],
                                     dy[rb.STATE.span("rates")])
    return out


def _check_plant(plant: str) -> None:
    if plant not in PLANTS:
        raise ConfigError("plant", f"unknown plant '{plant}'; expected one of {', '.join(PLANTS)}")


def trim(vehicle: Vehicle | str | np.ndarray, plant: str = "chapter",
         velocity: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> Trim:
    """The equilibrium of flight at a constant world velocity and yaw: roll, pitch and thrust
    with zero acceleration (the drag of the velocity balanced by the tilt), zero rates and
    torques. Solved by least squares to 1e-12; refused when no trim exists."""
    _check_plant(plant)
    p = _params(vehicle)
    try:
        v = np.asarray(velocity, dtype=float)
        yaw = float(yaw)
    except (TypeError, ValueError):
        v, yaw = np.zeros(0), math.nan
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not math.isfinite(yaw):
        raise ConfigError("velocity", "expected three finite numbers (m/s) and a finite yaw "
                          "(rad)")
    yaw = math.remainder(yaw, 2.0 * math.pi)  # the dynamics are periodic in the yaw
    hover = p[L.P.mass] * p[L.P.gravity]

    def view_of(x: np.ndarray) -> np.ndarray:
        view = np.zeros(L.N_STATE)
        view[L.V.q + L.PHI], view[L.V.q + L.THETA], view[L.V.q + L.PSI] = x[0], x[1], yaw
        view[L.V.dq : L.V.dq + 3] = v
        return view

    def residual(x: np.ndarray) -> np.ndarray:
        u = np.array([x[2] * hover, 0.0, 0.0, 0.0])
        return view_derivative(plant, p, view_of(x), u)[6:9]

    sol = least_squares(residual, np.array([0.0, 0.0, 1.0]), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    speed = ", ".join(f"{x:g}" for x in v)
    if not sol.success or np.max(np.abs(sol.fun)) > 1e-9 or sol.x[2] <= 0.0:
        raise ConfigError("velocity", f"no trim at velocity ({speed}) m/s: the residual "
                          f"acceleration stays {np.max(np.abs(sol.fun)):.3g} m/s^2")
    if max(abs(sol.x[0]), abs(sol.x[1])) >= 1.4:
        raise ConfigError("velocity", f"the trim at velocity ({speed}) m/s needs a tilt of "
                          f"{math.degrees(max(abs(sol.x[0]), abs(sol.x[1]))):.1f} degrees, beyond "
                          "the 80 degrees a linearisation at hover-like flight covers")
    return Trim(view_of(sol.x), np.array([sol.x[2] * hover, 0.0, 0.0, 0.0]))


def _checked_trim(plant: str, p: np.ndarray, at: Trim) -> Trim:
    """A user's Trim: the right shapes, finite, and an equilibrium (accelerations < 1e-6)."""
    view = np.asarray(at.view, dtype=float)
    u = np.asarray(at.u, dtype=float)
    if view.shape != (L.N_STATE,) or u.shape != (4,) or not (np.all(np.isfinite(view))
                                                             and np.all(np.isfinite(u))):
        raise ConfigError("at", f"a Trim holds a finite view ({L.N_STATE}) and input (4)")
    view = view.copy()
    view[L.V.q + L.PSI] = math.remainder(view[L.V.q + L.PSI], 2.0 * math.pi)
    acc = np.max(np.abs(view_derivative(plant, p, view, u)[L.V.dq:]))
    if not acc < 1e-6:
        raise ConfigError("at", f"the Trim is not an equilibrium: its accelerations reach "
                          f"{acc:.3g} (m/s^2, rad/s^2); trim() finds one")
    return Trim(view, u)


def jacobians(plant: str, p: np.ndarray, at: Trim) -> tuple[np.ndarray, np.ndarray]:
    """A = dF/dview, B = dF/du at the trim, by central differences."""
    a = np.zeros((L.N_STATE, L.N_STATE))
    b = np.zeros((L.N_STATE, 4))
    for i in range(L.N_STATE):
        h = STEP * max(1.0, abs(at.view[i]))
        dv = np.zeros(L.N_STATE)
        dv[i] = h
        a[:, i] = (view_derivative(plant, p, at.view + dv, at.u)
                   - view_derivative(plant, p, at.view - dv, at.u)) / (2 * h)
    scale = np.array([p[L.P.mass] * p[L.P.gravity]] + [p[L.P.mass] * p[L.P.gravity]
                                                        * p[L.P.arm]] * 3)
    for i in range(4):
        h = STEP * scale[i]
        du = np.zeros(4)
        du[i] = h
        b[:, i] = (view_derivative(plant, p, at.view, at.u + du)
                   - view_derivative(plant, p, at.view, at.u - du)) / (2 * h)
    return a, b


def linearize(vehicle: Vehicle | str | np.ndarray, plant: str = "chapter",
              at: Trim | str | dict[str, Any] = "hover") -> Any:
    """The plant linearised at `at` ("hover", a Trim, or trim()'s keywords as a dict such as
    {"velocity": (2, 0, 0), "yaw": 0.3}) as a `control.StateSpace` with named states (the Euler
    view), inputs (u_m..u_psi, deviations from the trim input) and outputs (the states)."""
    import control

    _check_plant(plant)
    p = _params(vehicle)
    if isinstance(at, str):
        if at != "hover":
            raise ConfigError("at", f"expected 'hover', a Trim or trim() keywords, got '{at}'")
        at = trim(p, plant)
    elif isinstance(at, dict):
        unknown = sorted(set(at) - {"velocity", "yaw"})
        if unknown:
            raise ConfigError("at", f"unknown trim keys {unknown}; expected velocity, yaw")
        at = trim(p, plant, **at)
    elif isinstance(at, Trim):
        at = _checked_trim(plant, p, at)
    else:
        raise ConfigError("at", f"expected 'hover', a Trim or a dict, got {type(at).__name__}")
    a, b = jacobians(plant, p, at)
    return control.ss(a, b, np.eye(L.N_STATE), np.zeros((L.N_STATE, 4)),
                      states=list(L.STATE_NAMES), inputs=list(L.INPUT_NAMES),
                      outputs=list(L.STATE_NAMES), name=f"quadrobust_{plant}")


def to_time_response(result: Any) -> Any:
    """A run (engine.result.Result) as `control.TimeResponseData`: time, the Euler view as the
    outputs and states, and the applied inputs (u_m..u_psi)."""
    import control

    from quadrobust.engine.result import Result

    if not isinstance(result, Result):
        raise TypeError(f"to_time_response takes a Result of quadrobust.simulate, got "
                        f"{type(result).__name__}")
    t = result["t"]
    states = np.vstack([result[n] for n in L.STATE_NAMES])
    inputs = np.vstack([result[n] for n in L.INPUT_NAMES])
    return control.TimeResponseData(
        t, states, states, inputs, output_labels=list(L.STATE_NAMES),
        state_labels=list(L.STATE_NAMES), input_labels=list(L.INPUT_NAMES),
        title=f"{result.controller} on {result.scenario}", sysname=result.controller)
