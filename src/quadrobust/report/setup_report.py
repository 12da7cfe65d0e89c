"""The report's set-up: the simulation, the vehicle and every controller's gains as tables of
parameter | value | unit (nested settings flattened to dotted names), never Python reprs."""

from __future__ import annotations

import re
from typing import Any

from quadrobust.analysis.runs import RunRecord
from quadrobust.model.vehicle import UNITS as VEHICLE_UNITS
from quadrobust.report.render import Block

# the units of the settings the controllers share (docs/model.md §3.5) and of their designs
SETTING_UNITS = {"cascade.omega_f": "rad/s", "cascade.zeta_f": "-",
                 "options.tilt_max_deg": "deg", "design.omega_position": "rad/s",
                 "design.omega_attitude": "rad/s", "design.omega_yaw": "rad/s"}
SPEC_CITATION = re.compile(r"\bspec\s+(§|E\d)")


def in_repo(text: str) -> str:
    """A citation of the specification ("spec §5", "spec E39") as the repository's
    docs/model.md, which keeps the specification's section and erratum numbers."""
    return SPEC_CITATION.sub(lambda m: f"docs/model.md {m.group(1)}", text)


def source_ref(ref: str) -> str:
    """A variant's reference: section and erratum numbers point into docs/model.md."""
    ref = in_repo(ref)
    if re.match(r"^(§|E\d)", ref):
        return f"docs/model.md {ref}"
    return ref or "-"


def flatten(d: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested settings as (dotted name, value) pairs; lists stay values (fmt joins them)."""
    out: list[tuple[str, Any]] = []
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += flatten(v, name + ".")
        else:
            out.append((name, v))
    return out


def simulation_blocks(records: list[RunRecord]) -> list[Block]:
    rows = []
    seen = set()
    for r in records:
        if r.scenario in seen:
            continue
        seen.add(r.scenario)
        sim = r.loaded.config.simulation
        rows.append((r.scenario, r.loaded.config.scenario.title or "-", sim.duration,
                     sim.control_period * 1e3, sim.integrator, sim.substeps,
                     r.result.config.get("plant_model", "-")))
    return [("table", ["scenario", "title", "duration [s]", "control period [ms]",
                       "integrator", "sub-steps", "plant model"], rows)]


def vehicle_blocks(records: list[RunRecord]) -> list[Block]:
    plant = records[0].result.config["plant"].resolved()
    units = {**VEHICLE_UNITS, "thrust_to_weight": "-"}
    rows = [(k, in_repo(str(v)) if isinstance(v, str) else v,
             units.get(k.rsplit(".", 1)[-1], ""))
            for k, v in flatten(plant)
            if k not in ("name", "title", "source")]
    name = plant["title"] or plant["name"]
    return [("p", f"Vehicle (plant = nominal): {in_repo(name)}, preset {plant['name']}; "
                  f"source: {in_repo(plant.get('source') or '-')}."),
            ("table", ["parameter", "value", "unit"],
             [(k.replace("rotor_limits.", "rotor limits: "), v, u) for k, v, u in rows])]


def gains_blocks(records: list[RunRecord]) -> list[Block]:
    blocks: list[Block] = []
    seen = set()
    for r in records:
        if r.controller in seen:
            continue
        seen.add(r.controller)
        gm = r.result.config["gains"]
        dump = gm.model_dump()
        dump.pop("controller", None)
        chans = dump.pop("gains", None)
        blocks.append(("h", 4, f"Gains of {r.controller} ({type(gm).__name__})"))
        per_channel = isinstance(chans, dict) and chans and all(
            isinstance(v, dict) for v in chans.values())
        if per_channel:
            names = list(next(iter(chans.values())))
            blocks.append(("table", ["channel", *names],
                           [(c, *(v.get(n) for n in names)) for c, v in chans.items()]))
        elif isinstance(chans, dict):
            dump = {"gains": chans, **dump}
        settings = [(k, v, SETTING_UNITS.get(k, "")) for k, v in flatten(dump)]
        if settings:
            blocks.append(("table", ["parameter", "value", "unit"],
                           settings))
    return blocks
