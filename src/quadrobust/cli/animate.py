"""`quadrobust animate DIR`: an MP4 or GIF of the flights in a results folder (docs/animation.md)."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path
from typing import Annotated

import typer

from quadrobust.cli import guard as G
from quadrobust.cli.common import app, progress_bar
from quadrobust.cli.guard import out as console
from quadrobust.errors import ConfigError

DEFAULT_NAME = "animation.mp4"
MIN_PIXELS, MAX_PIXELS = 64, 4096  # per side of a frame
MAX_GIF_FPS = 50.0  # GIF delays are whole centiseconds; browsers slow 10 ms frames down
WINDOW_TOL = 1e-9  # s


def _number(option: str, value: float | None, low: float, high: float, what: str,
            low_ok: bool = False) -> None:
    """value in (low, high], or [low, high] with low_ok; finite."""
    if value is not None and not (math.isfinite(value) and high >= value
                                  and (value >= low if low_ok else value > low)):
        raise ConfigError(option, f"must be {what}, got {value}")


def parse_size(text: str) -> tuple[float, float]:
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*[xX]\s*([0-9]*\.?[0-9]+)\s*", text)
    if not m:
        raise ConfigError("--size", f"must be WIDTHxHEIGHT in inches, e.g. 8x6; got {text!r}")
    w, h = float(m.group(1)), float(m.group(2))
    if not (0 < w <= 40 and 0 < h <= 40):
        raise ConfigError("--size", f"each side must be above 0 and at most 40 inches; got {text!r}")
    return w, h


def window(flights: list, start: float | None, end: float | None,
           limit: float | None) -> tuple[float, float]:
    """The seconds of flight shown: --start/--end, or --start and --duration-limit, inside the
    log (from its first to its last t over the runs shown)."""
    first = min(float(f.t[0]) for f in flights)
    last = max(float(f.t[-1]) for f in flights)
    span = f"the log runs from {first:g} to {last:g} s"
    if end is not None and limit is not None:
        raise ConfigError("--duration-limit", "give --end or --duration-limit, not both")
    _number("--duration-limit", limit, 0.0, math.inf, "a positive number of seconds")
    for option, value in (("--start", start), ("--end", end)):
        if value is not None and not math.isfinite(value):
            raise ConfigError(option, f"must be a finite number of seconds; got {value}")
    t0 = first if start is None else start
    if not first - WINDOW_TOL <= t0 < last:
        raise ConfigError("--start", f"{t0:g} s is outside the log; {span}")
    t1 = last if end is None else end
    if limit is not None:
        t1 = min(last, t0 + limit)
    if end is not None and not first < end <= last + WINDOW_TOL:
        raise ConfigError("--end", f"{end:g} s is outside the log; {span}")
    if t0 >= t1:
        raise ConfigError("--start", f"must be before --end; got start {t0:g} s, end {t1:g} s")
    return max(t0, first), min(t1, last)


@app.command()
def animate(
    folder: Annotated[Path, typer.Argument(
        metavar="DIR", help="a results folder written by run, compare or reproduce")],
    out_file: Annotated[Path | None, typer.Option(
        "--out", "-o", help=f"the animation: .mp4 (needs imageio-ffmpeg) or .gif, by its "
        f"extension; default DIR/{DEFAULT_NAME}")] = None,
    fps: Annotated[float, typer.Option(help="frames per second of the video")] = 30.0,
    speed: Annotated[float, typer.Option(
        help="playback speed: 1 real time, 2 twice as fast, 0.5 slow motion")] = 1.0,
    start: Annotated[float | None, typer.Option(
        help="first second of flight shown (default: the log's start)")] = None,
    end: Annotated[float | None, typer.Option(
        help="last second of flight shown (default: the log's end)")] = None,
    duration_limit: Annotated[float | None, typer.Option(
        help="show at most this many seconds of flight from --start")] = None,
    runs: Annotated[str | None, typer.Option(
        help="runs of a compare or reproduce folder, comma-separated folder names under runs/ "
             "(default: every baseline run of the first scenario)")] = None,
    dpi: Annotated[int, typer.Option(help="pixels per inch of --size")] = 100,
    size: Annotated[str, typer.Option(help="frame size WIDTHxHEIGHT in inches")] = "8x6",
    overwrite: Annotated[bool, typer.Option(
        help="replace an existing animation that quadrobust wrote (never any other file)")
    ] = False,
) -> None:
    """Animate the flights of a results folder: the 3-D paths, each vehicle at its attitude,
    the reference, and a time cursor over the position error; one vehicle per run."""
    from quadrobust.plots.animation import (
        MAX_FPS,
        MAX_FRAMES,
        MAX_SPEED,
        MIN_FPS,
        frame_count,
        frame_times,
        remove_quietly,
        render,
    )
    from quadrobust.plots.animation_output import check_output, publish, temporary_name
    from quadrobust.plots.animation_runs import folder_runs, labels, load_flight, select, title_of

    with G.guard():
        target = Path(out_file) if out_file is not None else Path(folder) / DEFAULT_NAME
        # at least MIN_FPS: a GIF delay is at most 655.35 s, and ffmpeg fails on tiny rates
        _number("--fps", fps, MIN_FPS, MAX_FPS, f"above 0: at least {MIN_FPS:g} (one frame every "
                f"{1 / MIN_FPS:g} s) and at most {MAX_FPS:g} frames per second", low_ok=True)
        if target.suffix.lower() == ".gif" and fps > MAX_GIF_FPS:
            raise ConfigError("--fps", f"a GIF plays at most {MAX_GIF_FPS:g} frames per second "
                              f"(its delays are whole centiseconds); got {fps:g}: lower --fps "
                              "or write an .mp4")
        _number("--speed", speed, 0.0, MAX_SPEED, f"above 0 and at most {MAX_SPEED:g}")
        inches = parse_size(size)
        G.whole("--dpi", dpi, 10, 600)
        pixels = (round(inches[0] * dpi), round(inches[1] * dpi))
        if not all(MIN_PIXELS <= p <= MAX_PIXELS for p in pixels):
            raise ConfigError("--size", f"{size} at --dpi {dpi} is {pixels[0]}x{pixels[1]} "
                              f"pixels; each side must be from {MIN_PIXELS} to {MAX_PIXELS}")
        study, available = folder_runs(folder)
        chosen = select(study, available, runs)
        check_output(target, overwrite)
        bar, update = progress_bar()
        with bar:
            flights = []
            for k, (info, label) in enumerate(zip(chosen, labels(chosen), strict=True)):
                update(k, len(chosen), f"runs: reading {info.name}")
                flights.append(load_flight(info, label))
            t0, t1 = window(flights, start, end, duration_limit)
            count = frame_count(t0, t1, fps, speed)
            if count > MAX_FRAMES:
                shown = str(count) if count < 10**12 else f"{float(count):.3g}"
                raise ConfigError("--fps", f"{shown} frames ({t1 - t0:g} s of flight at "
                                  f"--speed {speed:g} and --fps {fps:g}) is more than "
                                  f"{MAX_FRAMES}; raise --speed, lower --fps or shorten the "
                                  "window (--start, --end)")
            times = frame_times(t0, t1, fps, speed)
            title = f"{title_of(chosen[0])}  (speed x{speed:g})"
            tmp = temporary_name(target)
            started = time.perf_counter()
            try:
                n = render(flights, target, tmp, times, fps, speed, title, inches, dpi, update)
                publish(tmp, target, overwrite)
            finally:
                remove_quietly(tmp)  # after publish() it is gone already
        elapsed = time.perf_counter() - started
        console.print(f"wrote {G.printable(target)}: {n} frames, {n / fps:.2f} s at {fps:g} fps "
                      f"(flight {t0:g}-{t1:g} s at speed x{speed:g}), "
                      f"{target.stat().st_size / 1e6:.2f} MB, drawn in {elapsed:.1f} s",
                      soft_wrap=True, highlight=False)
