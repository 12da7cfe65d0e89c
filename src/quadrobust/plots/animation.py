"""Animations of flights: the 3-D path, each vehicle at its attitude, the reference, a time
cursor; written frame by frame to an MP4 (ffmpeg from imageio-ffmpeg) or a GIF (Pillow).

Attitude (the project's convention, docs/equations.md): R is body to world, z up.
- Euler angles (every plant logs phi, theta, psi): ZYX, R = R_z(psi) R_y(theta) R_x(phi),
  whose third column is the thrust direction of the chapter's Eq. (1a)/(38) translational rows
  (c_phi s_theta c_psi + s_phi s_psi, c_phi s_theta s_psi - s_phi c_psi, c_phi c_theta);
  the same matrix as control/rotations.py: rotation_from_euler.
- A unit quaternion (qw, qx, qy, qz; Hamilton, body to world) where the rigid-body plant logged
  one: R(q) of Mahony, Kumar & Corke 2012 (Eq. 4), as model/plants/rigid_body.py: rotation.

The vehicle is the "+" rotor layout of the model (model/mixer.py): rotor 1 at +x_b (front,
drawn as a thick dark arm), 2 at -y_b, 3 at -x_b, 4 at +y_b; rotor discs in the body x-y plane.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from inspect import signature
from pathlib import Path

import numpy as np

from quadrobust.plots import style as S

SIGNATURE = b"written by quadrobust animate"  # in every file we write: --overwrite reads it
MAX_FPS = 120.0
MIN_FPS = 0.01  # a GIF frame lasts at most 655.35 s (16-bit centiseconds)
MAX_SPEED = 1000.0
MAX_FRAMES = 20000
HUBS = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
DISC_RADIUS = 0.45  # of the arm
VEHICLE_SHARE = 0.045  # the drawn arm is at least this share of the scene's largest extent
PATH_POINTS = 4000

Progress = Callable[[int, int, str], None]


@dataclass
class Flight:
    """One run's logged signals, as the animation needs them (rows of the log's t column)."""

    name: str
    label: str
    controller: str
    t: np.ndarray  # (n,)
    position: np.ndarray  # (n, 3) x, y, z [m]
    reference: np.ndarray  # (n, 3) x_ref, y_ref, z_ref [m]
    euler: np.ndarray  # (n, 3) phi, theta, psi [rad]
    quaternion: np.ndarray | None  # (n, 4) qw, qx, qy, qz where the plant logged it
    arm: float  # arm length [m] (vehicle.toml)
    stopped: bool = False  # the run did not finish (run.toml's status: diverged, ...)


# --- geometry -------------------------------------------------------------------------------


def rotation_zyx(phi, theta, psi) -> np.ndarray:
    """R = R_z(psi) R_y(theta) R_x(phi), body to world, shape (..., 3, 3) (docs/equations.md
    Eq. (1a): its third column is the chapter's thrust direction)."""
    sf, cf = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = np.sin(psi), np.cos(psi)
    rows = [[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf]]
    return np.moveaxis(np.array(rows, dtype=float), (0, 1), (-2, -1))


def rotation_quaternion(qw, qx, qy, qz) -> np.ndarray:
    """R(q) of a unit Hamilton quaternion, body to world (Mahony, Kumar & Corke 2012, Eq. 4)."""
    rows = [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]]
    return np.moveaxis(np.array(rows, dtype=float), (0, 1), (-2, -1))


def vehicle_outline(p: np.ndarray, r: np.ndarray, arm: float, n_disc: int = 16
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The drawn vehicle at position p with attitude R: (front, rest). front is (2, 3): the
    centre and rotor 1's hub, p + arm R e_x; rest is the other three arms and the four rotor
    discs as one polyline with NaN rows between the pieces."""
    hubs = p + arm * HUBS @ r.T
    a = np.linspace(0.0, 2.0 * np.pi, n_disc + 1)
    circle = DISC_RADIUS * arm * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    gap = np.full((1, 3), np.nan)
    pieces = []
    for hub in hubs[1:]:
        pieces += [np.stack([p, hub]), gap]
    for hub in hubs:
        pieces += [hub + circle @ r.T, gap]
    return np.stack([p, hubs[0]]), np.concatenate(pieces)


def frame_count(start: float, end: float, fps: float, speed: float) -> int:
    """N = floor((end - start) fps/speed) + 1, computed without building the grid (a window of
    1e300 s, or --speed 1e-300, gives a count to refuse, not an array too big to allocate)."""
    frames = (end - start) / (speed / fps) + 1e-9
    if not math.isfinite(frames):
        return MAX_FRAMES + 1 if frames > 0 else 1
    return int(math.floor(frames)) + 1


def frame_times(start: float, end: float, fps: float, speed: float) -> np.ndarray:
    """t_k = start + k speed/fps for k = 0..N-1, N = floor((end - start) fps/speed) + 1: a
    uniform grid of flight time, the last frame within one frame of `end`."""
    n = frame_count(start, end, fps, speed)
    if n > MAX_FRAMES:
        raise ValueError(f"{n} frames is more than {MAX_FRAMES}")
    return start + (speed / fps) * np.arange(n)


def time_decimals(fps: float, speed: float) -> int:
    """Decimals of the time text: enough that two frames never show the same time."""
    return max(1, math.ceil(-math.log10(speed / fps) - 1e-9))


def plain_text(text: str) -> str:
    """Text drawn as written: a '$' of a scenario's title or a run's name escaped, so matplotlib
    never reads it as mathtext (an unbalanced '$\\frac{$' raised at the first frame)."""
    return str(text).replace("$", r"\$")


def _finite(a: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(a) < 1e6, a, np.nan)  # a diverged run's tail is not drawn


def _interp(t: np.ndarray, t_log: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Columns of y at times t (linear; held at the log's ends)."""
    return np.stack([np.interp(t, t_log, y[:, j]) for j in range(y.shape[1])], axis=1)


def attitudes(f: Flight, times: np.ndarray) -> np.ndarray:
    """R at the frame times: the quaternion (sign made continuous, interpolated, normalised)
    where logged, else the Euler angles interpolated."""
    if f.quaternion is not None:
        q = f.quaternion.copy()
        flips = np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))
        q[1:] *= np.cumprod(np.where(flips < 0, -1.0, 1.0))[:, None]
        qi = _interp(times, f.t, q)
        qi /= np.linalg.norm(qi, axis=1, keepdims=True)
        return rotation_quaternion(*qi.T)
    e = _interp(times, f.t, f.euler)
    return rotation_zyx(*e.T)


# --- the scene ------------------------------------------------------------------------------


def scene_box(flights: list[Flight], start: float, end: float) -> tuple[np.ndarray, np.ndarray]:
    """Equal-scale limits: the reference and the flown paths in the window (points far off
    the reference, a diverging run's, left out), each axis at least a quarter of the largest."""
    f0 = flights[0]
    ref = _finite(f0.reference)
    centre = np.nanmean(ref, axis=0) if np.isfinite(ref).any() else np.zeros(3)
    pts = [ref]
    reach = max(float(np.nanmax(np.abs(ref - centre))) if np.isfinite(ref).any() else 0.0, 1.0)
    for f in flights:
        m = (f.t >= start) & (f.t <= end)
        p = _finite(f.position[m])
        pts.append(p[np.all(np.abs(p - centre) <= 3 * reach, axis=1)])
    allp = np.concatenate(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if allp.size == 0:  # nothing finite in the window: a box around the centre
        allp = np.stack([centre - 1.0, centre + 1.0])
    lo, hi = np.min(allp, axis=0), np.max(allp, axis=0)
    span = np.maximum(hi - lo, 0.25 * max(float(np.max(hi - lo)), 1e-3))
    mid = (lo + hi) / 2
    return mid - 0.55 * span, mid + 0.55 * span


class Scene:
    """The figure, its artists, and update(k) for frame k."""

    def __init__(self, flights: list[Flight], times: np.ndarray, title: str,
                 size: tuple[float, float], dpi: int, decimals: int) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import MaxNLocator

        self.times, self.decimals = times, decimals
        self.fig = Figure(figsize=size, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        lo, hi = scene_box(flights, float(times[0]), float(times[-1]))
        largest = float(np.max(hi - lo))
        arm_max = max(f.arm for f in flights)
        self.scale = max(1.0, math.ceil(VEHICLE_SHARE * largest / arm_max))
        reach = self.scale * arm_max * (1.0 + DISC_RADIUS)  # a vehicle at the edge stays inside
        lo, hi = lo - reach, hi + reach
        largest = float(np.max(hi - lo))
        ax = self.fig.add_axes((-0.03, 0.22, 0.80, 0.76), projection="3d")
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]),
               xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
        ax.set_box_aspect(tuple(hi - lo), zoom=0.92)  # equal scale on x, y and z
        for axis, side in zip((ax.xaxis, ax.yaxis, ax.zaxis), hi - lo, strict=True):
            # fewer ticks on a shorter axis, so their labels do not overlap
            axis.set_major_locator(MaxNLocator(nbins=max(3, round(6 * side / largest))))
        # lines leaving the box (a diverging run) are cut at it (matplotlib >= 3.10)
        self.clip = {"axlim_clip": True} if "axlim_clip" in signature(ax.plot).parameters \
            else {}
        ax.view_init(elev=24, azim=-58)
        self._draw_reference(ax, flights[0])
        self._draw_flights(ax, flights)
        self._draw_strip(flights)
        ax.legend(handles=self.handles, loc="upper left", bbox_to_anchor=(1.0, 0.98),
                  fontsize=7, frameon=False)
        self.fig.text(0.01, 0.975, plain_text(title), fontsize=8, va="top")
        note = f"vehicle drawn x{self.scale:g} (arm {arm_max:g} m); dark arm: front (rotor 1)"
        self.fig.text(0.755, 0.62, note, fontsize=6, va="top", wrap=True)
        self.clock = self.fig.text(0.755, 0.16, "", fontsize=11, va="center",
                                   family="monospace")
        self.moving = [*(it["path"] for it in self.items), self.ref_mark,
                       *(it[k] for it in self.items for k in ("body", "front")), self.cursor,
                       self.clock]
        for artist in self.moving:
            artist.set_animated(True)
        self._background = None

    def _draw_reference(self, ax, f0: Flight) -> None:
        sl = S.stride(f0.t.size, PATH_POINTS)
        ref = _finite(f0.reference[sl])
        kw = {k: v for k, v in S.REFERENCE.items() if k != "zorder"}
        self.handles = ax.plot(*ref.T, **{**kw, "lw": 0.9, "alpha": 0.45}, **self.clip)
        self.ref_now = _finite(_interp(self.times, f0.t, f0.reference))
        (self.ref_mark,) = ax.plot([], [], [], "x", color="black", ms=6, label="reference now")
        self.handles.append(self.ref_mark)

    def _draw_flights(self, ax, flights: list[Flight]) -> None:
        self.items = []
        t0, t1 = float(self.times[0]), float(self.times[-1])
        for i, f in enumerate(flights):
            c = S.color(f.controller, i)
            idx = np.flatnonzero((f.t >= t0) & (f.t <= t1))
            idx = idx[S.stride(idx.size, PATH_POINTS)]
            label = plain_text(f.label)
            if f.stopped:
                label += f" (stopped at {f.t[-1]:.2f} s)"
            elif f.t[-1] < t1 - 1e-9:
                label += f" (log ends {f.t[-1]:.2f} s)"
            (path,) = ax.plot([], [], [], color=c, ls=S.style(f.controller, i).linestyle,
                              lw=1.1, label=label, **self.clip)
            (body,) = ax.plot([], [], [], color=c, lw=1.3, **self.clip)
            (front,) = ax.plot([], [], [], color="0.1", lw=2.4, solid_capstyle="round",
                               **self.clip)
            self.handles.append(path)
            self.items.append({"path": path, "body": body, "front": front,
                               "tp": f.t[idx], "pp": _finite(f.position[idx]),
                               "p": _finite(_interp(self.times, f.t, f.position)),
                               "r": attitudes(f, self.times), "arm": f.arm * self.scale})

    def _draw_strip(self, flights: list[Flight]) -> None:
        ax = self.fig.add_axes((0.09, 0.075, 0.63, 0.14))
        t0, t1 = float(self.times[0]), float(self.times[-1])
        top = 0.0
        for i, f in enumerate(flights):
            m = (f.t >= t0) & (f.t <= t1)
            e = _finite(np.linalg.norm(f.position[m] - f.reference[m], axis=1))
            sl = S.stride(int(m.sum()), PATH_POINTS)
            ax.plot(f.t[m][sl], e[sl], color=S.color(f.controller, i), lw=0.9)
            if np.isfinite(e).any():
                top = max(top, float(np.nanmax(e)))
        ax.set(xlim=(t0, max(t1, t0 + 1e-6)), ylim=(0.0, 1.1 * top or 1.0),
               xlabel="t [s]", ylabel="|p - p_ref| [m]")
        ax.grid(alpha=0.3)
        self.cursor = ax.axvline(t0, color="black", lw=1.0)

    def update(self, k: int) -> None:
        t = float(self.times[k])
        for it in self.items:
            n = int(np.searchsorted(it["tp"], t, side="right"))
            pts = np.concatenate([it["pp"][:n], it["p"][k:k + 1]])
            it["path"].set_data_3d(*pts.T)
            front, rest = vehicle_outline(it["p"][k], it["r"][k], it["arm"])
            it["front"].set_data_3d(*front.T)
            it["body"].set_data_3d(*rest.T)
        self.ref_mark.set_data_3d(*self.ref_now[k:k + 1].T)
        self.cursor.set_xdata([t, t])
        self.clock.set_text(f"t = {t:.{self.decimals}f} s")

    def pixels(self) -> np.ndarray:
        """The frame's RGB pixels. The static parts (axes, panes, ticks, the reference, the
        strip's curves, the legend) are drawn once and kept; each frame restores them and
        draws only the moving artists on top (matplotlib's blitting)."""
        if self._background is None:
            self.canvas.draw()  # every artist not marked animated
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.canvas.restore_region(self._background)
        for artist in self.moving:
            artist.axes.draw_artist(artist) if artist.axes else self.fig.draw_artist(artist)
        rgb = np.asarray(self.canvas.buffer_rgba())[..., :3]
        h, w = rgb.shape[0] // 2 * 2, rgb.shape[1] // 2 * 2  # yuv420p wants even sides
        return np.ascontiguousarray(rgb[:h, :w])


# --- writing --------------------------------------------------------------------------------


def render(flights: list[Flight], out: Path, tmp: Path, times: np.ndarray, fps: float,
           speed: float, title: str, size: tuple[float, float], dpi: int,
           progress: Progress | None = None) -> int:
    """Draw every frame into `tmp` (.mp4 or .gif by out's extension); returns the frame
    count. The caller publishes tmp at out (animation_output.publish)."""
    import matplotlib as mpl

    from quadrobust.plots.animation_output import GifSink, Mp4Sink

    n = times.size
    with mpl.rc_context({**S.RC, "path.simplify": False}):
        scene = Scene(flights, times, title, size, dpi, time_decimals(fps, speed))
        sink = None
        try:
            for k in range(n):
                scene.update(k)
                frame = scene.pixels()
                if sink is None:
                    kind = Mp4Sink if out.suffix.lower() == ".mp4" else GifSink
                    sink = kind(tmp, frame.shape[1], frame.shape[0], fps)
                sink.write(frame)
                if progress is not None:
                    progress(k + 1, n, f"frames: t = {times[k]:.2f} s")
        finally:
            if sink is not None:
                sink.close()
    return n


def remove_quietly(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)
