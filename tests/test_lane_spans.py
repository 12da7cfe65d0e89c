"""The lane batch in spans of samples, its blocks packed again between spans where lanes have
stopped (engine/lane_spans.py): the per-vehicle batch's bits however often and however the
lanes are packed, each lane group kept in blocks of its own, logs included."""

from __future__ import annotations

import numpy as np
import pytest
from test_lane_engine import _flown_alike, _lagged, _sensed, _varied, _with_switching

from quadrobust.engine import lane_spans
from quadrobust.engine import layout as E
from quadrobust.engine.simulate import prepare_batch
from quadrobust.lanes import W
from quadrobust.model import layout as L
from quadrobust.model.vehicle import derive
from quadrobust.scenario.config import load_scenario


@pytest.fixture
def flights(monkeypatch):
    """The LaneFlight of every lane batch flown while the test runs, as (blocks before the
    first repacking, blocks after each repacking)."""
    seen: list[list[int]] = []
    init, repack = lane_spans.LaneFlight.__init__, lane_spans.LaneFlight.repack_if_worth_it

    def track_init(self, *args, **kw):  # type: ignore[no-untyped-def]
        init(self, *args, **kw)
        seen.append([self.blocks.shape[0]])
        self._seen = seen[-1]

    def track_repack(self):  # type: ignore[no-untyped-def]
        before = self.repacks
        repack(self)
        if self.repacks > before:
            self._seen.append(self.blocks.shape[0])

    monkeypatch.setattr(lane_spans.LaneFlight, "__init__", track_init)
    monkeypatch.setattr(lane_spans.LaneFlight, "repack_if_worth_it", track_repack)
    return seen


def test_spans_cover_every_sample_once():
    for n in (1, 249, 250, 251, 3001, 80_001, 123_457):
        bounds = lane_spans.span_bounds(n)
        assert bounds[0][0] == 0 and bounds[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(bounds, bounds[1:], strict=False))
        assert all(b - a >= 1 for a, b in bounds)
        assert len(bounds) <= lane_spans.SPANS and (len(bounds) == 1 or
                                                    bounds[0][1] >= lane_spans.MIN_SPAN)


def _staggered(loaded, n: int, seed: int) -> dict:
    """Runs whose disturbance scale grows from 1 to 600: the larger ones diverge, the largest
    first, so lanes stop at many different samples."""
    args = _varied(loaded, n, seed=seed)
    args["dist_scale"] = np.repeat(np.geomspace(1.0, 600.0, n)[:, None], 6, axis=1)
    return args


def _mixed_motors(runs) -> None:  # type: ignore[no-untyped-def]
    runs.plants[np.arange(runs.n) % 3 == 1, L.P.motor_tau] = 0.0
    runs.plants[:] = derive(runs.plants.copy())


CASES = {  # name: (loaded, controller, extra prepare_batch arguments, edit of the runs)
    "bsc, motors mixed": (lambda mk: _lagged("scenario2", 0.02, 0.0, 3.0), "bsc", {},
                          _mixed_motors),
    "smc, kinds in turn": (lambda mk: load_scenario("scenario2", duration=3.0), "smc",
                           {"kinds": ["sign", "sat", "tanh"]}, None),
    "pid, sensors": (lambda mk: _sensed(mk, 5, disturbance='x = "8*t"\nphi = "0.1*t"'), "pid",
                     {}, None),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize(("repack_at", "min_span"), [(1.0, 37), (lane_spans.REPACK_AT, 250)])
def test_packing_again_between_spans_keeps_the_per_vehicle_bits(make_scenario, monkeypatch,
                                                               flights, case, repack_at,
                                                               min_span):
    """Packed again after every span of 37 samples (REPACK_AT 1), or as the defaults have it:
    the status, metrics and logs of the per-vehicle batch, lanes stopping at many samples, in
    lane groups (motors or none; switching kinds) and with a reading ring (sensors). The
    blocks do shrink as lanes stop."""
    monkeypatch.setattr(lane_spans, "REPACK_AT", repack_at)
    monkeypatch.setattr(lane_spans, "MIN_SPAN", min_span)
    make, controller, extra, edit = CASES[case]
    loaded = make(make_scenario)
    n = 3 * W + 5
    args = _staggered(loaded, n, seed=2)
    if "kinds" in extra:
        args["gains"] = _with_switching(controller, [extra["kinds"][i % 3] for i in range(n)])
    setup, runs = prepare_batch(loaded, controller, log_every=7, **args)
    if edit is not None:
        edit(runs)
    lanes = _flown_alike(setup, runs)
    stopped = lanes.status[:, 0] != E.STATUS_OK
    assert 0.3 < np.mean(stopped) < 0.9 and len(set(lanes.status[stopped, 1])) > 5
    blocks = flights[0]
    assert len(blocks) > 1 and blocks[-1] < blocks[0]  # packed again, into fewer blocks
    if repack_at == 1.0:
        assert len(blocks) > 5


def test_no_repacking_where_few_lanes_stop(flights):
    """A batch where no lane stops flies its first blocks to the end."""
    loaded = load_scenario("scenario1", duration=2.0)
    setup, runs = prepare_batch(loaded, "bsc", **_varied(loaded, 2 * W, seed=1))
    lanes = _flown_alike(setup, runs)
    assert np.all(lanes.status[:, 0] == E.STATUS_OK)
    assert flights[0] == [2]


def test_a_batch_whose_lanes_all_stop_early_ends_there(flights):
    """Every lane diverges within the first span: the later spans fly no block, and each run
    has its single run's status and metrics."""
    loaded = load_scenario("scenario2", duration=3.0)
    args = _varied(loaded, W + 3, seed=4)
    args["x0"][:, L.STATE_NAMES.index("dphi")] = 80.0  # these lanes stop within 25 ms
    setup, runs = prepare_batch(loaded, "bsc", log_every=3, **args)
    lanes = _flown_alike(setup, runs)
    assert np.all(lanes.status[:, 0] != E.STATUS_OK) and np.all(lanes.status[:, 2] < 0.1)
    assert flights[0] == [2, 0]
