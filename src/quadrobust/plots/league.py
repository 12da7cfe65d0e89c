"""League figures (Figure objects, no pyplot): an entry's error traces, the places, the
ranking's sensitivity to the weights."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quadrobust.plots.figures import STYLE, _color, _label


def entry_figure(title: str, flights: list[Any]) -> Figure:
    """|e_pos|(t) of every controller on one entry (the median over its completed runs)."""
    import matplotlib as mpl

    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(8, 3.2), layout="constrained")
        ax = fig.subplots()
        for i, f in enumerate(flights):
            if f.error.size:
                ax.plot(f.t, np.maximum(f.error, 1e-6), color=_color(f.controller, i),
                        label=_label(f.controller) + (f" ({f.failed}/{f.runs} failed)"
                                                      if f.failed else ""))
            else:
                ax.plot([], [], color=_color(f.controller, i),
                        label=f"{_label(f.controller)} (every run failed)")
        ax.set_yscale("log")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|position error| [m]" + (" (median over runs)"
                                                if flights and flights[0].runs > 1 else ""))
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7, ncols=4, loc="upper right")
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
        fig = Figure(figsize=(8, 3.0), layout="constrained")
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
            b.plot([k, k], [lo, hi], color=_color(n, k), linewidth=3)
            b.plot(k, sens["mean_place"][n], "ko", markersize=4)
            b.plot(k, place[order[k]], "r_", markersize=12)
        b.set_xticks(range(len(names)), [_label(n) for n in names], rotation=30, ha="right")
        b.set_ylabel("place (range, mean o, stated weights -)")
        b.invert_yaxis()
        fig.suptitle(f"The ranking under {sens['draws']} random weight vectors", fontsize=9)
    return fig
