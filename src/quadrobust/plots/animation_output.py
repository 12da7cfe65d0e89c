"""Where an animation goes: the checks made before any frame is drawn, the two encoders (MP4
through imageio-ffmpeg's ffmpeg, GIF through Pillow, both written frame by frame in constant
memory), and the publication of the finished temporary file under its name.

Rules (as io/folder.py for results folders): nothing is written on bad input; an existing file
is replaced only with --overwrite and only when it carries SIGNATURE (an animation quadrobust
wrote); frames go to a hidden temporary file beside the output, renamed to the output's name
once complete, so a killed command never leaves a half file under that name.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

import numpy as np

from quadrobust.errors import ConfigError, OutputExistsError, PublishError
from quadrobust.io.folder import check_writable, rename_noreplace
from quadrobust.io.new_file import check_name_length, temporary_beside
from quadrobust.plots.animation import SIGNATURE

EXTENSIONS = (".mp4", ".gif")
FFMPEG_HINT = "pip install 'quadrobust[animate]'"
_PEEK = 1 << 18  # bytes read at each end of a file when looking for SIGNATURE


def ffmpeg_exe() -> str:
    """imageio-ffmpeg's ffmpeg, or a ConfigError saying how to install it."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as exc:
        raise ConfigError("--out", f"writing an .mp4 needs ffmpeg from imageio-ffmpeg, which "
                          f"is not available ({exc}): {FFMPEG_HINT}; a .gif needs nothing "
                          "more") from None


def written_by_us(path: Path) -> bool:
    """True for a plain file that carries SIGNATURE (MP4: the comment tag in its moov box,
    at the start; GIF: the comment extension after the header)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(_PEEK)
            size = os.fstat(fh.fileno()).st_size
            fh.seek(max(0, size - _PEEK))
            tail = fh.read(_PEEK)
    except OSError:
        return False
    return SIGNATURE in head or SIGNATURE in tail


def check_output(out: Path, overwrite: bool) -> None:
    """Refuse, before anything is drawn, an output this command must not write or replace."""
    suffix = out.suffix.lower()
    check_name_length(out, "--out", f"{out.name[:40]}...")
    if suffix not in EXTENSIONS:
        raise ConfigError("--out", f"{out}: unknown extension {out.suffix or '(none)'!r}; give "
                          "a file name ending in .mp4 (video) or .gif")
    if suffix == ".mp4":
        ffmpeg_exe()
    if out.is_symlink():
        raise OutputExistsError(f"{out}: is a symbolic link; give a plain file as --out")
    if out.exists():
        if not out.is_file():
            raise OutputExistsError(f"{out}: exists and is not a file; choose another --out")
        if not overwrite:
            raise OutputExistsError(f"{out}: exists; pass --overwrite to replace an animation "
                                    "quadrobust wrote, or choose another --out")
        if not written_by_us(out):
            raise OutputExistsError(f"{out}: not replaced: it is not an animation quadrobust "
                                    f"wrote (no {SIGNATURE.decode()!r} mark in it); --overwrite "
                                    "only replaces those. Move it yourself or choose another "
                                    "--out")
    parent = out.absolute().parent
    if not parent.is_dir():
        raise ConfigError("--out", f"{out}: the folder {parent} does not exist; create it "
                          "first or choose another --out")
    check_writable(out)


def temporary_name(out: Path) -> Path:
    """A hidden, empty file beside the output, with its extension (ffmpeg picks the format by
    it): `.NAME.partial-PID-XXXXXXXX.mp4`, NAME cut to 64 characters (io/new_file.py)."""
    return temporary_beside(out, f".{out.stem[:64]}.partial-{os.getpid()}-", out.suffix)


def publish(tmp: Path, out: Path, overwrite: bool) -> None:
    """Rename the complete tmp to out. Without --overwrite never over a file that appeared
    meanwhile (the result is kept beside it, and the error says where); with it, only over
    an animation quadrobust wrote (checked again now)."""
    if overwrite and os.path.lexists(out):
        if out.is_symlink() or not out.is_file() or not written_by_us(out):
            kept = _keep_aside(tmp, out)
            raise PublishError(f"{out}: changed while this animation was drawn and is not one "
                               f"quadrobust wrote; left untouched, the animation was kept at "
                               f"{kept}")
        os.replace(tmp, out)
        return
    try:
        rename_noreplace(tmp, out)
    except FileExistsError:
        kept = _keep_aside(tmp, out)
        raise PublishError(f"{out}: appeared while this animation was drawn and was left "
                           f"untouched; the animation was kept at {kept}") from None


def _keep_aside(tmp: Path, out: Path) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(1000):
        kept = out.with_name(f"{out.stem}.kept-{stamp}{f'-{k}' if k else ''}{out.suffix}")
        with contextlib.suppress(FileExistsError):
            rename_noreplace(tmp, kept)
            return kept
    return tmp


class Mp4Sink:
    """H.264 in MP4 (yuv420p, CRF 23, one encoder thread: the same frames give the same file),
    the signature in the comment tag, the index at the front (+faststart)."""

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg

        self._gen = imageio_ffmpeg.write_frames(
            str(path), (width, height), pix_fmt_in="rgb24", pix_fmt_out="yuv420p", fps=fps,
            quality=None, codec="libx264", macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", "23", "-preset", "medium", "-threads", "1", "-metadata",
                           f"comment={SIGNATURE.decode()}", "-movflags", "+faststart"])
        self._gen.send(None)

    def write(self, frame: np.ndarray) -> None:
        self._gen.send(frame)

    def close(self) -> None:
        self._gen.close()


class GifSink:
    """GIF89a, looping, one palette (from the first frame; the figure's colours are all in
    it), each later frame only the rectangle that changed. Delays are whole centiseconds in
    GIF: frame k lasts round(100 (k+1)/fps) - round(100 k/fps) cs, so N frames last N/fps
    to 10 ms."""

    def __init__(self, path: Path, width: int, height: int, fps: float) -> None:
        # the temporary file temporary_name() created: never through a link put in its place
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0),
                     0o666)
        self._fh = os.fdopen(fd, "wb")  # closed in close()
        self._fps, self._k, self._prev, self._palette = fps, 0, None, None

    def _delay_ms(self) -> int:
        k, fps = self._k, self._fps
        return 10 * (round(100 * (k + 1) / fps) - round(100 * k / fps))

    def write(self, frame: np.ndarray) -> None:
        from PIL import GifImagePlugin, Image

        rgb = Image.fromarray(frame)
        if self._palette is None:
            # method 0 = median cut, dither 0 = none (as integers: Pillow < 9.1 has no enums)
            self._palette = rgb.quantize(colors=255, method=0, dither=0)
            header, _ = GifImagePlugin.getheader(self._palette, None,
                                                 {"loop": 0, "comment": SIGNATURE})
            for chunk in header:
                self._fh.write(chunk)
        image = rgb.quantize(palette=self._palette, dither=0)
        box = (0, 0, frame.shape[1], frame.shape[0])
        if self._prev is not None:
            rows = np.flatnonzero(np.any(frame != self._prev, axis=(1, 2)))
            cols = np.flatnonzero(np.any(frame != self._prev, axis=(0, 2)))
            # an unchanged frame still gets one pixel, so the frame count is what was drawn
            box = ((int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
                   if rows.size else (0, 0, 1, 1))
        part = image.crop(box) if box != (0, 0, frame.shape[1], frame.shape[0]) else image
        for chunk in GifImagePlugin.getdata(part, box[:2], duration=self._delay_ms(),
                                            disposal=1):
            self._fh.write(chunk)
        self._prev, self._k = frame, self._k + 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.write(b";")  # the GIF trailer
            self._fh.close()
