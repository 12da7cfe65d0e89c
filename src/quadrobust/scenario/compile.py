"""A scenario compiled onto the time grid: the arrays the engine indexes (design.md, step 2).

References and their exact first and second derivatives are evaluated once on the control
samples t_k = k*Ts (k = 0..N); the disturbances on every integrator stage time. The engine only
indexes these arrays: no expression is evaluated per step.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from quadrobust.engine.tableau import TABLEAUX, Tableau
from quadrobust.errors import ConfigError
from quadrobust.model import layout as L
from quadrobust.scenario import expr as ex
from quadrobust.scenario.config import LoadedScenario, Piece

SNAP = 1e-9  # a join within SNAP*Ts of a sample counts as on the sample


@dataclass(frozen=True)
class CompiledScenario:
    name: str
    control_period: float
    substeps: int
    tableau: Tableau
    t: np.ndarray  # (N+1,) sample times
    reference: np.ndarray  # (N+1, 12): r, dr, ddr of (x, y, z, psi)
    disturbance_stages: np.ndarray  # (N, substeps*stages, 6) at the stage times of each step
    disturbance_samples: np.ndarray  # (N+1, 6) at the sample times
    x0: np.ndarray  # (12,)
    max_position: float
    max_speed: float

    @property
    def n_steps(self) -> int:
        return self.t.size - 1


def piece_index(pieces: list[Piece], t_select: np.ndarray, dt: float) -> np.ndarray:
    """Index of the piece that holds at each time: pieces cover [previous until, until)."""
    untils = np.array([p.until_value for p in pieces])
    return np.searchsorted(untils, t_select + SNAP * dt, side="right")


def evaluate_pieces(pieces: list[Piece], t_eval: np.ndarray, t_select: np.ndarray, dt: float,
                    order: int = 0) -> np.ndarray:
    """The `order`-th derivative (0, 1, 2) of a piecewise signal at t_eval, each value taken
    from the piece that holds at t_select (one-sided at the joins)."""
    idx = piece_index(pieces, t_select, dt)
    out = np.zeros(t_eval.shape)
    for i, p in enumerate(pieces):
        mask = idx == i
        if not mask.any():
            continue
        node = p.node
        for _ in range(order):
            node = ex.diff(node)
        out[mask] = ex.evaluate(node, t_eval[mask])
    return out


def _disturbance(loaded: LoadedScenario, ch: str, t_eval: np.ndarray, t_select: np.ndarray,
                 dt: float) -> np.ndarray:
    dist = loaded.config.disturbance
    pieces = getattr(dist, ch)
    values = evaluate_pieces(pieces, t_eval, t_select, dt)
    if dist.defined_until is not None:
        beyond = t_select + SNAP * dt >= dist.defined_until
        if dist.beyond == "zero":
            values[beyond] = 0.0
        else:  # hold the value at defined_until, taken from the piece that ends there (E38)
            tu = np.array([dist.defined_until])
            held = evaluate_pieces(pieces, tu, tu - 2 * SNAP * dt - 1e-12, dt)
            values[beyond] = held[0]
    return values


def available_memory() -> int:
    """Bytes of physical memory available now (a conservative guess where unknown)."""
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 2 * 1024**3


def check_memory(need: int, source: str, key: str, what: str) -> None:
    """Refuse, before allocating, anything above half the available memory."""
    limit = available_memory() // 2
    if need > limit:
        raise ConfigError(source, f"{what} would need {need / 1024**3:.2f} GiB, more than half "
                          f"the memory available ({limit * 2 / 1024**3:.2f} GiB)", key=key)


def compile_scenario(loaded: LoadedScenario) -> CompiledScenario:
    cfg = loaded.config
    sim = cfg.simulation
    dt = sim.control_period
    n = sim.n_steps
    tab = TABLEAUX[sim.integrator]
    stages = sim.substeps * tab.c.size
    check_memory(8 * (n + 1) * (12 + 6 + 6 * stages), loaded.source,
                 "simulation", f"the scenario's arrays ({n} steps x {stages} stages)")
    t = np.arange(n + 1, dtype=np.float64) * dt
    ref = np.zeros((n + 1, L.N_REF))
    for j, ch in enumerate(L.REF_CHANNELS):
        pieces = getattr(cfg.reference, ch)
        for order in range(3):
            ref[:, 4 * order + j] = evaluate_pieces(pieces, t, t, dt, order)
    # stage times: t_k + (i + c_s) h for sub-step i, h = dt/substeps; the piece is chosen by the
    # sub-step's start time, so a switch on a step boundary acts from that step on (spec §3.5).
    h = dt / sim.substeps
    sub_start = t[:-1, None] + h * np.arange(sim.substeps)[None, :]  # (N, substeps)
    stage_t = (sub_start[:, :, None] + h * tab.c[None, None, :]).reshape(n, -1)
    stage_sel = np.repeat(sub_start, tab.c.size, axis=1)
    dstages = np.zeros((n, stage_t.shape[1], 6))
    dsamples = np.zeros((n + 1, 6))
    for j, ch in enumerate(L.CHANNELS):
        dstages[:, :, j] = _disturbance(loaded, ch, stage_t, stage_sel, dt)
        dsamples[:, j] = _disturbance(loaded, ch, t, t, dt)
    for name, arr in (("reference", ref), ("disturbance", dstages)):
        if not np.all(np.isfinite(arr)):
            k = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ConfigError(loaded.source, f"{name} is not finite at t = {t[k]:.6g} s "
                              "(an expression is undefined there)", key=name)
    init = cfg.initial_state
    x0 = np.array([getattr(init, s) for s in L.STATE_NAMES], dtype=np.float64)
    return CompiledScenario(
        name=loaded.name, control_period=dt, substeps=sim.substeps, tableau=tab, t=t,
        reference=ref, disturbance_stages=np.ascontiguousarray(dstages),
        disturbance_samples=dsamples, x0=x0, max_position=sim.max_position,
        max_speed=sim.max_speed,
    )
