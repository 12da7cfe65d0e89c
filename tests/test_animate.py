"""`quadrobust animate`: frame counts and durations of the MP4 and the GIF, the drawn vehicle's
geometry against closed-form rotations, every bad input (exit 2, its message, nothing written)
and --overwrite (only an animation quadrobust wrote is replaced)."""

from __future__ import annotations

import hashlib
import math
import shutil
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from quadrobust.cli import app
from quadrobust.plots.animation import (
    SIGNATURE,
    Scene,
    attitudes,
    frame_times,
    rotation_quaternion,
    rotation_zyx,
    vehicle_outline,
)
from quadrobust.plots.animation_output import GifSink
from quadrobust.plots.animation_runs import folder_runs, load_flight

runner = CliRunner()
SMALL = ["--size", "4x3", "--dpi", "40"]  # 160 x 120 pixels: fast
DURATION = 2.0  # s of flight in the folders below


def _cli(args: list[str]):
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("anim") / "c1"
    r = _cli(["compare", "scenario1", "--duration", DURATION, "--controllers", "bsc,smc",
              "-o", out])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="module")
def rigid(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("anim") / "r2"
    r = _cli(["run", "scenario2", "-c", "pidsmc", "--duration", DURATION, "--plant",
              "rigid_body", "-o", out])
    assert r.exit_code == 0, r.output
    return out


def _listing(*folders: Path) -> dict[str, str]:
    """Every file under the folders with its SHA-256: 'nothing written' compares these."""
    seen = {}
    for folder in folders:
        for p in sorted(folder.rglob("*")) if folder.exists() else []:
            seen[str(p)] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return seen


def _mp4(path: Path) -> tuple[int, float]:
    return imageio_ffmpeg.count_frames_and_secs(str(path))


# --- frame counts and durations ---------------------------------------------------------


@pytest.mark.parametrize(("fps", "speed"), [(10.0, 1.0), (12.0, 2.0)])
def test_mp4_frame_count_and_duration(study: Path, tmp_path: Path, fps: float,
                                      speed: float) -> None:
    out = tmp_path / "a.mp4"
    r = _cli(["animate", study, "-o", out, "--fps", fps, "--speed", speed, *SMALL])
    assert r.exit_code == 0, r.output
    n, secs = _mp4(out)
    assert abs(n - DURATION * fps / speed) <= 1.0
    assert n == math.floor(DURATION * fps / speed) + 1  # both ends of the flight shown
    assert abs(secs - n / fps) <= 1.0 / fps
    assert SIGNATURE in out.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mp4"]  # no temporary file left


def test_gif_frame_count_and_delays(study: Path, tmp_path: Path) -> None:
    out = tmp_path / "a.gif"
    assert _cli(["animate", study, "-o", out, "--fps", 10, *SMALL]).exit_code == 0
    with Image.open(out) as im:
        assert im.n_frames == 21
        delays = []
        for k in range(im.n_frames):
            im.seek(k)
            delays.append(im.info["duration"])
    assert delays == [100] * 21
    # 30 fps: delays are whole centiseconds, 30 or 40 ms, adding up to N/fps within 10 ms
    out2 = tmp_path / "b.gif"
    assert _cli(["animate", study, "-o", out2, "--fps", 30, "--speed", 2, *SMALL]).exit_code == 0
    with Image.open(out2) as im:
        n = im.n_frames
        delays = []
        for k in range(n):
            im.seek(k)
            delays.append(im.info["duration"])
    assert n == 31
    assert set(delays) <= {30, 40}
    assert abs(sum(delays) - 1000 * n / 30) <= 10


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_same_folder_same_file(study: Path, tmp_path: Path, suffix: str) -> None:
    a, b = tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"
    for out in (a, b):
        assert _cli(["animate", study, "-o", out, "--fps", 5, *SMALL]).exit_code == 0
    assert a.read_bytes() == b.read_bytes()


def test_gif_frames_decode_to_what_was_drawn(tmp_path: Path) -> None:
    """Delta frames (only the changed rectangle) on one palette: every decoded frame is the
    frame drawn, pixel for pixel, for frames of at most 255 colours."""
    rng = np.random.default_rng(7)
    colours = rng.integers(0, 256, size=(40, 3), dtype=np.uint8)
    frames = [colours[rng.integers(0, 40, size=(30, 50))] for _ in range(2)]
    same = frames[-1].copy()
    moved = same.copy()
    moved[5:9, 20:31] = colours[3]
    frames += [same, moved]  # an unchanged frame, then a small change
    path = tmp_path / "x.gif"
    sink = GifSink(path, 50, 30, 20.0)
    for f in frames:
        sink.write(f)
    sink.close()
    with Image.open(path) as im:
        assert im.n_frames == len(frames)
        for k, f in enumerate(frames):
            im.seek(k)
            np.testing.assert_array_equal(np.asarray(im.convert("RGB")), f)
            assert im.info["duration"] == 50


def test_frame_grid_closed_form() -> None:
    t = frame_times(0.0, 2.0, 30.0, 1.0)
    assert t.size == 61
    np.testing.assert_allclose(np.diff(t), 1.0 / 30.0, rtol=0, atol=1e-12)
    assert t[0] == 0.0 and abs(t[-1] - 2.0) < 1e-12
    t = frame_times(1.0, 2.05, 10.0, 0.5)  # 21 steps of 0.05 s, the last within a frame
    assert t.size == 22 and t[-1] <= 2.05 + 1e-12


# --- geometry ----------------------------------------------------------------------------

ATTITUDES = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.2, 0.7, -2.9), (0.05, 1.4, 0.5)]


@pytest.mark.parametrize(("phi", "theta", "psi"), ATTITUDES)
def test_drawn_arms_are_the_rotated_body_axes(phi: float, theta: float, psi: float) -> None:
    expected = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()  # intrinsic z-y'-x''
    r = rotation_zyx(phi, theta, psi)
    np.testing.assert_allclose(r, expected, rtol=0, atol=1e-12)
    # its third column is the thrust direction of the chapter's Eq. (1a)
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    np.testing.assert_allclose(r[:, 2], [cf * st * cp + sf * sp, cf * st * sp - sf * cp,
                                         cf * ct], rtol=0, atol=1e-12)
    p, arm = np.array([1.0, -2.0, 3.0]), 0.7
    front, rest = vehicle_outline(p, r, arm)
    np.testing.assert_allclose(front[0], p, rtol=0, atol=1e-12)
    np.testing.assert_allclose((front[1] - front[0]) / arm, expected[:, 0], rtol=0, atol=1e-12)
    # rotor 2 at -y_b (model/mixer.py), the first arm of the rest
    np.testing.assert_allclose((rest[1] - rest[0]) / arm, -expected[:, 1], rtol=0, atol=1e-12)
    # every rotor disc lies in the body x-y plane: normal to the body z axis
    discs = rest[np.all(np.isfinite(rest), axis=1)][6:]
    hubs = p + arm * np.array([[1, 0, 0], [0, -1, 0], [-1, 0, 0], [0, 1, 0]]) @ expected.T
    offsets = discs.reshape(4, -1, 3) - hubs[:, None, :]
    np.testing.assert_allclose(offsets @ expected[:, 2], 0.0, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("phi", "theta", "psi"), ATTITUDES)
def test_quaternion_rotation_matches_closed_form(phi: float, theta: float, psi: float) -> None:
    rot = Rotation.from_euler("ZYX", [psi, theta, phi])
    x, y, z, w = rot.as_quat()  # scalar last
    np.testing.assert_allclose(rotation_quaternion(w, x, y, z), rot.as_matrix(), rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(rotation_quaternion(w, x, y, z), rotation_zyx(phi, theta, psi),
                               rtol=0, atol=1e-12)


def test_rigid_body_run_is_drawn_from_its_quaternion(rigid: Path) -> None:
    study_folder, infos = folder_runs(rigid)
    assert not study_folder
    f = load_flight(infos[0], "PIDSMC")
    assert f.quaternion is not None
    r = attitudes(f, f.t)  # at the logged times: no interpolation
    np.testing.assert_allclose(r, rotation_quaternion(*f.quaternion.T), rtol=0, atol=1e-12)
    # the angles the plant logged are the ZYX angles of that quaternion (docs/equations.md)
    np.testing.assert_allclose(r, rotation_zyx(*f.euler.T), rtol=0, atol=1e-9)


def test_scene_has_equal_scale_and_a_visible_vehicle(study: Path) -> None:
    _, infos = folder_runs(study)
    flights = [load_flight(i, i.controller) for i in infos]
    times = frame_times(0.0, DURATION, 10.0, 1.0)
    scene = Scene(flights, times, "t", (4.0, 3.0), 40, 1)
    ax = scene.fig.axes[0]
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    box = np.asarray(ax.get_box_aspect())
    np.testing.assert_allclose(box / box.max(), spans / spans.max(), rtol=1e-9)
    assert scene.items[0]["arm"] >= 0.045 * spans.max() - 1e-12  # drawn at least 4.5 % of it
    assert ax.get_xlabel() == "x [m]" and ax.get_zlabel() == "z [m]"


# --- bad input ---------------------------------------------------------------------------


def _bad_folders(tmp_path: Path, study: Path) -> dict[str, Path]:
    incomplete = tmp_path / "incomplete"
    incomplete.mkdir()
    (incomplete / "timeseries.csv").write_text("t,x\n0,0\n")
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "COMPLETE").write_text("complete\n")
    broken = tmp_path / "broken"
    shutil.copytree(study / "runs" / "scenario1__baseline__bsc", broken)
    lines = (broken / "timeseries.csv").read_text().splitlines()
    cut = [",".join(c for j, c in enumerate(line.split(",")) if j != 1) for line in lines[:50]]
    (broken / "timeseries.csv").write_text("\n".join(cut) + "\n")  # column x gone
    return {"incomplete": incomplete, "empty": empty, "broken": broken}


BAD = [
    ("missing DIR", "{tmp}/nowhere", [], ["DIR", "does not exist"]),
    ("not a results folder", "{incomplete}", [], ["not a complete quadrobust results folder"]),
    ("no time series", "{empty}", [], ["DIR", "holds no time series"]),
    ("broken series", "{broken}", [], ["timeseries.csv", "has no column x"]),
    ("extension", "{study}", ["-o", "{tmp}/a.avi"], ["--out", "unknown extension '.avi'"]),
    ("no extension", "{study}", ["-o", "{tmp}/a"], ["--out", "unknown extension"]),
    ("out folder missing", "{study}", ["-o", "{tmp}/no/a.mp4"], ["--out", "does not exist"]),
    ("fps zero", "{study}", ["--fps", "0"], ["--fps", "above 0"]),
    ("fps negative", "{study}", ["--fps", "-5"], ["--fps", "above 0"]),
    ("fps absurd", "{study}", ["--fps", "1e9"], ["--fps", "at most 120"]),
    ("fps nan", "{study}", ["--fps", "nan"], ["--fps"]),
    ("gif fps", "{study}", ["--fps", "60", "-o", "{tmp}/a.gif"], ["--fps", "GIF"]),
    ("speed zero", "{study}", ["--speed", "0"], ["--speed", "above 0"]),
    ("start after end", "{study}", ["--start", "1.5", "--end", "1"], ["--start", "before --end"]),
    ("start equals end", "{study}", ["--start", "1", "--end", "1"], ["--start", "before --end"]),
    ("start outside", "{study}", ["--start", "5"], ["--start", "outside the log", "0 to 2 s"]),
    ("negative start", "{study}", ["--start", "-1"], ["--start", "outside the log"]),
    ("end outside", "{study}", ["--end", "3"], ["--end", "outside the log"]),
    ("end and limit", "{study}", ["--end", "1", "--duration-limit", "1"], ["not both"]),
    ("limit zero", "{study}", ["--duration-limit", "0"], ["--duration-limit", "positive"]),
    ("unknown run", "{study}", ["--runs", "nope"],
     ["--runs", "no run named 'nope'", "available: scenario1__baseline__bsc, "
      "scenario1__baseline__smc"]),
    ("run twice", "{study}", ["--runs", "scenario1__baseline__bsc,scenario1__baseline__bsc"],
     ["--runs", "named twice"]),
    ("runs of one run", "{rigid}", ["--runs", "x"], ["--runs", "one run's folder"]),
    ("size", "{study}", ["--size", "8by6"], ["--size", "WIDTHxHEIGHT"]),
    ("size too big", "{study}", ["--size", "40x40", "--dpi", "600"], ["--size", "pixels"]),
    ("dpi", "{study}", ["--dpi", "0"], ["--dpi", "whole number from 10"]),
    ("too many frames", "{study}", ["--speed", "0.001"], ["--fps", "more than 20000"]),
]


@pytest.mark.parametrize(("case", "folder", "extra", "words"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_exit_2_nothing_written(study: Path, rigid: Path, tmp_path: Path, case: str,
                                          folder: str, extra: list[str],
                                          words: list[str]) -> None:
    names = {"tmp": tmp_path, "study": study, "rigid": rigid, **_bad_folders(tmp_path, study)}
    before = _listing(tmp_path, study, rigid)
    args = [a.format(**names) for a in ["animate", folder, *SMALL, *extra]]
    r = _cli(args)
    assert r.exit_code == 2, (case, r.output)
    text = " ".join(r.output.split())
    for w in words:
        assert w in text, (case, w, text)
    assert _listing(tmp_path, study, rigid) == before


def test_mp4_without_imageio_ffmpeg(study: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    r = _cli(["animate", study, "-o", tmp_path / "a.mp4", *SMALL])
    assert r.exit_code == 2
    assert "pip install 'quadrobust[animate]'" in " ".join(r.output.split())
    assert list(tmp_path.iterdir()) == []
    r = _cli(["animate", study, "-o", tmp_path / "a.gif", "--fps", 5, *SMALL])
    assert r.exit_code == 0, r.output  # a GIF needs no ffmpeg
    assert (tmp_path / "a.gif").is_file()


# --- where it writes, and --overwrite ------------------------------------------------------


def test_default_output_and_overwrite(rigid: Path, tmp_path: Path) -> None:
    folder = tmp_path / "run"
    shutil.copytree(rigid, folder)
    args = ["animate", folder, "--fps", 5, *SMALL]
    assert _cli(args).exit_code == 0
    out = folder / "animation.mp4"
    assert _mp4(out)[0] == 11
    first = out.read_bytes()
    r = _cli(args + ["--fps", 4])
    assert r.exit_code == 2 and "pass --overwrite" in " ".join(r.output.split())
    assert out.read_bytes() == first
    r = _cli(args + ["--fps", 4, "--overwrite"])
    assert r.exit_code == 0, r.output
    assert _mp4(out)[0] == 9  # replaced: 2 s at 4 fps
    assert sorted(p.name for p in folder.iterdir() if p.name.startswith(".")) == []


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_overwrite_never_replaces_a_foreign_file(study: Path, tmp_path: Path,
                                                 suffix: str) -> None:
    foreign = tmp_path / f"holiday{suffix}"
    foreign.write_bytes(b"not ours" * 100)
    folder = tmp_path / f"folder{suffix}"
    folder.mkdir()
    link = tmp_path / f"link{suffix}"
    link.symlink_to(foreign)
    before = _listing(tmp_path)
    for target, words in ((foreign, "not an animation quadrobust wrote"),
                          (folder, "is not a file"), (link, "symbolic link")):
        r = _cli(["animate", study, "-o", target, "--overwrite", "--fps", 5, *SMALL])
        assert r.exit_code == 2, r.output
        assert words in " ".join(r.output.split())
    assert _listing(tmp_path) == before
    ours = tmp_path / f"ours{suffix}"
    assert _cli(["animate", study, "-o", ours, "--fps", 5, *SMALL]).exit_code == 0
    r = _cli(["animate", study, "-o", ours, "--fps", 4, "--overwrite", *SMALL])
    assert r.exit_code == 0, r.output  # an animation of ours is replaced


def test_interrupted_leaves_nothing(study: Path, tmp_path: Path, monkeypatch) -> None:
    calls = []

    def stop(self, k: int) -> None:
        calls.append(k)
        if k == 3:
            raise KeyboardInterrupt
        original(self, k)

    original = Scene.update
    monkeypatch.setattr(Scene, "update", stop)
    r = _cli(["animate", study, "-o", tmp_path / "a.mp4", "--fps", 10, *SMALL])
    assert r.exit_code == 130
    assert calls == [0, 1, 2, 3]
    assert list(tmp_path.iterdir()) == []  # no file under the name, no temporary one


def test_runs_option_selects(study: Path, tmp_path: Path) -> None:
    out = tmp_path / "one.gif"
    r = _cli(["animate", study, "--runs", "scenario1__baseline__smc", "-o", out, "--fps", 5,
              "--start", 0.5, "--duration-limit", 1.0, *SMALL])
    assert r.exit_code == 0, r.output
    with Image.open(out) as im:
        assert im.n_frames == 6  # 0.5 .. 1.5 s at 5 fps


def test_diverged_run_is_animated_up_to_its_stop(make_scenario, tmp_path: Path) -> None:
    scenario = make_scenario(duration="4.0", disturbance='x = "t*t*t*2000"')
    folder = tmp_path / "runaway"
    r = _cli(["run", scenario, "-c", "bsc", "-o", folder])
    assert r.exit_code == 1, r.output  # diverged; its folder is written
    _, infos = folder_runs(folder)
    f = load_flight(infos[0], "BsC")
    assert f.stopped and f.t[-1] < 4.0
    out = tmp_path / "runaway.mp4"
    assert _cli(["animate", folder, "-o", out, "--fps", 10, *SMALL]).exit_code == 0
    assert _mp4(out)[0] == math.floor(f.t[-1] * 10 + 1e-9) + 1
    scene = Scene([f], frame_times(0.0, float(f.t[-1]), 10.0, 1.0), "t", (4.0, 3.0), 40, 1)
    texts = [t.get_text() for t in scene.fig.axes[0].get_legend().get_texts()]
    assert f"BsC (stopped at {f.t[-1]:.2f} s)" in texts


# --- review of the 0.8.0 inputs ----------------------------------------------------------


def _tampered(rigid: Path, tmp_path: Path, change) -> Path:
    folder = tmp_path / "tampered"
    shutil.copytree(rigid, folder)
    lines = (folder / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    change(header, rows)
    (folder / "timeseries.csv").write_text(
        "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n")
    return folder


def _set(names, value):
    def change(header, rows):
        for r in rows:
            for n in names:
                r[header.index(n)] = value
    return change


@pytest.mark.parametrize(("names", "value"), [
    (("x", "y", "z"), "nan"), (("x", "y", "z"), "1e300"), (("x", "y", "z"), "inf"),
    (("x_ref", "y_ref", "z_ref"), "nan"),
])
def test_series_with_nothing_drawable_is_refused_not_a_traceback(rigid: Path, tmp_path: Path,
                                                                 names, value) -> None:
    """All positions NaN, inf or 1e300 (beyond the drawn 1e6): it was a ValueError traceback
    ('cannot convert float NaN to integer') from the scene's box."""
    folder = _tampered(rigid, tmp_path, _set(names, value))
    before = _listing(tmp_path)
    r = _cli(["animate", folder, "-o", tmp_path / "a.gif", "--fps", 5, *SMALL])
    assert r.exit_code == 2, r.output
    text = " ".join(r.output.split())
    assert "timeseries.csv" in text and f"columns {', '.join(names)}" in text
    assert _listing(tmp_path) == before


@pytest.mark.parametrize("args", [["--speed", "1e-300"], ["--speed", "1e-200", "--fps", "50"]])
def test_an_astronomical_frame_count_is_refused_before_allocating(study: Path, tmp_path: Path,
                                                                  args) -> None:
    """It was 'ValueError: Maximum allowed size exceeded' from np.arange (a traceback)."""
    r = _cli(["animate", study, "-o", tmp_path / "a.gif", *args, *SMALL])
    assert r.exit_code == 2, r.output
    text = " ".join(r.output.split())
    assert "--fps" in text and "more than 20000" in text and len(text) < 400
    assert list(tmp_path.iterdir()) == []


def test_a_log_with_huge_times_is_refused_by_its_frame_count(rigid: Path, tmp_path: Path):
    def scale_t(header, rows):
        j = header.index("t")
        for r in rows:
            r[j] = repr(float(r[j]) * 1e300)
    folder = _tampered(rigid, tmp_path, scale_t)
    r = _cli(["animate", folder, "-o", tmp_path / "a.gif", *SMALL])
    assert r.exit_code == 2 and "more than 20000" in r.output, r.output
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_tiny_fps_is_refused(study: Path, tmp_path: Path, suffix: str) -> None:
    """--fps 0.001: the GIF's 16-bit delay overflowed (OverflowError traceback); --fps 1e-300
    failed inside ffmpeg (exit 74)."""
    for fps in ("0.001", "1e-300"):
        r = _cli(["animate", study, "-o", tmp_path / f"a{suffix}", "--fps", fps, *SMALL])
        assert r.exit_code == 2, r.output
        assert "--fps" in r.output and "at least 0.01" in r.output
    assert list(tmp_path.iterdir()) == []


def test_a_long_output_name_is_written_and_an_overlong_one_refused(rigid: Path,
                                                                   tmp_path: Path) -> None:
    """A 250-byte name is legal; the temporary '.NAME.partial-PID.gif' was over 255 bytes
    (exit 74). A name over the limit is bad input: exit 2."""
    ok = tmp_path / ("z" * 246 + ".gif")
    r = _cli(["animate", rigid, "-o", ok, "--fps", 2, *SMALL])
    assert r.exit_code == 0, r.output
    bad = tmp_path / ("z" * 260 + ".gif")
    r = _cli(["animate", rigid, "-o", bad, "--fps", 2, *SMALL])
    assert r.exit_code == 2 and "--out" in r.output and "at most 255" in r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [ok.name]


def test_a_link_planted_at_the_temporary_name_is_never_written_through(rigid: Path,
                                                                       tmp_path: Path) -> None:
    """The temporary file was `.NAME.partial-PID.gif`, opened "wb": a link planted there had
    its target truncated and overwritten. Now it is created O_EXCL under a random name."""
    import os

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / f".a.partial-{os.getpid()}.gif").symlink_to(victim)
    r = _cli(["animate", rigid, "-o", tmp_path / "a.gif", "--fps", 2, *SMALL])
    assert r.exit_code == 0, r.output
    assert victim.read_text() == "precious\n"
    assert not [p for p in tmp_path.iterdir() if ".partial-" in p.name and not p.is_symlink()]


def test_a_dollar_in_the_title_or_a_run_name_is_drawn_as_text(rigid: Path, tmp_path: Path):
    """A scenario title 'bad $\\frac{$' was parsed as mathtext: ParseSyntaxException (a
    traceback) at the first frame, after the temporary file was opened."""
    import re

    from quadrobust.plots.animation import plain_text

    folder = tmp_path / "dollar"
    shutil.copytree(rigid, folder)
    scen = folder / "scenario.toml"
    scen.write_text(re.sub(r'^title = .*$', r'title = "bad $\\\\frac{$ title, costs $5"',
                           scen.read_text(), count=1, flags=re.M))
    r = _cli(["animate", folder, "-o", tmp_path / "a.gif", "--fps", 2, *SMALL])
    assert r.exit_code == 0, r.output
    assert plain_text("a $x$ b") == r"a \$x\$ b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "dollar"]
