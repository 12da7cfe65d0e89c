"""The comparison report: set-up, figures, metrics tables, variant rankings and findings."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from quadrobust import __version__
from quadrobust.analysis.runs import RunRecord
from quadrobust.report.figure_report import figure_blocks
from quadrobust.report.findings import findings, ranking
from quadrobust.report.render import Block
from quadrobust.report.setup_report import gains_blocks, simulation_blocks, source_ref, vehicle_blocks
from quadrobust.report.weather_report import WEATHER_VARIANT, weather_blocks

CHOICES = [
    "Disturbances enter as accelerations (m/s^2, rad/s^2), not divided by m (E1).",
    "Scenario 1: disturbances defined only on [0, 40] s; the default holds them at 1 to 80 s "
    "(E38, docs/model.md §4 [C]); the variant zero_after_40 sets them to 0.",
    "Scenario 1 uses the printed constants; scenario1_continuous the continuity-corrected ones "
    "(E34-E36).",
    "Scenario 2 runs 20 s (docs/model.md §8.1 [C]); the variant 30s checks 30 s.",
    "phi_d, theta_d from the exact inversion with the measured yaw (docs/model.md §1.2, E5, E31); "
    "v_z clamped at -0.9 g.",
    "phi_d, theta_d pass a command filter (w_f = 50 rad/s, zeta_f = 1) that supplies their "
    "derivatives (docs/model.md §3.5, E32); the variant raw_commands uses them unfiltered with zero "
    "derivatives.",
    "The yaw step of scenario 1 at 50 s has no Dirac term (docs/model.md §3.5, E37).",
    "The controllers use varpi of the previous sample (docs/model.md §1.3 [C]).",
    "Inputs are unconstrained (docs/model.md §8.4); rotor feasibility is reported on the commanded speeds "
    "(saturation = commanded Omega^2 < 0 or above the T/W = 2 limit, docs/model.md §5).",
    "SMC: constant-rate reaching law (Eq. 35) with sign and no boundary layer (docs/model.md §3.3, §8.5); "
    "PIDSMC: tanh(sigma/zeta) (E26, E30) without the oracle disturbance term (E25).",
    "Gains are docs/model.md §6 (equal nominal poles), not the chapter's (never published).",
    "Controller sampled at Ts = 1 ms with zero-order hold; plant by RK4, one sub-step per period.",
]

# the rows of the metrics tables: the status, then metric names, which the renderer shows with
# their label and unit (report/metric_units.py)
SUMMARY_ROWS = [
    "status", "rmse_x", "rmse_y", "rmse_z", "rmse_psi", "rmse_pos",
    "rmse_pos_transient", "rmse_pos_steady", "settling_time_start", "recovery_time_disturbance",
    "peak_deviation_disturbance", "mean_abs_ess_events", "tv_u_m", "ci_u_phi", "umax_u_phi",
    "energy_u_phi", "infeasible_fraction", "peak_omega",
]


def setup_blocks(records: list[RunRecord], cases: list[Any]) -> list[Block]:
    blocks: list[Block] = [("h", 2, "Set-up"), ("h", 3, "Simulation")]
    blocks += simulation_blocks(records)
    blocks.append(("h", 3, "Vehicle"))
    blocks += vehicle_blocks(records)
    blocks.append(("h", 3, "Controllers"))
    blocks.append(("p", "Each controller's gains per channel, then its other settings (cascade: "
                   "the outer-loop command filter of docs/model.md §3.5). Gains are in the SI "
                   "units of their laws (docs/controllers.md)."))
    blocks += gains_blocks(records)
    blocks.append(("h", 3, "Choices where the chapter is silent"))
    blocks.append(("p", "E-numbers are the errata of docs/model.md §2; § numbers are its "
                   "sections."))
    blocks.append(("list", CHOICES))
    blocks.append(("h", 3, "Variants"))
    blocks.append(("table", ["variant", "scenario", "what changes", "source"],
                   [(c.variant, c.scenario, c.description, source_ref(c.reference))
                    for c in cases]))
    return blocks


def metrics_blocks(records: list[RunRecord]) -> list[Block]:
    blocks: list[Block] = [("h", 2, "Metrics (docs/model.md §7)")]
    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for r in records:
        groups.setdefault((r.scenario, r.variant), []).append(r)
    for (scen, variant), recs in groups.items():
        blocks.append(("h", 3, f"{scen}, variant {variant}"))
        # one metric per row, one controller per column: the best of each row marked
        blocks.append(("table", ["metric", *(r.controller for r in recs)],
                       [[k, *(r.summary[k] for r in recs)] for k in SUMMARY_ROWS],
                       {"by_row": True}))
    blocks.append(("p", "RMSE over the whole run unless stated; settle start = "
                   "mean over x, y, z of the settling time after t = 0 (band max(2 % of the "
                   "initial error, 0.02 m)); recovery = mean time after each disturbance onset "
                   "until the error stays within 0.02 m of its new steady value; 'not settled' "
                   "where a band is never held. All event rows are in events.csv, all window "
                   "metrics in windows.json."))
    return blocks


def ranking_blocks(records: list[RunRecord]) -> list[Block]:
    rows = [r.summary for r in records]
    blocks: list[Block] = [("h", 2, "Does a variant change the ranking?")]
    table = []
    for key, label in (("rmse_pos", "3-D RMSE"), ("ci_u_phi", "chattering u_phi"),
                       ("tv_u_m", "TV u_m")):
        rank = ranking(rows, key)
        for (scen, variant), order in sorted(rank.items()):
            base_scen = scen.replace("_continuous", "")
            base = rank.get((base_scen, "baseline"))
            changed = "-" if variant == "baseline" or base is None else (
                "yes" if order != base else "no")
            table.append((label, scen, variant, " < ".join(order), changed))
    blocks.append(("table", ["metric", "scenario", "variant", "ranking (best first)",
                             "changed vs baseline"], table))
    return blocks


REAL_PLANT_VARIANT = "rigid_body"  # experiments/reproduce.py: REAL_PLANT_CASES


def _chapter_plant(records: list[RunRecord]) -> list[RunRecord]:
    """The runs of the chapter's own plant and scenarios (not the rigid-body or weather
    variants, which have their own sections)."""
    return [r for r in records if r.variant not in (REAL_PLANT_VARIANT, WEATHER_VARIANT)]


def real_plant_blocks(records: list[RunRecord]) -> list[Block]:
    """The chapter's experiment on the rigid-body plant with rotor limits and motor lag: does
    the chapter's ranking, and does each finding, survive?"""
    rows = [r.summary for r in records]
    real = [r for r in rows if r["variant"] == REAL_PLANT_VARIANT]
    if not real:
        return []
    chapter = [r for r in rows if r["variant"] == "baseline"]
    blocks: list[Block] = [("h", 2, "On the rigid-body plant with rotor limits and motor lag")]
    blocks.append(("p", "The same scenarios, controllers and gains, flown on the rigid-body "
                   "plant (Newton-Euler with a unit quaternion, full omega x J omega, rotor "
                   "gyroscopic and spin-up torques) with the vehicle's rotor limits enforced "
                   "(thrust-to-weight 2) and first-order motors of 20 ms. The controllers are "
                   "unchanged: they see the Euler angles and Euler-angle rates computed from the "
                   "attitude and body rates. Against the baseline on the chapter's plant, which "
                   "has neither limits nor motor dynamics. The controllers' nominal vehicle is "
                   "the plant's without its actuator limits, so PIDSMC's anti-windup does not "
                   "act: the question is whether the designs survive the real plant unchanged."))
    rank = ranking(rows)
    survived = []
    table = []
    for scen in sorted({r["scenario"] for r in real}):
        base, new = rank.get((scen, "baseline")), rank.get((scen, REAL_PLANT_VARIANT))
        same = base == new
        survived.append(same)
        table.append((scen, " < ".join(base or []), " < ".join(new or []),
                      "yes" if same else "no"))
    blocks.append(("table", ["scenario", "chapter plant (3-D RMSE, best first)",
                             "rigid body + limits + lag", "ranking survives"], table))
    by = {(r["scenario"], r["controller"]): r for r in chapter}
    detail = []
    for r in real:
        b = by.get((r["scenario"], r["controller"]))
        detail.append((r["scenario"], r["controller"], r["status"],
                       f"{b['rmse_pos']:.4g}" if b else "-", f"{r['rmse_pos']:.4g}",
                       f"{100 * b['infeasible_fraction']:.3g}" if b else "-",
                       f"{100 * r['infeasible_fraction']:.3g}"))
    blocks.append(("table", ["scenario", "controller", "status (rigid body)",
                             "3-D RMSE chapter plant [m]", "3-D RMSE rigid body [m]",
                             "infeasible, chapter plant [% of the run]",
                             "infeasible (at limits), rigid body [% of the run]"],
                   detail))
    n = sum(survived)
    blocks.append(("p", f"Finding: the chapter's ranking by 3-D RMSE survives the real plant in "
                   f"{n} of {len(survived)} scenarios. The claims, checked on each plant (on the "
                   "rigid body 'depends on the variant' means: on the scenario):"))
    fc = {f.claim: f for f in findings(chapter)}
    fr = {f.claim: f for f in findings(real)}
    blocks.append(("table", ["claim", "chapter plant (baseline)", "rigid body + limits + lag",
                             "same verdict"],
                   [(c, fc[c].verdict, fr[c].verdict,
                     "yes" if fc[c].verdict == fr[c].verdict else "no") for c in fc]))
    return blocks


def findings_blocks(records: list[RunRecord]) -> list[Block]:
    records = _chapter_plant(records)
    blocks: list[Block] = [("h", 2, "Findings: the chapter's claims against our numbers")]
    blocks.append(("p", "Each verdict is computed from the metrics tables below (supported: holds "
                   "in every scenario and variant tested; contradicted: in none; otherwise it "
                   "depends on the variant). Runs that diverged or used the disturbance oracle "
                   "are left out."))
    for f in findings([r.summary for r in records]):
        blocks.append(("h", 3, f"{f.claim}: {f.verdict.upper()}"))
        blocks.append(("p", f"Source: {f.source}. {f.sentence}"))
        blocks.append(("list", f.details))
    oracle = [r for r in records if r.summary.get("disturbance_feedforward_oracle")]
    if oracle:
        blocks.append(("p", "WARNING: some runs used disturbance_feedforward (the chapter-literal "
                       "oracle of Eqs. 44-45, E25): " + ", ".join(
                           f"{r.scenario}/{r.variant}/{r.controller}" for r in oracle)))
    return blocks


def tuned_blocks(records: list[RunRecord]) -> list[Block]:
    """Default-gain and tuned comparisons side by side: does each verdict survive tuning?"""
    rows = [r.summary for r in records]
    tuned = [r for r in rows if r["variant"] == "tuned"]
    if not tuned:
        return []
    default = [r for r in rows if r["variant"] != "tuned"]
    same_scen = [r for r in default if r["variant"] == "baseline"]
    fd = {f.claim: f for f in findings(same_scen)}
    ft = {f.claim: f for f in findings(tuned)}
    table = [(claim, fd[claim].verdict, ft[claim].verdict,
              "yes" if fd[claim].verdict == ft[claim].verdict else "no") for claim in fd]
    blocks: list[Block] = [("h", 2, "Default gains against tuned gains")]
    blocks.append(("p", "Every controller at its shipped tuned gains (CMA-ES, same objective and "
                   "budget for all; src/quadrobust/control/gains/tuned/) against the default "
                   "gains, on the baseline scenarios. Each verdict is computed as above."))
    blocks.append(("table", ["claim", "default gains (baseline)", "tuned gains", "same verdict"],
                   table))
    for (scen, variant), order in sorted(ranking(rows).items()):
        if variant == "tuned":
            base = ranking(rows).get((scen, "baseline"))
            blocks.append(("p", f"{scen}: ranking by 3-D RMSE at tuned gains "
                           f"{' < '.join(order)}; at default gains {' < '.join(base or [])}."))
    return blocks


def figure_runs(records: list[RunRecord], key: str) -> list[RunRecord]:
    """The runs a figure group shows: key 'scenario1' the baseline (or weather) runs of
    scenario1, 'scenario1_tuned' its runs of variant tuned (plots/study.py write_figures)."""
    own = [r for r in records if r.scenario == key
           and r.variant in ("baseline", WEATHER_VARIANT)]
    return own or [r for r in records if f"{r.scenario}_{r.variant}" == key]


def report_blocks(title: str, records: list[RunRecord], cases: list[Any],
                  figures: dict[str, list[Path]] | None) -> list[Block]:
    """The report's blocks; figures None where none were written (compare --no-figures)."""
    blocks: list[Block] = [("h", 1, title),
                           ("p", f"quadrobust {__version__}. Model, laws and errata: "
                            "docs/model.md and docs/equations.md of the quadrobust "
                            "repository.")]
    blocks += findings_blocks(records)
    blocks += real_plant_blocks(records)
    blocks += weather_blocks(records)
    blocks += tuned_blocks(records)
    blocks += setup_blocks(records, cases)
    blocks.append(("h", 2, "Figures"))
    if figures is None:
        blocks.append(("p", "None written: the comparison ran with --no-figures (its tables "
                       "and metrics are complete)."))
    for key, paths in (figures or {}).items():
        shown = figure_runs(records, key)
        scenario = shown[0].scenario if shown else key
        title = shown[0].loaded.config.scenario.title if shown else ""
        variant = shown[0].variant if shown else ""
        extra = "" if variant in ("", "baseline", WEATHER_VARIANT) else f", variant {variant}"
        blocks.append(("h", 3, f"{scenario}{extra}: {title}" if title else key))
        blocks += figure_blocks(paths, scenario, shown, key)
    blocks += metrics_blocks(records)
    blocks += ranking_blocks(records)
    return blocks
