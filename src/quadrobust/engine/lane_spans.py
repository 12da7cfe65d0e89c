"""A lane batch flown in spans of samples, its blocks packed again between spans.

A block flies until its last lane stops (engine/lane_kernel.py): a vector instruction has no
way to skip one lane, so a lane that diverged at 5 s of an 80 s run costs its block's time to
the end. In a study where many runs diverge (large uncertainty, long latencies), that is most
of the work. `LaneFlight` flies the blocks over spans of samples (the kernel's k_from, k_to)
and, after a span where enough lanes have stopped that the lanes still flying fit in at most
REPACK_AT of the blocks, moves every lane's rows to a per-lane store and packs the flying
lanes into fewer blocks, each lane group in blocks of its own (engine/lanes.py:
lane_groups: a plant's lane form may read one lane's rows for its whole block). A lane's
arithmetic does not depend on its block's other lanes or its place in the block, so the
results are the same bits however the lanes are packed (tests/test_lane_spans.py).
"""

from __future__ import annotations

import numpy as np

from quadrobust.engine import lane_kernel as K
from quadrobust.lanes import W

SPANS = 16  # spans a flight has at most
MIN_SPAN = 250  # samples a span has at least (a short flight is one span or a few)
REPACK_AT = 0.9  # pack again where the flying lanes fit in this share of the blocks or less


def span_bounds(n_samples: int) -> list[tuple[int, int]]:
    """(k_from, k_to) of each span over the samples 0 .. n_samples - 1."""
    span = max(MIN_SPAN, -(-n_samples // SPANS))
    return [(k, min(k + span, n_samples)) for k in range(0, n_samples, span)]


class LaneFlight:
    """The blocks (n_blocks, ROWS W) and reading rings (n_blocks, ring W) of a lane batch;
    lane_runs (n_blocks, W): the flown lane each slot holds (its log rows are
    logs[lane_runs]); real (n_blocks, W): whether a slot's results count (false for the padding
    copies that fill a group's last block). `group` (n_lanes,): each flown lane's lane group."""

    def __init__(self, blocks: np.ndarray, rings: np.ndarray, real: np.ndarray,
                 group: np.ndarray) -> None:
        self.blocks, self.rings = blocks, rings
        self.n_lanes = blocks.shape[0] * W
        self.lane_runs = np.arange(self.n_lanes, dtype=np.int64).reshape(-1, W)
        self.real = real.reshape(-1, W)
        self.group = group
        self.store: np.ndarray | None = None  # (n_lanes, ROWS) once packed again
        self.ring_store: np.ndarray | None = None
        self.repacks = 0

    def _slots(self, a: np.ndarray, rows: int) -> np.ndarray:
        """(n_blocks, W, rows): each slot's rows (a view)."""
        return a.reshape(a.shape[0], rows, W).transpose(0, 2, 1)

    def _save(self) -> None:
        """Every real slot's rows into the per-lane store."""
        if self.store is None:
            self.store = np.zeros((self.n_lanes, K.ROWS), self.blocks.dtype)
            self.ring_store = np.zeros((self.n_lanes, self.rings.shape[1] // W),
                                       self.rings.dtype)
        ids = self.lane_runs[self.real]
        self.store[ids] = self._slots(self.blocks, K.ROWS)[self.real]
        self.ring_store[ids] = self._slots(self.rings, self.ring_store.shape[1])[self.real]

    def flying(self) -> np.ndarray:
        """The flown lanes still flying (real slots whose lane is active)."""
        active = self.blocks.reshape(-1, K.ROWS, W)[:, K._E + K.R.active, :] != 0.0
        return self.lane_runs[active & self.real]

    def repack_if_worth_it(self) -> None:
        """Pack the flying lanes into fewer blocks where they fit in REPACK_AT of them."""
        ids = self.flying()
        per_group = [np.sort(ids[self.group[ids] == g]) for g in np.unique(self.group[ids])]
        needed = sum(-(-g.size // W) for g in per_group)
        if needed > REPACK_AT * self.blocks.shape[0]:
            return
        self._save()
        slots, real = [], []
        for g in per_group:
            pad = -g.size % W
            slots += [g, np.repeat(g[-1:], pad)]
            real += [np.ones(g.size, bool), np.zeros(pad, bool)]
        lane_runs = np.concatenate(slots).reshape(-1, W) if slots else \
            np.zeros((0, W), np.int64)
        self.real = np.concatenate(real).reshape(-1, W) if real else np.zeros((0, W), bool)
        self.lane_runs = lane_runs
        n_blocks = lane_runs.shape[0]
        blocks = self.store[lane_runs].transpose(0, 2, 1)  # (n_blocks, ROWS, W)
        blocks[:, K._E + K.R.active, :] = np.where(self.real, 1.0, 0.0)  # padding: no logs
        self.blocks = np.ascontiguousarray(blocks).reshape(n_blocks, K.ROWS * W)
        ring = self.ring_store.shape[1]
        self.rings = np.ascontiguousarray(self.ring_store[lane_runs].transpose(0, 2, 1)) \
            .reshape(n_blocks, ring * W)
        self.repacks += 1

    def lane_rows(self) -> np.ndarray:
        """(n_lanes, ROWS): every flown lane's rows, after the last span."""
        if self.store is None:
            return self._slots(self.blocks, K.ROWS).reshape(-1, K.ROWS)
        self._save()
        return self.store
