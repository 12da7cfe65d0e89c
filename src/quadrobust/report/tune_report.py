"""Report of a tuning run: convergence figure, objective breakdown, gains before and after."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from quadrobust.analysis.tuning import Space, get_path
from quadrobust.plots.captions import caption
from quadrobust.plots.figures import save
from quadrobust.report.render import Block, write_report


def convergence(history: list[dict]) -> Figure:
    fig = Figure(figsize=(5, 3), layout="constrained")
    ax = fig.add_subplot()
    ev = [h["evaluations"] for h in history]
    ax.plot(ev, [h["best_so_far"] for h in history], "k-", label="best so far")
    ax.plot(ev, [h["generation_mean"] for h in history], "C0.", ms=3, label="generation mean")
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("objective (default gains = sum of weights)")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    return fig


def write_tune_report(folder: Path, summary: dict[str, Any], history: list[dict], space: Space,
                      default: Any, tuned: Any) -> None:
    figs = folder / "figures"
    figs.mkdir()
    paths = save(convergence(history), figs / "convergence") if history else []
    blocks: list[Block] = [("h", 1, f"Tuning {summary['controller']} on "
                            f"{', '.join(summary['scenarios'])}")]
    blocks.append(("p", f"CMA-ES in log space, seed {summary['seed']}, budget {summary['budget']} "
                   f"({summary['evaluations']} evaluations), {summary['plants']} plant(s) per "
                   f"scenario. Objective: default gains {summary['objective_default']:.4g}, tuned "
                   f"{summary['objective_tuned']:.4g}."))
    keys = list(summary["breakdown_default"])
    blocks.append(("table", ["term", "default gains", "tuned gains"],
                   [(k, summary["breakdown_default"][k], summary["breakdown_tuned"][k])
                    for k in keys]))
    if summary["constraints"]:
        blocks.append(("p", "Bounds from the theory:"))
        blocks.append(("list", summary["constraints"]))
    rows = []
    for t in space.tunables:
        group, _, gain = t.label.rpartition(".")
        rows.append((group or "-", gain, get_path(default, t.paths[0]),
                     get_path(tuned, t.paths[0])))
    blocks.append(("table", ["channels", "gain", "default", "tuned"], rows))
    blocks += [("img", p, caption("convergence", "", [summary["controller"]]))
               for p in paths if p.suffix == ".png"]
    write_report(blocks, folder, f"Tuning {summary['controller']}")
