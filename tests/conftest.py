"""Shared helpers: small scenario files written into tmp_path."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest


def hover_scenario(tmp_path: Path, name: str = "hover", duration: float = 10.0,
                   disturbance: str = "", reference: str = "", initial: str = "",
                   simulation: str = "", header: str = "", vehicle_overrides: str = "") -> Path:
    """A scenario holding position (1, 2, 3) m and yaw 0.3 rad, with optional extra tables."""
    ref = reference or 'x = "1"\ny = "2"\nz = "3"\npsi = "0.3"'
    init = initial or "x = 1.0\ny = 2.0\nz = 3.0\npsi = 0.3"
    text = f"""
[scenario]
name = "{name}"
{header}

[simulation]
duration = {duration}
{simulation}

[initial_state]
{init}

[reference]
{ref}

[disturbance]
{disturbance}
"""
    if vehicle_overrides:
        text += f"\n[vehicle_overrides]\n{vehicle_overrides}\n"
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


@pytest.fixture
def make_scenario(tmp_path: Path):
    def make(**kw: str) -> Path:
        return hover_scenario(tmp_path, **kw)

    return make


def wait_for_chunks(proc, out: Path, at_least: int, timeout: float = 180.0) -> Path:
    """Wait until the study `proc` writes to OUT has saved `at_least` chunks; asserts it is still
    running then (the caller interrupts it). Returns the partial folder's chunks/."""
    import time

    from quadrobust.io.resumable import partial_folder

    chunks = partial_folder(out) / "chunks"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if chunks.is_dir() and len(list(chunks.glob("*.json"))) >= at_least:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the study finished before the test could interrupt it"
    return chunks
