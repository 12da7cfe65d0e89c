"""The one style table every figure uses: a colour, a line style and a marker per controller
(readable in greyscale and by colour-blind readers), the reference's and the onsets' styles, and
the drawing helpers that decimate what a figure cannot show.

Colours: the Okabe-Ito palette (Okabe and Ito 2008, "Color Universal Design"), safe for the
common colour-vision deficiencies; each controller also has its own dash pattern and marker, so
the figures read in greyscale too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

OKABE_ITO = {"orange": "#E69F00", "sky_blue": "#56B4E9", "bluish_green": "#009E73",
             "yellow": "#F0E442", "blue": "#0072B2", "vermillion": "#D55E00",
             "reddish_purple": "#CC79A7", "black": "#000000"}


@dataclass(frozen=True)
class Style:
    color: str
    linestyle: Any
    marker: str
    zorder: float
    hatch: str = ""  # the bars' fill pattern


# controller -> style; zorder: the chattering SMC underneath, the dashed lines above the solid
CONTROLLER_STYLE: dict[str, Style] = {
    "bsc": Style(OKABE_ITO["blue"], "-", "o", 3.0, ""),
    "smc": Style(OKABE_ITO["vermillion"], "-", "s", 2.0, "//"),
    "pidsmc": Style(OKABE_ITO["bluish_green"], (0, (4, 1.5)), "^", 4.0, ".."),
    "pid": Style(OKABE_ITO["orange"], (0, (6, 2, 1, 2)), "D", 3.5, "xx"),
    "se3": Style(OKABE_ITO["sky_blue"], (0, (1, 1)), "v", 3.6, "\\\\"),
    "stsmc": Style(OKABE_ITO["reddish_purple"], (0, (8, 2)), "P", 3.7, "++"),
    "adrc": Style("#A08400", (0, (3, 1, 1, 1, 1, 1)), "X", 3.8, "oo"),  # Okabe-Ito yellow, darker
    "lqr": Style("#555555", (0, (2, 2)), "*", 3.9, "--"),
}
FALLBACK_STYLES = (Style("#882255", (0, (5, 1, 1, 1)), "h", 3.95, "/"),
                   Style("#117733", (0, (1, 2)), "p", 3.95, "\\\\"),
                   Style("#332288", (0, (7, 1)), "<", 3.95, "|"),
                   Style("#999933", (0, (2, 1, 2, 3)), ">", 3.95, "-"))
LABELS = {"bsc": "BsC", "smc": "SMC", "pidsmc": "PIDSMC", "pid": "PID (PX4)", "se3": "SE(3)",
          "stsmc": "STSMC", "adrc": "ADRC", "lqr": "LQR"}

REFERENCE = {"color": "black", "lw": 1.5, "ls": (0, (7, 2, 1.5, 2)), "zorder": 10.0,
             "label": "reference"}
COMMAND = {"lw": 0.8, "alpha": 0.9}  # phi_d, theta_d: the controller's colour, thin, dotted
# the onsets solid grey: dotted they matched the dotted phi_d, theta_d commands in the legend
ONSET = {"color": "0.72", "lw": 0.75, "ls": "-", "zorder": 0.5, "label": "disturbance onset"}
LIMIT = {"color": "black", "lw": 1.1, "ls": (0, (4, 2)), "zorder": 9.0}
INFEASIBLE = {"color": OKABE_ITO["yellow"], "alpha": 0.35, "lw": 0, "zorder": 0.2}

RC = {"font.size": 8, "axes.grid": True, "grid.alpha": 0.3, "lines.linewidth": 1.0,
      "path.simplify": True}
PLOT_LIMIT = 1e150  # beyond it (a diverged run's last samples) a value is not drawn
MAX_POINTS = 2000  # per drawn line: a 7-inch axis at 130 dpi is ~900 pixels wide
MARKERS_PER_LINE = 10


def label(name: str) -> str:
    return LABELS.get(name, name)


def style(name: str, i: int = 0) -> Style:
    """The controller's style; a controller outside the table gets a fallback by its place."""
    return CONTROLLER_STYLE.get(name, FALLBACK_STYLES[i % len(FALLBACK_STYLES)])


def color(name: str, i: int = 0) -> str:
    return style(name, i).color


def line_kwargs(name: str, i: int, n_points: int, lw: float = 1.1) -> dict[str, Any]:
    """plot() keywords: colour, dashes, a marker every n/10 points (offset per controller so
    the markers of overlapping lines do not sit on each other), label and zorder."""
    s = style(name, i)
    step = max(1, n_points // MARKERS_PER_LINE)
    offset = (i * step) // 4 % step if step > 1 else 0
    return {"color": s.color, "ls": s.linestyle, "marker": s.marker, "ms": 3.5,
            "markevery": (offset, step), "lw": lw, "zorder": s.zorder, "label": label(name)}


def stride(n: int, max_points: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, -(-n // max_points)))


def bins(t: np.ndarray, y: np.ndarray, n_bins: int = MAX_POINTS // 2
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t_mid, min, max, mean) of y over n_bins equal runs of samples (the last bin shorter);
    NaN samples are left out of their bin."""
    n = t.size
    size = max(1, -(-n // n_bins))
    pad = (-n) % size
    yy = np.concatenate([y.astype(float), np.full(pad, np.nan)]).reshape(-1, size)
    tt = np.concatenate([t.astype(float), np.full(pad, np.nan)]).reshape(-1, size)
    with np.errstate(all="ignore"), _quiet():
        return (np.nanmean(tt, axis=1), np.nanmin(yy, axis=1), np.nanmax(yy, axis=1),
                np.nanmean(yy, axis=1))


class _quiet:
    """Silences numpy's 'All-NaN slice' warnings of a bin that holds only NaN."""

    def __enter__(self) -> None:
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc: object) -> None:
        self._ctx.__exit__(*exc)


def chatters(y: np.ndarray, n_bins: int = MAX_POINTS // 2, share: float = 0.05) -> bool:
    """True where the signal swings within a bin by more than `share` of its whole range in
    most bins: a line decimated by striding would alias it, an overplotted one paints a band."""
    finite = y[np.isfinite(y)]
    if finite.size < 4 * n_bins:
        return False
    span = float(finite.max() - finite.min())
    if span <= 0:
        return False
    _, lo, hi, _ = bins(np.arange(y.size, dtype=float), y, n_bins)
    width = hi - lo
    return bool(np.nanmedian(width) > share * span)


def draw_signal(ax: Any, t: np.ndarray, y: np.ndarray, name: str, i: int,
                lw: float = 1.1, with_label: bool = True,
                overrides: dict[str, Any] | None = None, envelope: bool = True) -> None:
    """One controller's signal over a whole run: a decimated line in its style, or, for a
    switching signal, its min-max envelope per bin (light; `envelope` False leaves it out)
    under its bin-mean line (thinner)."""
    with np.errstate(invalid="ignore"):
        y = np.where(np.abs(y) < PLOT_LIMIT, y, np.nan)  # a diverged run's tail: not drawn
    if chatters(y):
        tm, lo, hi, mean = bins(t, y)
        kw = {**line_kwargs(name, i, tm.size, 0.6 * lw), **(overrides or {})}
        if envelope:
            ax.fill_between(tm, lo, hi, color=kw["color"], alpha=0.25, lw=0, zorder=1.0,
                            rasterized=True)
        tt, yy = tm, mean
    else:
        sl = stride(t.size)
        tt, yy = t[sl], y[sl]
        kw = {**line_kwargs(name, i, tt.size, lw), **(overrides or {})}
    if not with_label:
        kw.pop("label")
    ax.plot(tt, yy, **kw)


def envelope_note(names: list[str], arrays: list[Any]) -> str:
    """'; shaded: min-max envelope per time bin of SMC (line: the bin mean)' naming the
    controllers drawn as envelopes; an entry of `arrays` is one signal or a list of them (a figure's panels: a
    controller is named where any of its signals is drawn as an envelope)."""
    def any_chatters(y: Any) -> bool:
        ys = y if isinstance(y, (list, tuple)) else [y]
        return any(chatters(np.asarray(v, dtype=float)) for v in ys)

    shown = [label(n) for n, y in zip(names, arrays, strict=True) if any_chatters(y)]
    return f"; shaded: min-max envelope per time bin of {', '.join(shown)} (line: the bin " \
        "mean)" if shown else ""


# matplotlib marker -> Plotly marker symbol (the interactive series of report.html)
PLOTLY_SYMBOL = {"o": "circle", "s": "square", "^": "triangle-up", "D": "diamond",
                 "v": "triangle-down", "P": "cross", "X": "x", "*": "star", "h": "hexagon",
                 "p": "pentagon", "<": "triangle-left", ">": "triangle-right"}


def plotly_dash(linestyle: Any, lw: float = 1.2) -> str:
    """A Plotly dash of a matplotlib line style: 'solid', or the on-off pattern in pixels
    (matplotlib's pattern is in line widths)."""
    if linestyle in ("-", "solid", None):
        return "solid"
    named = {"--": (0, (3.7, 1.6)), ":": (0, (1, 1.65)), "-.": (0, (6.4, 1.6, 1, 1.6))}
    _, pattern = named.get(linestyle, linestyle)
    return ",".join(f"{max(1.0, 1.5 * v * lw):.0f}px" for v in pattern)
