"""The events of a scenario: start, reference steps and kinks, disturbance onsets (spec §7)."""

from __future__ import annotations

import numpy as np

from quadrobust.analysis.metrics import Event
from quadrobust.model import layout as L
from quadrobust.scenario.compile import evaluate_pieces
from quadrobust.scenario.config import LoadedScenario

STEP_JUMP = 0.05  # m or rad: a reference jump larger than this is a step, smaller a kink


def scenario_events(loaded: LoadedScenario) -> list[Event]:
    cfg = loaded.config
    dur = cfg.simulation.duration
    dt = cfg.simulation.control_period
    events = [Event(0.0, "start", "initial convergence")]
    for ch in L.REF_CHANNELS:
        pieces = getattr(cfg.reference, ch)
        for p in pieces[:-1]:
            tj = p.until_value
            if not 0 < tj < dur:
                continue
            tt = np.array([tj])
            left = evaluate_pieces(pieces, tt, tt - 1e-9, dt)[0]
            right = evaluate_pieces(pieces, tt, tt + 1e-9, dt)[0]
            kind = "step" if abs(right - left) > STEP_JUMP else "kink"
            events.append(Event(float(tj), kind, f"{ch}_d {kind} at {tj:.4g} s", ch))
    dist = cfg.disturbance
    for ch in L.CHANNELS:
        pieces = getattr(dist, ch)
        for p in pieces[:-1]:
            tj = p.until_value
            if not 0 < tj < dur:
                continue
            events.append(Event(float(tj), "disturbance", f"d_{ch} switches at {tj:.4g} s", ch))
    if dist.defined_until is not None and dist.beyond == "zero" and dist.defined_until < dur:
        events.append(Event(float(dist.defined_until), "disturbance",
                            f"disturbances off at {dist.defined_until:.4g} s", "all"))
    merged: dict[float, Event] = {}
    for ev in sorted(events, key=lambda e: (e.time, e.kind != "disturbance")):
        key = round(ev.time, 9)
        if key not in merged:
            merged[key] = ev
        else:  # one event per time: a disturbance onset wins over a kink at the same time
            old = merged[key]
            merged[key] = Event(old.time, old.kind, f"{old.label}; {ev.label}", old.channel)
    return list(merged.values())

