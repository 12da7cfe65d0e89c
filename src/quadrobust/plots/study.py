"""The figures of a study (reproduce, compare): every scenario's baseline runs, the tuned runs
of a study that has them, and the weather and sensing figures, with progress per figure."""

from __future__ import annotations

from pathlib import Path

from quadrobust.analysis.runs import RunRecord
from quadrobust.plots.writer import SCENARIO_KINDS, Progress, measured_tasks, scenario_tasks, write_each

# variant -> (stem infix, '' for none; the kinds drawn). The real plant's runs (rigid body, rotor
# limits enforced, motors) get their rotor figure: there the command and the applied speed differ.
VARIANT_FIGURES: dict[str, tuple[str, tuple[str, ...]]] = {
    "baseline": ("", SCENARIO_KINDS),
    "tuned": ("tuned", SCENARIO_KINDS),
    "rigid_body": ("rigid_body", ("rotors",)),
}
VARIANT_TITLE = {"tuned": " (tuned gains)", "rigid_body": " (rigid-body plant, rotor limits)"}


def _title(recs: list[RunRecord], name: str) -> str:
    return recs[0].loaded.config.scenario.title or name


def write_figures(records: list[RunRecord], folder: Path, measured: bool = True,
                  progress: Progress | None = None, workers: int | None = None,
                  weather_variants: tuple[str, ...] = ("baseline",)) -> dict[str, list[Path]]:
    """scenario name (or 'scenario1_tuned') -> its figure files: the scenario figures, then
    the wind and spectrum, then the measured overlays. The scenario figures and the overlays go
    to worker processes (plots/writer.py); the wind and spectrum figures, which compile the
    scenario again, are written here after them."""
    from quadrobust.plots.weather import weather_figures

    groups: dict[tuple[str, str], list[RunRecord]] = {}
    for r in records:
        if r.variant in VARIANT_FIGURES:
            groups.setdefault((r.variant, r.scenario), []).append(r)
    tasks, keys = [], []
    for (variant, name), recs in groups.items():
        infix, kinds = VARIANT_FIGURES[variant]
        key = f"{name}_{infix}" if infix else name
        mine = scenario_tasks(recs, [r.summary for r in recs], folder,
                              _title(recs, name) + VARIANT_TITLE.get(variant, ""),
                              stem_prefix=key, kinds=kinds)
        tasks += mine
        keys += [key] * len(mine)
    weather: dict[str, list[RunRecord]] = {}
    for r in records:
        if r.variant in weather_variants:
            weather.setdefault(r.scenario, []).append(r)
    overlays = []
    if measured:
        for name, recs in weather.items():
            overlays += [(name, t) for t in measured_tasks(recs, folder, _title(recs, name))]
    tasks += [t for _, t in overlays]
    total = len(tasks) + len(weather)

    def pooled(done: int, _total: int, what: str) -> None:
        if progress:
            progress(done, total, what)

    written = write_each(tasks, workers, pooled)
    figures: dict[str, list[Path]] = {}
    for key, paths in zip(keys, written, strict=False):
        figures.setdefault(key, []).extend(paths)
    for k, (name, recs) in enumerate(weather.items(), start=1):
        extra = weather_figures(recs, folder, _title(recs, name), measured=False)
        if extra:
            figures.setdefault(name, []).extend(extra)
        if progress:
            progress(len(tasks) + k, total, f"figures: {name} wind")
    for (name, _), paths in zip(overlays, written[len(keys):], strict=True):
        figures.setdefault(name, []).extend(paths)
    return figures
