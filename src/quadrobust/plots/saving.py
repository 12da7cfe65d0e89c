"""Writing a Figure to PNG/PDF/SVG: the same figure gives the same bytes (no creation date),
and a diverged run's unplottable values are left out first."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from quadrobust.plots.style import PLOT_LIMIT

PNG_DPI = 130


def _drop_unplottable(fig: Figure) -> None:
    """A diverging run logs inf or values near the float range, on which matplotlib's tick
    computation fails: such points are not drawn (NaN), and the axes rescale to the rest."""
    for ax in fig.axes:
        changed = False
        for line in ax.get_lines():
            if hasattr(line, "get_data_3d"):
                data = [np.asarray(a, dtype=float) for a in line.get_data_3d()]
            else:
                data = [np.asarray(a, dtype=float) for a in line.get_data()]
            if not data[0].size:
                continue
            bad = np.zeros(data[0].shape, dtype=bool)
            for a in data:
                bad |= ~(np.abs(a) < PLOT_LIMIT)
            if bad.any():
                data = [np.where(bad, np.nan, a) for a in data]
                if hasattr(line, "set_data_3d"):
                    line.set_data_3d(*data)
                else:
                    line.set_data(*data)
                changed = True
        if changed:
            ax.relim()
            ax.autoscale_view()
            ys = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
            if not any(np.any(np.isfinite(y)) for y in ys) and not hasattr(ax, "get_zlim"):
                ax.set_ylim(-1.0, 1.0)  # nothing left to draw: a neutral axis


def save(fig: Figure, stem: Path, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    _drop_unplottable(fig)
    out = []
    for k, fmt in enumerate(formats):
        if k == 1 and fig.get_layout_engine() is not None:
            fig.set_layout_engine("none")  # keep the first save's layout: it costs a second
        path = stem.with_suffix(f".{fmt}")
        # no creation date in the file: the same figures give the same bytes (docs/cluster.md)
        meta = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(fmt)
        fig.savefig(path, dpi=PNG_DPI if fmt == "png" else None, metadata=meta)
        out.append(path)
    return out
