"""`quadrobust reproduce` and `quadrobust compare`: runs, tables, figures and the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from quadrobust.analysis.runs import RunRecord
from quadrobust.experiments.study import Case, run_cases, write_runs, write_tables
from quadrobust.io.folder import atomic_folder
from quadrobust.model.vehicle import Vehicle

CONTROLLERS = ["bsc", "smc", "pidsmc"]

CHAPTER_CASES = [
    Case("baseline", "scenario1", "chapter scenario 1 as printed, disturbances held after 40 s",
         "§4"),
    Case("baseline", "scenario2", "chapter scenario 2, 20 s", "§4"),
    Case("zero_after_40", "scenario1", "disturbances set to zero after 40 s", "E38, §4, §8.2",
         overrides={"disturbance": {"beyond": "zero"}}),
    Case("continuous", "scenario1_continuous", "continuity-corrected references", "E34-E36"),
    Case("30s", "scenario2", "scenario 2 over 30 s", "§8.1", duration=30.0),
    Case("raw_commands", "scenario1", "raw phi_d, theta_d, zero derivatives (no filter)",
         "§3.5, §8.3", cascade={"command_filter": False}),
    Case("raw_commands", "scenario2", "raw phi_d, theta_d, zero derivatives (no filter)",
         "§3.5, §8.3", cascade={"command_filter": False}),
]

# The chapter's experiment on a plant as real as the question needs (variant "rigid_body"):
# Newton-Euler with a quaternion, the vehicle's own rotor limits (thrust-to-weight 2 for set A)
# and first-order motors of 20 ms, a typical figure for a 0.5 kg vehicle's motors and propellers.
REAL_PLANT_VARIANT = "rigid_body"
REAL_PLANT = {"plant": {"model": "rigid_body"},
              "actuators": {"rotor_limits": True, "motor_time_constant": 0.02}}
REAL_PLANT_CASES = [
    Case(REAL_PLANT_VARIANT, "scenario1", "rigid-body plant, rotor limits (T/W = 2), 20 ms motors",
         "real plant", overrides=REAL_PLANT),
    Case(REAL_PLANT_VARIANT, "scenario2", "rigid-body plant, rotor limits (T/W = 2), 20 ms motors",
         "real plant", overrides=REAL_PLANT),
]

# The weather and sensing scenarios (variant "weather"): the helix in moderate Dryden
# turbulence, scenario 1 with 1-cosine gusts, and both chapter scenarios made realistic (rigid
# body, rotor limits, 20 ms motors, motion-capture noise and a one-period latency).
WEATHER_VARIANT = "weather"
WEATHER_CASES = [
    Case(WEATHER_VARIANT, "helix_turbulence", "helix, moderate Dryden turbulence, 3 m/s mean wind",
         "wind"),
    Case(WEATHER_VARIANT, "scenario1_gusts", "scenario 1 with 1-cosine gusts at the step changes",
         "wind"),
    Case(WEATHER_VARIANT, "scenario1_realistic", "rigid body, limits, motors, mocap noise, "
         "one-period latency", "sensing"),
    Case(WEATHER_VARIANT, "scenario2_realistic", "rigid body, limits, motors, mocap noise, "
         "one-period latency", "sensing"),
]

TUNED_DIR = Path(__file__).resolve().parents[1] / "control" / "gains" / "tuned"
TUNED_CASES = [
    Case("tuned", "scenario1", "each controller at its shipped tuned gains", "issue: fair tuning",
         gains_dir=str(TUNED_DIR / "scenario1")),
    Case("tuned", "scenario2", "each controller at its shipped tuned gains", "issue: fair tuning",
         gains_dir=str(TUNED_DIR / "scenario2")),
]


def write_study(records: list[RunRecord], cases: list[Case], tmp: Path, formats: tuple[str, ...],
                title: str, export_every: int = 1, measured: bool = True,
                progress: Any = None, with_figures: bool = True) -> None:
    from quadrobust.experiments.progress import phase
    from quadrobust.io.study_dataset import write_study_dataset
    from quadrobust.plots.study import write_figures
    from quadrobust.report.chapter_report import report_blocks
    from quadrobust.report.render import write_report

    phase(progress, 0, 3, "tables: each run's folder")
    write_runs(records, tmp / "runs", formats, export_every)
    phase(progress, 1, 3, "tables: results.nc")
    write_study_dataset(records, tmp / "results.nc", export_every, title)
    phase(progress, 2, 3, "tables: metrics, events and windows")
    write_tables(records, tmp)
    phase(progress, 3, 3, "tables: written")
    figures = None  # none written (compare --no-figures)
    if with_figures:
        figs = tmp / "figures"
        figs.mkdir()
        figures = write_figures(records, figs, measured, progress,
                                weather_variants=("baseline", WEATHER_VARIANT))
    phase(progress, 0, 1, "report: report.html and report.md")
    write_report(report_blocks(title, records, cases, figures), tmp, title)
    phase(progress, 1, 1, "report: written")


def run_reproduce(out_dir: Path, overwrite: bool = False, formats: tuple[str, ...] = ("csv",),
                  progress: Any = None, cases: list[Case] | None = None,
                  controllers: list[str] | None = None,
                  export_every: int = 10, tuned: bool = False,
                  gains: dict[str, Any] | None = None,
                  inputs: tuple[str, ...] = (), with_figures: bool = True) -> list[RunRecord]:
    """The reproduction into out_dir; with_figures=False leaves the figures out (as `compare
    --no-figures` does; the report then has none)."""
    cases = list(cases or CHAPTER_CASES + REAL_PLANT_CASES + WEATHER_CASES) + (
        TUNED_CASES if tuned else [])
    controllers = controllers or CONTROLLERS
    with atomic_folder(out_dir, overwrite, inputs) as tmp:
        records = run_cases(cases, controllers, gains, progress=progress)
        write_study(records, cases, tmp, formats, "Reproduction of the chapter: BsC, SMC, PIDSMC",
                    export_every, progress=progress, with_figures=with_figures)
    return records


def run_compare(scenario: str, controllers: list[str], out_dir: Path, gains: dict[str, Any],
                plant: Vehicle | None, duration: float | None, overwrite: bool = False,
                formats: tuple[str, ...] = ("csv",), progress: Any = None,
                export_every: int = 1, inputs: tuple[str, ...] = (),
                overrides: dict[str, Any] | None = None,
                measured: bool = False, with_figures: bool = True) -> list[RunRecord]:
    cases = [Case("baseline", scenario, "as given", "", overrides=dict(overrides or {}),
                  duration=duration)]
    with atomic_folder(out_dir, overwrite, inputs) as tmp:
        records = run_cases(cases, controllers, gains, plant, progress)
        write_study(records, cases, tmp, formats, f"Comparison on {records[0].scenario}",
                    export_every, measured=measured, progress=progress,
                    with_figures=with_figures)
    return records
