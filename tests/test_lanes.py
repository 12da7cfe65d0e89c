"""Lane views (quadrobust/lanes.py) and the controllers' lane steps: every registered controller
with a lane form gives, on each lane of a block, the bits of its single-run step."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from quadrobust.control.contract import controller_names, get_controller
from quadrobust.lanes import W, lane
from quadrobust.model import layout as L
from quadrobust.model.lane_block import BLOCK, MAX_GAINS, MAX_MEMORY, B
from quadrobust.scenario.compile import compile_scenario
from quadrobust.scenario.config import load_scenario


@njit(cache=False, error_model="numpy", _nrt=False)
def _views(blk, out):
    for l in range(W):
        v = lane(blk, 2, l)
        tail = v[1:]
        out[l] = v[0] + 10.0 * tail[0] + 100.0 * v[3:5][0]
        v[4] = -1.0


def test_a_lane_view_indexes_its_column_and_slices_by_offset():
    blk = np.arange(8.0 * W)
    out = np.zeros(W)
    _views(blk, out)
    col = blk.reshape(8, W)
    expected = np.arange(2 * W, 3 * W) + 10.0 * np.arange(3 * W, 4 * W) + 100.0 * np.arange(5 * W, 6 * W)
    assert np.array_equal(out, expected)
    assert np.all(col[6] == -1.0) and np.all(col[5] == np.arange(5 * W, 6 * W))


LANE_CONTROLLERS = [n for n in controller_names() if get_controller(n).step_lanes is not None]


def test_the_chapter_laws_have_lane_forms():
    assert {"bsc", "smc", "pidsmc"} <= set(LANE_CONTROLLERS)


def _column(blk: np.ndarray, row: int, size: int, l: int) -> np.ndarray:
    return blk.reshape(BLOCK.size, W)[row : row + size, l]


@pytest.mark.parametrize("name", LANE_CONTROLLERS)
def test_lane_step_equals_the_single_step_bit_for_bit_on_every_lane(name):
    ctrl = get_controller(name)
    comp = compile_scenario(load_scenario("scenario1", duration=0.05))
    nominal = load_scenario("scenario1").vehicle.pack()
    rng = np.random.default_rng(7)
    gm = ctrl.default_gains
    gains = ctrl.pack_for(gm, nominal)
    mem0 = ctrl.init_memory(gm, comp.t)
    columns = ctrl.schedule_columns  # a scheduled controller (the open-loop player): its
    # lanes hold the schedule's number and the sample's row, which the engine puts there
    lane_mem0 = np.zeros(1 + columns) if columns else mem0
    assert gains.size <= MAX_GAINS and lane_mem0.size <= MAX_MEMORY
    blk = np.zeros(BLOCK.size * W)
    b = blk.reshape(BLOCK.size, W)
    singles = []
    for l in range(W):  # each lane its own state (a different distance from the reference)
        view = comp.x0 + rng.normal(0.0, 0.3, L.N_STATE)
        mem = mem0.copy()
        b[B.measured : B.measured + L.N_STATE, l] = view
        b[B.memory : B.memory + lane_mem0.size, l] = lane_mem0
        b[B.gains : B.gains + gains.size, l] = gains
        b[B.nominal : B.nominal + nominal.size, l] = nominal
        b[B.omega_r, l] = rng.normal(0.0, 50.0)
        singles.append((view.copy(), mem))
    for k in range(5):
        t = k * comp.control_period
        ref = comp.reference[k]
        b[B.ref : B.ref + L.N_REF, :] = ref[:, None]
        b[B.dist : B.dist + 6, :] = comp.disturbance_samples[k][:, None]
        if columns:  # engine/lane_kernel.py: _schedule_rows
            b[B.memory + 1 : B.memory + 1 + columns, :] = \
                mem0[1 + columns * k : 1 + columns * (k + 1), None]
        ctrl.step_lanes(t, comp.control_period, blk, W)
        for l, (view, mem) in enumerate(singles):
            u, cmd, diag = np.zeros(4), np.zeros(2), np.zeros(64)
            ctrl.step(t, comp.control_period, view, ref, comp.disturbance_samples[k].copy(),
                      b[B.omega_r, l], mem, gains, nominal, u, cmd, diag)
            assert np.array_equal(_column(blk, B.u, 4, l), u), (name, k, l)
            # by the bits: the open-loop player commands no attitude (NaN)
            assert np.array_equal(_column(blk, B.cmd, 2, l).view(np.uint64), cmd.view(np.uint64))
            assert np.array_equal(_column(blk, B.diag, len(ctrl.diagnostics), l),
                                  diag[: len(ctrl.diagnostics)])
            if not columns:
                assert np.array_equal(_column(blk, B.memory, mem.size, l), mem)
