"""League figures (Figure objects, no pyplot): an entry's error traces, the places, the
ranking's sensitivity to the weights."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quadrobust.plots import style as st
from quadrobust.plots.figures import STYLE, _color, _label, legend_below

ERROR_FLOOR = 1e-6  # m: the log axis's floor; an error below it is drawn at it


def entry_figure(title: str, flights: list[Any]) -> Figure:
    """|e_pos|(t) of every controller on one entry (the median over its completed runs), each
    in its colour, dash pattern and marker (eight controllers in colour alone could not be
    told apart), the legend under the axis (inside, it hid the upper traces)."""
    import matplotlib as mpl

    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(8, 3.6), layout="constrained")
        ax = fig.subplots()
        floored = False
        for i, f in enumerate(flights):
            name = _label(f.controller)
            if f.error.size:
                e = np.asarray(f.error, dtype=float)
                floored |= bool(np.any(e < ERROR_FLOOR))
                # a chattering error as its min-max envelope per bin, as in the other figures
                st.draw_signal(ax, np.asarray(f.t, dtype=float), np.maximum(e, ERROR_FLOOR),
                               f.controller, i, lw=1.0, overrides={
                                   "label": name + (f" ({f.failed}/{f.runs} failed)"
                                                    if f.failed else "")})
            else:
                ax.plot([], [], **{**st.line_kwargs(f.controller, i, 1),
                                   "label": f"{name} (every run failed)"})
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|position error| [m]" + (" (median over runs)"
                                                if flights and flights[0].runs > 1 else ""))
        ax.set_title(title + (f" (errors below {ERROR_FLOOR:g} m drawn at it)" if floored
                              else ""), fontsize=9)
        legend_below(fig, [ax])
    return fig


def places_figure(entries: list[str], controllers: list[str], entry_place: np.ndarray,
                  overall: np.ndarray) -> Figure:
    """The place of every controller on every entry, and overall (1 = best)."""
    import matplotlib as mpl

    with mpl.rc_context({**STYLE, "axes.grid": False}):
        data = np.column_stack([entry_place, overall])
        fig = Figure(figsize=(1.2 + 0.62 * data.shape[1], 0.9 + 0.35 * len(controllers)),
                     layout="constrained")
        ax = fig.subplots()
        im = ax.imshow(data, cmap="RdYlGn_r", vmin=1, vmax=max(len(controllers), 2), aspect="auto")
        for (i, j), v in np.ndenumerate(data):
            ax.text(j, i, str(int(v)), ha="center", va="center", fontsize=7)
        ax.set_xticks(range(data.shape[1]), [*entries, "overall"], rotation=45, ha="right")
        ax.set_yticks(range(len(controllers)), [_label(c) for c in controllers])
        fig.colorbar(im, ax=ax, label="place", shrink=0.8)
        ax.set_title("Places per entry (1 = best)", fontsize=9)
    return fig


def sensitivity_figure(controllers: list[str], sens: dict[str, Any], place: np.ndarray) -> Figure:
    """Share of first places and the range of places under the random weights."""
    import matplotlib as mpl

    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(8, 3.3), layout="constrained")
        a, b = fig.subplots(1, 2)
        order = np.argsort(place)
        names = [controllers[i] for i in order]
        share = [sens["first_share"][n] for n in names]
        a.bar(range(len(names)), share, color=[_color(n, i) for i, n in enumerate(names)])
        a.set_xticks(range(len(names)), [_label(n) for n in names], rotation=30, ha="right")
        a.set_ylabel("share of first places")
        a.set_ylim(0, 1)
        for k, n in enumerate(names):
            lo, hi = sens["place_range"][n]
            b.plot([k, k], [lo, hi], color=_color(n, k), linewidth=3,
                   label="range of places" if k == 0 else "_nolegend_")
            b.plot(k, sens["mean_place"][n], "ko", markersize=4,
                   label="mean place" if k == 0 else "_nolegend_")
            b.plot(k, place[order[k]], "r_", markersize=12, mew=2,
                   label="place at the stated weights" if k == 0 else "_nolegend_")
        b.set_xticks(range(len(names)), [_label(n) for n in names], rotation=30, ha="right")
        b.set_ylabel("place (1 = best)")
        b.invert_yaxis()
        handles, labels = b.get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=7,
                   frameon=False)  # inside the axes it hid the lower places
        fig.suptitle(f"The ranking under {sens['draws']} random weight vectors", fontsize=9)
    return fig
