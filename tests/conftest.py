"""Shared helpers: small scenario files written into tmp_path."""

from __future__ import annotations

import os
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


# --- the lane forms compiled once per session, shared out among pytest-xdist's workers -----------

def _lane_form_jobs() -> list[tuple[str, object]]:
    """(lock name, compile) for every registered plant's and controller's lane form, the
    costliest first (cold, on the 2-core VM: PIDSMC's and SMC's lane steps and the chapter
    plant's 65-68 s each, the rigid body's 34, the rest 1-12 s)."""
    from quadrobust.control.contract import controller_names, get_controller
    from quadrobust.model.lane_block import LANE_ADVANCE_SIGNATURE, LANE_STEP_SIGNATURE
    from quadrobust.model.parts import get_plant, plant_names

    forms = [(f"plant-{name}", get_plant(name).advance_lanes, LANE_ADVANCE_SIGNATURE)
             for name in plant_names()]
    forms += [(f"controller-{name}", get_controller(name).step_lanes, LANE_STEP_SIGNATURE)
              for name in controller_names()]
    first = ("controller-pidsmc", "controller-smc", "plant-chapter", "plant-rigid_body")
    forms.sort(key=lambda form: first.index(form[0]) if form[0] in first else len(first))
    return [(name, lambda f=form, sig=sig: f.compile(sig))
            for name, form, sig in forms if form is not None]


def _fly_a_lane_batch() -> None:
    """A two-run lane batch: compiles the lane kernel (engine/lane_kernel.py) itself."""
    from quadrobust.engine import simulate

    setup, runs = simulate.prepare_batch("scenario1", "bsc", n_runs=2, duration=0.01)
    simulate.run_prepared(setup, runs)


@pytest.fixture(scope="session", autouse=True)
def _lane_forms_compiled(tmp_path_factory):
    """Under pytest-xdist (several worker processes), the workers compile the lane forms before
    their first test, each taking the next form no other worker holds (a file lock per form),
    then waiting for the rest; every form is then in Numba's cache, and a test loads it instead
    of two workers compiling the same form side by side. In one process nothing is done here:
    forms compile at first use."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    from filelock import FileLock, Timeout

    shared = tmp_path_factory.getbasetemp().parent  # one folder for all workers of a session
    held_elsewhere = []
    for name, compile_form in _lane_form_jobs():
        lock = FileLock(shared / f"lane-form-{name}.lock")
        try:
            lock.acquire(timeout=0)
        except Timeout:  # another worker compiles it now
            held_elsewhere.append(lock)
            continue
        try:
            compile_form()  # loads it from the cache where another worker compiled it already
        except Exception:  # noqa: BLE001 - a form that fails to compile (an installed plugin's,
            pass  # say) fails again, with its message, in the tests that fly it
        finally:
            lock.release()
    for lock in held_elsewhere:  # until the other workers have written theirs to the cache
        with lock:
            pass
    with FileLock(shared / "lane-kernel.lock"):  # the kernel flies the forms compiled above
        _fly_a_lane_batch()
