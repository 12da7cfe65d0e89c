"""Report of a tuning run: convergence figure, objective breakdown, gains before and after."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from quadrobust.analysis.tuning import Space, get_path
from quadrobust.plots.captions import caption
from quadrobust.plots.figures import save
from quadrobust.report.render import Block, write_report


def convergence(history: list[dict], default: float | None = None) -> Figure:
    """The best objective so far and each generation's mean against the evaluations, the
    default gains' objective as a dashed line (what tuning is measured against)."""
    import matplotlib as mpl
    from matplotlib.ticker import FuncFormatter

    from quadrobust.plots.style import OKABE_ITO, RC

    with mpl.rc_context(RC):
        fig = Figure(figsize=(5.5, 3.2), layout="constrained")
        ax = fig.add_subplot()
    ev = [h["evaluations"] for h in history]
    ax.plot(ev, [h["best_so_far"] for h in history], "k-", marker="o", ms=3,
            drawstyle="steps-post", label="best so far")
    ax.plot(ev, [h["generation_mean"] for h in history], ls="", marker="s", ms=3,
            color=OKABE_ITO["blue"], label="generation mean")
    if default is not None and default == default:
        ax.axhline(default, color=OKABE_ITO["vermillion"], ls="--", lw=1.0,
                   label=f"default gains ({default:.4g})")
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("objective [-]")
    ax.set_xlim(left=0)
    ax.set_yscale("log")
    fmt_ = FuncFormatter(lambda v, _: f"{v:.3g}")
    ax.yaxis.set_major_formatter(fmt_)
    ax.yaxis.set_minor_formatter(fmt_)
    ax.legend(fontsize=7)
    ax.set_title("Tuning convergence (objective: weighted sum of metrics, each over its "
                 "value at the default gains, plus the absolute feasibility penalty)",
                 fontsize=6.5, wrap=True)
    return fig


def write_tune_report(folder: Path, summary: dict[str, Any], history: list[dict], space: Space,
                      default: Any, tuned: Any) -> None:
    figs = folder / "figures"
    figs.mkdir()
    paths = save(convergence(history, summary.get("objective_default")),
                 figs / "convergence") if history else []
    blocks: list[Block] = [("h", 1, f"Tuning {summary['controller']} on "
                            f"{', '.join(summary['scenarios'])}")]
    blocks.append(("p", f"CMA-ES in log space, seed {summary['seed']}, budget {summary['budget']} "
                   f"({summary['evaluations']} evaluations), {summary['plants']} plant(s) per "
                   f"scenario. Objective: default gains {summary['objective_default']:.4g}, tuned "
                   f"{summary['objective_tuned']:.4g}."))
    if summary.get("precision", "float64") != "float64":
        blocks.append(("p", f"The search flew its batches in {summary['precision']} (the lane "
                       "batch's float32 arithmetic; the convergence figure and history.csv show "
                       "those objectives). The objectives above and below, and the check that "
                       "the tuned gains beat the defaults, were evaluated in float64."))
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
