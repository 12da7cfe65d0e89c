"""The lane batch from Python: which batches it flies, the packing of runs into blocks of W
lanes (quadrobust/lanes.py), the kernel call (engine/lane_kernel.py) and the results.

`lane_refusal(setup, runs)` says why a batch cannot fly in lanes (None when it can): a
controller or plant without a lane form (a plugin's, say), parts the lane kernel does not have
yet (a user's measurement model), or sizes beyond the block's rows (a controller's gains or
memory, a plant's state). A plant or a controller may keep some runs in blocks of their own
(Plant.lane_group: the chapter plant's runs with and without motor dynamics;
Controller.lane_group: SMC's and PIDSMC's switching kinds); `block_order` then sorts the runs
into such blocks and the results go back to each run's place. The sensor model's
reading ring is a buffer beside each block, as long as the batch's longest latency needs, so
every latency a scenario or study may set flies in lanes; so is a scheduled controller's
schedule (the open-loop player's inputs, `schedules`: each distinct one once, the lanes'
memory holding its number and the sample's row). Logs are written by the lane
kernel too (every log_every samples, lane by lane). engine/simulate.py: run_prepared then
flies the per-vehicle batch and the result says which engine flew it and why
(BatchResult.engine).
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from typing import Any

import numba
import numpy as np

from quadrobust.engine import lane_kernel as K
from quadrobust.engine import layout as E
from quadrobust.engine.lane_spans import LaneFlight, span_bounds
from quadrobust.engine.prepared import BatchSetup, RunArrays
from quadrobust.errors import PartError
from quadrobust.lanes import W
from quadrobust.model import layout as L
from quadrobust.model.lane_block import (
    LANE_ADVANCE_SIGNATURE,
    LANE_ROTORS,
    LANE_STEP_SIGNATURE,
    MAX_GAINS,
    MAX_MEMORY,
    MAX_STATE,
    MAX_WORK,
    OWN_STATE,
    B,
)
from quadrobust.model.parts import HELD, Plant
from quadrobust.model.sensing import SENSOR_STATE
from quadrobust.model.weather import WX

H = HELD.at
LANE_ENGINE = f"lanes (W = {W})"
# what the float32 lane batch covers: the parts whose float32 twins the tests fly
# (tests/test_precision.py); other batches fly in float64
FLOAT32_CONTROLLERS = ("bsc", "smc", "pidsmc")
FLOAT32_PLANTS = ("chapter",)
# samples a float32 run may have: its metric sums add one float32 term per sample, so their
# rounding grows about n 2^-25 relative (1.2e-3 measured at 80 s, 2.4e-3 bound), 3 % here
FLOAT32_MAX_SAMPLES = 2**20


def lane_refusal(setup: BatchSetup, runs: RunArrays, tableau: np.ndarray) -> str | None:
    """Why this batch cannot fly in the lane kernel, or None when it can."""
    ctrl, plant, comp = setup.controller, setup.plant, setup.comp
    if ctrl.step_lanes is None:
        return f"controller '{ctrl.name}' has no lane form"
    if plant.advance_lanes is None or plant.lanes_cover is None:
        return f"plant '{plant.name}' has no lane form"
    why = plant.lanes_cover(runs.plants, tableau)
    if why is not None:
        return f"plant '{plant.name}': {why}"
    if setup.sensing.name not in ("perfect", "sensors"):
        return f"measurement model '{setup.sensing.name}' has no lane form"
    columns = ctrl.schedule_columns  # its memory checked by run_prepared (schedule_problem)
    lane_memory = 1 + columns if columns else runs.memory.shape[1]
    if runs.gains.shape[1] > MAX_GAINS or lane_memory > MAX_MEMORY:
        return f"controller '{ctrl.name}': gains or memory beyond a lane block's rows"
    if lane_state_size(plant, runs.x0.shape[1]) > MAX_STATE or \
            plant.work_size(comp.tableau.b.size) > MAX_WORK:
        return f"plant '{plant.name}': state or scratch beyond a lane block's rows"
    if plant.view_is_state and plant.state.at.rotors != LANE_ROTORS:
        return (f"plant '{plant.name}': the lane kernel reads the Euler view and the rotor speeds "
                f"at rows 0 and {LANE_ROTORS} of the state")
    return None


def float32_refusal(setup: BatchSetup, runs: RunArrays, tableau: np.ndarray) -> str | None:
    """Why this batch cannot fly in float32 (engine/precision.py), or None when it can."""
    why = lane_refusal(setup, runs, tableau)
    if why is not None:
        return f"float32 flies in the lane batch only, and {why}"
    ctrl, plant = setup.controller.name, setup.plant.name
    if ctrl not in FLOAT32_CONTROLLERS:
        return (f"controller '{ctrl}' has no float32 lane form (float32 covers "
                f"{', '.join(FLOAT32_CONTROLLERS)})")
    if plant not in FLOAT32_PLANTS:
        return (f"plant '{plant}' has no float32 lane form (float32 covers "
                f"{', '.join(FLOAT32_PLANTS)})")
    if np.any(runs.plants[:, L.P.lag_on] != 0.0):
        return "float32 covers the chapter plant without motor dynamics"
    if setup.sensing.name != "perfect":
        return "float32 covers perfect sensing only"
    if np.any(runs.weather[:, WX.turbulence_on] != 0.0):
        return "float32 covers mean wind and gusts, not turbulence"
    if setup.comp.n_steps >= FLOAT32_MAX_SAMPLES:  # the sums' drift; counts stay exact too
        return (f"float32 flies runs of fewer than {FLOAT32_MAX_SAMPLES} samples (its metric "
                f"sums would drift by more than 3 %), and this run has {setup.comp.n_steps}")
    return None


def lane_state_size(plant: Plant, n_state: int) -> int:
    """Rows of a plant's lane state (model/lane_block.py): its state where the state is the
    Euler view followed by the rotor speeds, else the view, the rotor speeds and the state."""
    return n_state if plant.view_is_state else OWN_STATE + n_state


def lane_states(plant: Plant, x0: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The runs' lane states (n, lane_state_size): the Euler view of each run's start from the
    plant's own observe (as a single run starts), its rotor speeds, then its state."""
    if plant.view_is_state:
        return x0
    rows = np.zeros((x0.shape[0], lane_state_size(plant, x0.shape[1])))
    for i in range(x0.shape[0]):
        plant.observe(x0[i], p[i], rows[i, : L.N_STATE])
    at = plant.state.at.rotors
    rows[:, LANE_ROTORS : LANE_ROTORS + 4] = x0[:, at : at + 4]
    rows[:, OWN_STATE:] = x0
    return rows


def lane_log_index(plant: Plant) -> np.ndarray:
    """The plant's logged state entries as rows of its lane state."""
    return plant.log_index + (0 if plant.view_is_state else OWN_STATE)


def pack_blocks(plant: Plant, runs: RunArrays) -> tuple[np.ndarray, np.ndarray]:
    """The runs as blocks (n_blocks, ROWS * W) and the blocks' reading rings (n_blocks,
    ring * W: the "sensors" model's state after SENSOR_STATE, quantity-major like a block; no
    entries without it); the last block padded with copies of the last run (their results
    are dropped)."""
    n = runs.n
    n_blocks = -(-n // W)
    full = n // W  # blocks without padding

    def put(dst: np.ndarray, a: np.ndarray) -> None:
        """(n, m) runs into dst (n_blocks, m, W), a view of the blocks: no copy of `a` on the
        way (a long reading ring is most of a batch's memory)."""
        dst[:full] = a[: full * W].reshape(full, W, a.shape[1]).transpose(0, 2, 1)
        if full < n_blocks:
            last = a[full * W :]
            dst[full, :, : last.shape[0]] = last.T
            dst[full, :, last.shape[0] :] = a[-1][:, None]

    blocks = np.zeros((n_blocks, K.ROWS, W))
    states = lane_states(plant, runs.x0, runs.plants)
    put(blocks[:, B.state : B.state + states.shape[1]], states)
    put(blocks[:, B.plant : B.plant + L.N_PARAMS], runs.plants)
    put(blocks[:, B.nominal : B.nominal + L.N_PARAMS], runs.nominals)
    put(blocks[:, B.gains : B.gains + runs.gains.shape[1]], runs.gains)
    put(blocks[:, B.memory : B.memory + runs.memory.shape[1]], runs.memory)
    put(blocks[:, B.held + H.dist_scale : B.held + H.dist_scale + 6], runs.dist_scale)
    put(blocks[:, B.weather : B.weather + runs.weather.shape[1]], runs.weather)
    # the "sensors" model's parameters and state (no state for perfect sensing)
    put(blocks[:, B.sensors : B.sensors + runs.sensors.shape[1]], runs.sensors)
    head = min(runs.sensing_state.shape[1], SENSOR_STATE.size)
    put(blocks[:, B.sensing : B.sensing + head], runs.sensing_state[:, :head])
    ring = runs.sensing_state.shape[1] - head
    rings = np.zeros((n_blocks, ring * W))
    put(rings.reshape(n_blocks, ring, W), runs.sensing_state[:, head:])
    return blocks.reshape(n_blocks, K.ROWS * W), rings


def schedule_problem(ctrl_name: str, columns: int, memory: np.ndarray, n_samples: int
                     ) -> str | None:
    """What is wrong with a scheduled controller's memory (control/contract.py:
    schedule_columns) for a run of n_samples samples, or None: each run's count must be 0 and
    its schedule a row of `columns` entries per sample. A memory built by hand could be
    neither, and a single run's step reads the row its count points at, unchecked."""
    if memory.shape[1] != 1 + columns * n_samples:
        return (f"controller '{ctrl_name}': a memory of {memory.shape[1]} entries is not its "
                f"count and a schedule of {columns} entries per sample over the run's "
                f"{n_samples} samples ({1 + columns * n_samples} entries)")
    late = np.flatnonzero(memory[:, 0] != 0.0)
    if late.size:
        return (f"controller '{ctrl_name}': a schedule's count (memory[0]) must start at 0, "
                f"run {int(late[0])} starts at {float(memory[late[0], 0])!r}")
    return None


def schedules(columns: int, memory: np.ndarray, n_samples: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """A scheduled controller's runs (control/contract.py: schedule_columns; memory (n, 1 +
    columns x n_samples), schedule_problem None) as the lane batch holds them: the batch's
    distinct schedules (S, n_samples, columns), each once, and each run's lane memory (n, 1 +
    columns): the number of its schedule, then the rows the engine fills with the sample's
    inputs. Schedules are the same where their bits are (a -0.0 stays apart from a 0.0). A run
    is compared whole with the previous run's schedule first (a study's runs share one: one
    pass over them), else looked up by a hash of its whole row and compared whole with the
    schedule of that hash: linear in the runs however many schedules there are."""
    rows = memory[:, 1:].view(np.uint64)  # the bits (each row contiguous)
    by_hash: dict[bytes, list[int]] = {}
    firsts: list[int] = []
    lane_memory = np.zeros((memory.shape[0], 1 + columns))
    number = -1
    for i in range(memory.shape[0]):
        if number < 0 or not np.array_equal(rows[i], rows[firsts[number]]):
            key = hashlib.blake2b(np.ascontiguousarray(rows[i]).data, digest_size=16).digest()
            same = by_hash.setdefault(key, [])
            number = next((j for j in same if np.array_equal(rows[i], rows[firsts[j]])), -1)
            if number < 0:
                number = len(firsts)
                firsts.append(i)
                same.append(number)
        lane_memory[i, 0] = number
    table = memory[firsts, 1:].reshape(len(firsts), n_samples, columns)
    return np.ascontiguousarray(table), lane_memory


def lane_groups(setup: BatchSetup, runs: RunArrays) -> np.ndarray | None:
    """Each run's lane group, numbered 0, 1, ... where the plant or the controller keeps some
    runs apart (Plant.lane_group, Controller.lane_group; runs share a group where both agree);
    None where neither does."""
    keys = [_group_numbers(f"{kind} '{part.name}'", what, part.lane_group, a, runs.n)
            for kind, part, what, a in (("plant", setup.plant, "lane_group(plants)", runs.plants),
                                        ("controller", setup.controller, "lane_group(gains)",
                                         runs.gains))
            if part.lane_group is not None]
    if not keys:
        return None
    return np.unique(np.stack(keys, axis=1), axis=0, return_inverse=True)[1].ravel()


def _group_numbers(who: str, what: str, f: Any, a: np.ndarray, n: int) -> np.ndarray:
    """A part's lane groups numbered 0, 1, ... by equality of its answer's own values (exact in
    its dtype: whole numbers beyond 2^53 that a float64 would merge stay apart). The part gets a
    copy of the runs' rows, so that a function that writes into them cannot change the flight;
    an exception inside it is named with the part."""
    try:
        answer = f(a.copy())
    except Exception as exc:
        raise PartError(f"{who}: {what} raised {type(exc).__name__}: {exc}") from exc
    return np.unique(checked_groups(who, what, answer, n), return_inverse=True)[1].ravel()


def block_order(setup: BatchSetup, runs: RunArrays) -> np.ndarray | None:
    """Which run each lane flies, where runs of more than one lane group share the batch: each
    group's runs in batch order in blocks of their own, its last block padded with copies of
    its last run; None where one group holds every run (blocks then hold the runs in order)."""
    return _grouped_order(lane_groups(setup, runs))


def _grouped_order(group: np.ndarray | None) -> np.ndarray | None:
    if group is None or group.size == 0 or int(group.max()) == 0:
        return None
    order = []
    for g in range(int(group.max()) + 1):  # the inverse of np.unique numbers them 0, 1, ...
        index = np.flatnonzero(group == g)
        order += [index, np.repeat(index[-1], -index.size % W)]
    return np.concatenate(order)


def checked_groups(who: str, what: str, groups: object, n: int) -> np.ndarray:
    """A part's lane_group answer as it is, where it is (n,) finite whole numbers (integers,
    booleans or whole floats), else a PartError that names the part: a plugin's function may
    return anything (the engine checks a part's other outputs the same way,
    control/contract.py: check_vector)."""
    # a subclass's plain data (a masked array's, under its mask too)
    g = np.asarray(groups) if isinstance(groups, np.ndarray) else None
    if g is None:
        got = f"got {type(groups).__name__}"
    elif g.shape != (n,) or g.dtype.kind not in "biuf":
        got = f"got shape {g.shape}, dtype {g.dtype}"
    elif not np.all(np.isfinite(g) & (g == np.round(g))):
        got = "got a value that is not a finite whole number"
    else:
        return g
    raise PartError(f"{who}: {what} must return a NumPy array of {n} whole numbers, one per "
                    f"run; {got}")


def unpack_results(lanes: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """status (n, N_STATUS) and accumulators (n, N_ACCUMULATORS) of lanes' rows (n, ROWS)."""
    eng = lanes[:, K._E :]
    status = np.zeros((lanes.shape[0], E.N_STATUS))
    status[:, 0] = eng[:, K.R.code]
    status[:, 1] = eng[:, K.R.k_stop]
    status[:, 2] = eng[:, K.R.k_stop] * dt
    status[:, 3] = eng[:, K.R.rows]
    acc = np.ascontiguousarray(eng[:, K.R.acc_final : K.R.acc_final + E.N_ACCUMULATORS])
    return status, acc


def _kernels(setup: BatchSetup, float32: bool) -> tuple[Any, Any, Any]:
    """(batch kernel, lane step, lane plant), compiled here, not at import (a session that
    flies no lane batch compiles no lane form; from the cache after the first time); a
    plugin's given its signature is compiled already. float32: their twins."""
    step, advance = setup.controller.step_lanes, setup.plant.advance_lanes
    step.compile(LANE_STEP_SIGNATURE)
    advance.compile(LANE_ADVANCE_SIGNATURE)
    if not float32:
        return K.simulate_blocks, step, advance
    from quadrobust.engine.precision import signature32, twin32

    step, advance = twin32(step), twin32(advance)
    step.compile(signature32(LANE_STEP_SIGNATURE))
    advance.compile(signature32(LANE_ADVANCE_SIGNATURE))
    return twin32(K.simulate_blocks), step, advance


def fly_lanes(setup: BatchSetup, runs: RunArrays, tableau: np.ndarray, rows: int,
              threads: int | None = None, float32: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fly a batch that lane_refusal accepts: (status, accumulators, logs of `rows` rows) as
    the per-vehicle batch returns them, bit for bit. The blocks fly in spans and are packed
    again between spans where many lanes have stopped (engine/lane_spans.py). float32 (a
    batch float32_refusal accepts): the blocks, the scenario's arrays and the arithmetic in
    float32 (engine/precision.py), the results returned as float64."""
    comp = setup.comp
    real_t = np.float32 if float32 else np.float64
    columns = setup.controller.schedule_columns
    table = np.zeros((1, 1, 1))  # no schedule
    if columns:  # each distinct schedule once, the lanes' memory small (before any copy)
        table, lane_memory = schedules(columns, runs.memory, comp.reference.shape[0])
        runs = replace(runs, memory=lane_memory)
    group = lane_groups(setup, runs)
    order = _grouped_order(group)
    flown = runs if order is None else runs.take(order)  # a copy only where groups mix
    blocks, rings = pack_blocks(setup.plant, flown)
    if float32:
        blocks, rings = blocks.astype(real_t), rings.astype(real_t)
    n_lanes = blocks.shape[0] * W
    # each run's first lane (the others, and the padding of the last block, are copies)
    lane_of = np.arange(runs.n) if order is None else np.unique(order, return_index=True)[1]
    real = np.zeros(n_lanes, dtype=bool)
    real[lane_of] = True
    lane_group = np.zeros(n_lanes, dtype=np.int64)
    if order is not None:
        lane_group[:] = group[order]
    flight = LaneFlight(blocks, rings, real, lane_group)
    # the padding lanes' rows too (their logs are dropped with their results)
    logs = np.zeros((n_lanes, rows, len(setup.columns) if rows else 0), real_t)
    tilt_limit = np.inf if setup.plant.all_attitudes else 0.5 * np.pi
    kernel, step, advance = _kernels(setup, float32)
    ref, dstages, dsamples, wind, tab, table = (
        a.astype(real_t, copy=False) for a in (comp.reference, comp.disturbance_stages,
                                               comp.disturbance_samples, comp.weather.wind,
                                               tableau, table))
    sensed = setup.sensing.name == "sensors"
    # the reading ring's length, one for the batch (engine/simulate.py: sensing_state)
    cap = (flown.sensing_state.shape[1] - SENSOR_STATE.size) // L.N_STATE if sensed else 1
    turbulent = int(np.any(flown.weather[:, WX.turbulence_on] != 0.0))
    old = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(threads)
    try:
        spans = span_bounds(comp.reference.shape[0])
        for i, (k_from, k_to) in enumerate(spans):
            kernel(step, advance, flight.blocks, flight.rings, table, columns, ref, dstages,
                   dsamples, wind, int(comp.weather.wind_on), comp.control_period,
                   comp.substeps, tab, comp.max_position, comp.max_speed, tilt_limit, logs,
                   flight.lane_runs, max(setup.log_every, 1), lane_log_index(setup.plant),
                   int(sensed), cap, turbulent, k_from, k_to)
            if i + 1 < len(spans):
                flight.repack_if_worth_it()
            if flight.blocks.shape[0] == 0:  # every lane has stopped
                break
    finally:
        numba.set_num_threads(old)
    status, acc = unpack_results(flight.lane_rows()[lane_of].astype(np.float64),
                                 comp.control_period)
    if order is not None and rows:  # in place: a second copy of the logs could pass
        gather_rows_in_place(logs, lane_of)  # check_log_size's bound
    return status, acc, logs[: runs.n].astype(np.float64, copy=False)


def gather_rows_in_place(a: np.ndarray, source: np.ndarray) -> None:
    """a[i] = a[source[i]] (as before the call) for every i < source.size, in place, one row of
    scratch: the sources (distinct) complete to a permutation of a's rows, applied cycle by
    cycle. NumPy has no in-place permutation; a[source] would copy all of a."""
    n = a.shape[0]
    perm = np.empty(n, dtype=np.int64)
    perm[: source.size] = source
    perm[source.size :] = np.setdiff1d(np.arange(n), source)  # where the rest goes: any order
    done = np.zeros(n, dtype=bool)
    for start in range(n):
        if done[start] or perm[start] == start:
            continue
        held = a[start].copy()
        j = start
        while perm[j] != start:
            a[j] = a[perm[j]]
            done[j] = True
            j = perm[j]
        a[j] = held
        done[j] = True
