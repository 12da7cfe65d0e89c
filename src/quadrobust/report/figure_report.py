"""The report's figures: each PNG with its caption (plots/captions.py: what is shown, the
scenario's title, the controllers, the units) and the chapter's figure it redraws, and beside
the states and the inputs their interactive time series."""

from __future__ import annotations

from pathlib import Path

from quadrobust.analysis.runs import RunRecord
from quadrobust.io.names import safe_name
from quadrobust.plots.captions import caption, chapter_figure, kind_of, variant_of
from quadrobust.plots.style import PLOTLY_SYMBOL, color, label, plotly_dash, style
from quadrobust.report.render import Block
from quadrobust.report.series import resolution, series_spec
from quadrobust.report.weather_report import WEATHER_VARIANT

INTERACTIVE = {"states": "positions x, y, z [m] and attitude angles phi, theta, psi [rad] of "
                         "{controllers} against the reference (black, dash-dot) for x, y, z, psi",
               "inputs": "control inputs u_m [N] and u_phi, u_theta, u_psi [N m] of "
                         "{controllers}"}


def _controllers_of(stem: str, key: str, controllers: list[str]) -> list[str]:
    """A figure of one controller's run (`scenario_<controller>_measured`) names only it."""
    inner = stem[len(safe_name(key)) + 1:] if stem.startswith(safe_name(key) + "_") else ""
    mine = [c for c in controllers if inner.startswith(safe_name(c) + "_")]
    return mine[:1] or controllers


def series_blocks(records: list[RunRecord], kind: str, title: str) -> list[Block]:
    """The interactive states or inputs of one scenario's runs (report.html only)."""
    names = [r.controller for r in records]
    labels = {c: label(c) for c in names}
    colors = {c: color(c, i) for i, c in enumerate(names)}
    # the figures' dash pattern and marker of each controller (BsC and SMC are both solid:
    # the marker tells them apart in greyscale, as in the PNGs)
    dashes = {c: plotly_dash(style(c, i).linestyle) for i, c in enumerate(names)}
    symbols = {c: PLOTLY_SYMBOL.get(style(c, i).marker, "circle") for i, c in enumerate(names)}
    who = ", ".join(labels[c] for c in names)
    text = (f"{title}: " + INTERACTIVE[kind].format(controllers=who)
            + f" against time t [s]; each controller in its colour, dash pattern and marker "
            f"as in the figures; grey verticals: disturbance onsets. {resolution(records)}")
    # drawn in the figures' order (a chattering SMC underneath), listed in the runs' order
    drawn = sorted(records, key=lambda r: style(r.controller, names.index(r.controller)).zorder)
    spec = series_spec(drawn, kind, text, safe_name(records[0].scenario), labels, colors)
    for panel in spec["panels"]:
        for tr, r in zip(panel["traces"], drawn, strict=False):
            tr["dash"] = dashes[r.controller]
            tr["symbol"] = symbols[r.controller]
            tr["rank"] = names.index(r.controller)
        for tr in panel["traces"][len(drawn):]:
            tr["dash"], tr["rank"] = "dashdot", len(names)
    return [("series", spec)]


def figure_blocks(paths: list[Path], scenario: str, records: list[RunRecord],
                  key: str | None = None) -> list[Block]:
    """One scenario's figures, numbered by the renderer; `records`: the runs they show; `key`:
    the stem prefix of their files (the scenario, or 'scenario1_tuned' for a variant's)."""
    key = key or scenario
    title = records[0].loaded.config.scenario.title or scenario if records else scenario
    controllers = list(dict.fromkeys(r.controller for r in records))
    blocks: list[Block] = []
    for p in paths:
        if p.suffix != ".png":
            continue
        kind, variant = kind_of(p.stem), variant_of(p.stem)
        text = caption(kind, title, _controllers_of(p.stem, key, controllers), variant)
        own = records[0].variant if records else "baseline"
        if not variant and own not in ("baseline", WEATHER_VARIANT):
            text += f" Runs of the variant {own}."
            variant = own
        chap = chapter_figure(scenario, kind, variant)
        blocks.append(("img", p, text, {"chapter": chap} if chap else {}))
        if kind in INTERACTIVE and not variant and key == scenario and records:
            blocks += series_blocks(records, kind, title)
    return blocks
