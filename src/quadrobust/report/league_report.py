"""The league's report.html (and report.md): the ranking, each entry's table and figure, the
sensitivity of the ranking to the weights."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.report.metric_units import LEAGUE, league_header
from quadrobust.report.render import write_report


def write_league_report(folder: Path, summary: dict[str, Any], flights: list[Any],
                        entries: list[Any]) -> list[Path]:
    from quadrobust.plots.captions import caption
    from quadrobust.plots.figures import save
    from quadrobust.plots.league import entry_figure, places_figure, sensitivity_figure

    figs = folder / "figures"
    figs.mkdir()
    controllers, names, metrics = summary["controllers"], summary["entries"], summary["metrics"]
    place = np.array([next(r["place"] for r in summary["ranking"] if r["controller"] == c)
                      for c in controllers])
    per = summary["per_entry"]
    entry_place = np.array([[per[e][c]["place"] for e in names] for c in controllers])
    w = summary["weights"]
    sens = summary["sensitivity"]
    blocks: list[tuple] = [
        ("h", 1, f"League: {summary['suite']['name']} (suite version {summary['suite']['version']})"),
        ("p", f"quadrobust {summary['quadrobust']}; {len(controllers)} controllers at their "
              f"{'tuned' if summary['tuned'] else 'default'} gains on {len(names)} entries. "
              "Every metric is lower-better; per entry the controllers are ranked on each metric "
              "(ties share the mean rank, a controller that failed every run is last), the entry "
              "score is the weighted mean of its ranks, the overall score the mean over entries "
              "(docs/league.md)."),
        ("p", "Weights: " + ", ".join(f"{m} {w[m]:g}" for m in metrics)
              + f"; CVaR at {summary['cvar_level']:g}."),
        ("h", 2, "Overall ranking"),
        ("table", ["place", "controller", "score", "first places (random weights)",
                   "mean place", "place range"],
         [(r["place"], r["controller"], r["score"], sens.get("first_share", {}).get(
             r["controller"], float("nan")), sens.get("mean_place", {}).get(
             r["controller"], float("nan")), "-".join(str(x) for x in sens.get(
                 "place_range", {}).get(r["controller"], [])))
          for r in summary["ranking"]],
         {"better": {"score": "lower", "first places (random weights)": "higher",
                     "mean place": "lower"}}),
    ]
    paths = save(places_figure(names, controllers, entry_place, place), figs / "places")
    blocks.append(("img", paths[0], caption("places", "", controllers)))
    if summary["tuned"]:
        blocks.append(("p", "Tuned gains (tuned/): " + "; ".join(
            f"{c}: " + ("cached" if i.get("cached") else
                        f"objective {i['objective_default']:.4g} -> {i['objective_tuned']:.4g}")
            for c, i in summary["tuned_info"].items())))
    for e in entries:
        blocks.append(("h", 2, f"{e.name}"))
        blocks.append(("p", e.description + (f" ({e.runs} runs)" if e.runs > 1 else "")))
        rows = sorted(controllers, key=lambda c: per[e.name][c]["place"])
        heads = [league_header(m) for m in metrics]
        blocks.append(("table", ["place", "controller", *heads, "score"],
                       [(per[e.name][c]["place"], c,
                         *(float("nan") if per[e.name][c][m] is None else per[e.name][c][m]
                           for m in metrics), per[e.name][c]["score"]) for c in rows],
                       {"better": {h: LEAGUE[m].better for h, m in zip(heads, metrics,
                                                                      strict=True)}
                        | {"score": "lower"}}))
        mine = [f for f in flights if f.entry == e.name]
        p = save(entry_figure(f"{e.name}: position error", mine), figs / f"entry_{e.name}")
        blocks.append(("img", p[0], caption("entry", e.name, controllers)))
    blocks.append(("h", 2, "Sensitivity of the ranking to the weights"))
    if sens.get("leave_one_out"):
        blocks.append(("list", [f"without {m}: " + ", ".join(order)
                                for m, order in sens["leave_one_out"].items()]))
    if sens.get("draws", 0) > 0:
        blocks.append(("p", f"Under {sens['draws']} weight vectors drawn uniformly on the simplex,"
                            f" the stated ranking recurs in {100 * sens['same_ranking_share']:.1f}"
                            f" % of the draws; the mean Kendall tau with it is "
                            f"{sens['mean_kendall_tau']:.3f}."))
        p = save(sensitivity_figure(controllers, sens, place), figs / "sensitivity")
        blocks.append(("img", p[0], caption("sensitivity", "", controllers)))
    return write_report(blocks, folder, f"League {summary['suite']['name']}")
