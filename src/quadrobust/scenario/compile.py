"""A scenario compiled onto the time grid: the arrays the engine indexes (design.md, step 2).

References and their exact first and second derivatives are evaluated once on the control
samples t_k = k*Ts (k = 0..N); the disturbances on every integrator stage time. The engine only
indexes these arrays: no expression is evaluated per step.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from quadrobust.errors import ConfigError, ExpressionError
from quadrobust.model import layout as L
from quadrobust.model.tableau import TABLEAUX, Tableau
from quadrobust.scenario import expr as ex
from quadrobust.scenario.compile_weather import CompiledWeather, compile_weather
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
    weather: CompiledWeather  # [wind] and [sensors] (scenario/compile_weather.py)

    @property
    def n_steps(self) -> int:
        return self.t.size - 1


def piece_index(pieces: list[Piece], t_select: np.ndarray, dt: float) -> np.ndarray:
    """Index of the piece that holds at each time: pieces cover [previous until, until)."""
    untils = np.array([p.until_value for p in pieces])
    return np.searchsorted(untils, t_select + SNAP * dt, side="right")


def piece_groups(pieces: list[Piece], t_select: np.ndarray, dt: float
                 ) -> list[tuple[int, slice | np.ndarray]]:
    """The samples of each piece that holds somewhere, as positions in t_select.ravel(), in
    ascending order (the order a boolean mask takes them in).

    piece_index is monotone in time, so on a time grid each piece's samples are one run: a
    searchsorted over the indices finds all runs at once, pieces x samples work becoming
    samples + pieces x log(samples). Times in no order are grouped by a stable sort instead.
    """
    idx = piece_index(pieces, t_select, dt).reshape(-1)
    if idx.size > 1 and not np.all(idx[1:] >= idx[:-1]):
        order = np.argsort(idx, kind="stable")  # stable: ascending positions within a piece
        bounds = np.searchsorted(idx[order], np.arange(len(pieces) + 1), side="left")
        return [(i, order[lo:hi]) for i, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:],
                                                                    strict=True)) if hi > lo]
    # index len(pieces) (after the last 'until') belongs to no piece and stays 0, as before
    bounds = np.searchsorted(idx, np.arange(len(pieces) + 1), side="left")
    return [(i, slice(int(lo), int(hi))) for i, (lo, hi) in
            enumerate(zip(bounds[:-1], bounds[1:], strict=True)) if hi > lo]


def derivatives(node: ex.Node, order: int) -> list[ex.Node]:
    """The node and its derivatives up to `order` (each refused above ex.MAX_DERIVED_NODES)."""
    out = [node]
    for _ in range(order):
        out.append(ex.diff(out[-1]))
    return out


def evaluate_pieces(pieces: list[Piece], t_eval: np.ndarray, t_select: np.ndarray, dt: float,
                    order: int = 0) -> np.ndarray:
    """The `order`-th derivative (0, 1, 2) of a piecewise signal at t_eval, each value taken
    from the piece that holds at t_select (one-sided at the joins)."""
    return evaluate_pieces_orders(pieces, t_eval, t_select, dt, (order,))[0]


def evaluate_pieces_orders(pieces: list[Piece], t_eval: np.ndarray, t_select: np.ndarray,
                           dt: float, orders: tuple[int, ...],
                           derived: list[list[ex.Node]] | None = None) -> list[np.ndarray]:
    """evaluate_pieces for several orders at once: a signal and its derivatives share most of
    their subexpressions, which ex.evaluate_all computes once. `derived[i]` may give piece i's
    derivatives (up to max(orders)) computed already."""
    outs = [np.zeros(t_eval.shape) for _ in orders]
    flat_eval = t_eval.reshape(-1)
    flats = [out.reshape(-1) for out in outs]  # views: writing them fills outs
    for i, where in piece_groups(pieces, t_select, dt):
        nodes = derived[i] if derived is not None else derivatives(pieces[i].node, max(orders))
        values = ex.evaluate_all([nodes[k] for k in orders], flat_eval[where])
        for flat, v in zip(flats, values, strict=True):
            flat[where] = v
    return outs


def _disturbance(loaded: LoadedScenario, ch: str, t_eval: np.ndarray, t_select: np.ndarray,
                 dt: float, derived: list[list[ex.Node]] | None = None) -> np.ndarray:
    dist = loaded.config.disturbance
    pieces = getattr(dist, ch)
    values = evaluate_pieces_orders(pieces, t_eval, t_select, dt, (0,), derived)[0]
    if dist.defined_until is not None:
        beyond = t_select + SNAP * dt >= dist.defined_until
        if dist.beyond == "zero":
            values[beyond] = 0.0
        else:  # hold the value at defined_until, taken from the piece that ends there (E38)
            tu = np.array([dist.defined_until])
            held = evaluate_pieces_orders(pieces, tu, tu - 2 * SNAP * dt - 1e-12, dt, (0,),
                                          derived)[0]
            values[beyond] = held[0]
    return values


# Cap on the expression work of one scenario, in node-samples: each distinct subexpression
# (ex.size, derivatives included) costs one array operation per sample it is evaluated at.
# NumPy does one in 1-3 ns (sin and cos 13-25 ns, up to ~70 ns at huge arguments), so 1e10 is
# some 10-30 s of typical work: the order of the engine's own time on the largest grid that
# MAX_SAMPLES admits (~3 us per step x 5e7 steps), and far above any real scenario (the built-in
# ones need ~5e6; an hour at 1 ms with RK4 and expressions of ~30 parts about 4e9).
MAX_EXPRESSION_WORK = 10_000_000_000


def derive_pieces(loaded: LoadedScenario) -> dict[tuple[str, str], list[list[ex.Node]]]:
    """Every piece's expression with the derivatives the compiler needs (references to the
    second), keyed by (group, channel); an expression whose derivative is too large is refused
    here, naming its key."""
    out: dict[tuple[str, str], list[list[ex.Node]]] = {}
    for group, channels, order in (("reference", L.REF_CHANNELS, 2),
                                   ("disturbance", L.CHANNELS, 0), ("wind.mean", "xyz", 0)):
        sig = loaded.config.wind.mean if group == "wind.mean" else getattr(loaded.config, group)
        for ch in channels:
            lists = []
            for i, p in enumerate(getattr(sig, ch)):
                try:
                    lists.append(derivatives(p.node, order))
                except ExpressionError as exc:
                    raise ConfigError(loaded.source, str(exc), key=f"{group}.{ch}[{i}].expr") from None
            out[(group, ch)] = lists
    return out


def check_work(loaded: LoadedScenario, derived: dict[tuple[str, str], list[list[ex.Node]]],
               n: int, stages: int) -> None:
    """Refuse, before allocating, a scenario whose expressions would cost more than
    MAX_EXPRESSION_WORK node-samples. Each channel is charged its largest piece at every
    sample (a bound: the pieces split the samples between them)."""
    samples = {"reference": n + 1, "disturbance": n * stages + n + 1,  # stage and sample times
               "wind.mean": n + 1}
    work = 0
    worst = ("", "", 0)
    for (group, ch), lists in derived.items():
        biggest = max(ex.size(*nodes) for nodes in lists)
        w = samples[group] * biggest
        work += w
        if w > worst[2]:
            worst = (group, ch, w)
    if work > MAX_EXPRESSION_WORK:
        group, ch, _ = worst
        raise ConfigError(
            loaded.source, f"evaluating the expressions would cost {work:.3g} node-samples "
            f"(samples and stage times x distinct parts of each expression and its derivatives, "
            f"summed over the channels), more than the {MAX_EXPRESSION_WORK:.0e} allowed; the "
            f"largest share is {group}.{ch}: reduce simulation.duration or simulation.substeps, "
            "raise simulation.control_period, or simplify the expressions",
            key="simulation")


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
    derived = derive_pieces(loaded)
    check_work(loaded, derived, n, stages)
    check_memory(8 * (n + 1) * (12 + 6 + 6 * stages), loaded.source,
                 "simulation", f"the scenario's arrays ({n} steps x {stages} stages)")
    t = np.arange(n + 1, dtype=np.float64) * dt
    ref = np.zeros((n + 1, L.N_REF))
    for j, ch in enumerate(L.REF_CHANNELS):
        pieces = getattr(cfg.reference, ch)
        values = evaluate_pieces_orders(pieces, t, t, dt, (0, 1, 2), derived[("reference", ch)])
        for order, first in enumerate((L.R.r, L.R.dr, L.R.ddr)):  # r, r', r'' (model/layout.py)
            ref[:, first + j] = values[order]
    # stage times: t_k + (i + c_s) h for sub-step i, h = dt/substeps; the piece is chosen by the
    # sub-step's start time, so a switch on a step boundary acts from that step on (spec §3.5).
    h = dt / sim.substeps
    sub_start = t[:-1, None] + h * np.arange(sim.substeps)[None, :]  # (N, substeps)
    stage_t = (sub_start[:, :, None] + h * tab.c[None, None, :]).reshape(n, -1)
    stage_sel = np.repeat(sub_start, tab.c.size, axis=1)
    dstages = np.zeros((n, stage_t.shape[1], 6))
    dsamples = np.zeros((n + 1, 6))
    for j, ch in enumerate(L.CHANNELS):
        dstages[:, :, j] = _disturbance(loaded, ch, stage_t, stage_sel, dt,
                                        derived[("disturbance", ch)])
        dsamples[:, j] = _disturbance(loaded, ch, t, t, dt, derived[("disturbance", ch)])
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
        max_speed=sim.max_speed, weather=compile_weather(loaded, t, ref),
    )
