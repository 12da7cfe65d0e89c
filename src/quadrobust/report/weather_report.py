"""The report's section on wind and imperfect sensing: the chapter's three controllers on the
turbulence, gust and realistic scenarios, against the chapter's own scenarios, claim by claim.
Every sentence is computed from the rows."""

from __future__ import annotations

from typing import Any

from quadrobust.analysis.runs import RunRecord
from quadrobust.report.findings import findings, ranking
from quadrobust.report.render import Block

WEATHER_VARIANT = "weather"  # experiments/reproduce.py: WEATHER_CASES
REAL_PLANT_VARIANT = "rigid_body"
# each weather scenario against the chapter scenario it varies
CHAPTER_OF = {"helix_turbulence": "scenario2", "scenario1_gusts": "scenario1",
              "scenario1_realistic": "scenario1", "scenario2_realistic": "scenario2"}


def _fmt(v: Any, pct: bool = False) -> str:
    if not isinstance(v, float):
        return "-"
    return f"{100 * v:.3g}" if pct else f"{v:.4g}"


def weather_blocks(records: list[RunRecord]) -> list[Block]:
    rows = [r.summary for r in records]
    weather = [r for r in rows if r["variant"] == WEATHER_VARIANT]
    if not weather:
        return []
    by = {(r["scenario"], r["variant"], r["controller"]): r for r in rows}
    blocks: list[Block] = [("h", 2, "In wind and with imperfect sensing")]
    blocks.append(("p", "The chapter's three controllers, at their default gains, on four "
                   "scenarios beyond the chapter: helix_turbulence (scenario 2's helix in "
                   "moderate MIL-F-8785C Dryden turbulence on a 3 m/s mean wind, no acceleration "
                   "disturbances), scenario1_gusts (scenario 1 with a 1-cosine gust at each step "
                   "change: wind gusts of 5 m/s along x and y, 1-cosine rises of the other "
                   "accelerations), and scenario1_realistic / scenario2_realistic (the rigid-body "
                   "plant, rotor limits at thrust-to-weight 2, 20 ms motors, motion-capture "
                   "noise of 0.5 mm / 0.3 degree and a one-period latency). The wind acts through "
                   "the drag of the air-relative velocity; set A carries a realistic rotor drag "
                   "in the wind scenarios. Each is compared with the chapter scenario it varies "
                   "(baseline) and, for the realistic ones, with the same plant and actuators "
                   "under perfect sensing (variant rigid_body)."))
    table = []
    for r in sorted(weather, key=lambda r: (r["scenario"], r["controller"])):
        base = CHAPTER_OF.get(r["scenario"], "")
        b = by.get((base, "baseline", r["controller"]))
        rb = by.get((base, REAL_PLANT_VARIANT, r["controller"])) \
            if r["scenario"].endswith("_realistic") else None
        table.append((r["scenario"], r["controller"], r["status"], _fmt(r["rmse_pos"]),
                      _fmt(b["rmse_pos"]) if b else "-", _fmt(rb["rmse_pos"]) if rb else "-",
                      _fmt(r["infeasible_fraction"], pct=True), _fmt(r.get("ci_u_phi"))))
    blocks.append(("table", ["scenario", "controller", "status", "3-D RMSE [m]",
                             "chapter scenario [m]", "rigid body, perfect sensing [m]",
                             "infeasible [% of the run]", "chattering u_phi [N m]"], table))
    rank = ranking(rows)
    lines = []
    survived = 0
    scenarios = sorted({r["scenario"] for r in weather})
    for scen in scenarios:
        new = rank.get((scen, WEATHER_VARIANT), [])
        base = rank.get((CHAPTER_OF.get(scen, ""), "baseline"), [])
        same = new == base
        survived += same
        lines.append((scen, " < ".join(new), " < ".join(base), "yes" if same else "no"))
    blocks.append(("table", ["scenario", "ranking by 3-D RMSE (best first)",
                             "on the chapter scenario", "same ranking"], lines))
    failed = [f"{r['scenario']}/{r['controller']}" for r in weather if r["status"] != "ok"]
    text = (f"Finding: the chapter's ranking survives in {survived} of {len(scenarios)} of "
            "these scenarios.")
    if failed:
        text += f" Runs that diverged (left out of the verdicts): {', '.join(failed)}."
    effects = []
    for r in weather:
        if not r["scenario"].endswith("_realistic"):
            continue
        rb = by.get((CHAPTER_OF[r["scenario"]], REAL_PLANT_VARIANT, r["controller"]))
        if rb and isinstance(rb["rmse_pos"], float) and rb["rmse_pos"] > 0:
            effects.append(f"{r['scenario']}/{r['controller']} {r['rmse_pos'] / rb['rmse_pos']:.3g}x")
    if effects:
        text += (" Sensing alone (noise and latency, against the same plant and actuators with "
                 "perfect sensing) multiplies the 3-D RMSE by: " + ", ".join(effects) + ".")
    blocks.append(("p", text))
    verdicts = {s: {f.claim: f for f in findings([r for r in weather if r["scenario"] == s])}
                for s in scenarios}
    chapter = {f.claim: f for f in findings([r for r in rows if r["variant"] == "baseline"])}
    claim_rows = [(claim, chapter[claim].verdict, *(verdicts[s][claim].verdict
                                                    for s in scenarios)) for claim in chapter]
    blocks.append(("p", "Each chapter claim, checked on each scenario alone (supported: it holds "
                   "there; contradicted: it fails; not testable: a controller diverged or the "
                   "metric does not apply), beside its verdict on the chapter's scenarios:"))
    blocks.append(("table", ["claim", "chapter scenarios", *scenarios], claim_rows))
    return blocks
