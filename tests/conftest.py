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


# --- the kernels compiled once per session, shared out among pytest-xdist's workers -------------
#
# A cold cache (a fresh clone, CI) compiles for about 350 s of CPU before the first test: the
# single-run kernels at import (control/builtin.py's 41 s, engine/kernel.py's 39 s, on the 2-core
# VM), each registered lane form (the chapter plant's 64 s, PIDSMC's and SMC's 51 s, the rigid
# body's 27 s, the rest 1-11 s) and the lane kernel (28 s). Each worker takes the next job no
# other worker holds (a file lock per job), then waits for the rest, which it then loads from
# Numba's cache instead of compiling the same kernels side by side (the small kernels of
# modules both halves import still compile in both). In one process nothing is
# done here: kernels compile at first use.

def _share_out(folder: Path, jobs) -> None:
    """Run each (name, job) that no other worker runs now; then wait for those the others ran
    and run them too (a cache load by then)."""
    from filelock import FileLock, Timeout

    held_elsewhere = []
    for name, job in jobs:
        lock = FileLock(folder / f"{name}.lock")
        try:
            lock.acquire(timeout=0)
        except Timeout:  # another worker runs it now
            held_elsewhere.append((lock, job))
            continue
        try:
            job()
        except Exception:  # noqa: BLE001 - a form that fails to compile (an installed plugin's,
            pass  # say) fails again, with its message, in the tests that fly it
        finally:
            lock.release()
    for lock, job in held_elsewhere:  # once the other worker has written it to the cache
        with lock:  # under the lock: where that worker's job failed, one waiter compiles at a time
            try:
                job()
            except Exception:  # noqa: BLE001 - as above
                pass


def _import_time_kernels() -> list[tuple[str, object]]:
    """The modules whose import compiles the single-run kernels: two halves of about equal cost
    that import nothing of each other (were one to import the other, the two workers would
    compile that half side by side: slower, never wrong)."""
    import importlib

    return [(f"import-{name}", lambda n=name: importlib.import_module(n))
            for name in IMPORT_TIME_KERNELS]


IMPORT_TIME_KERNELS = ("quadrobust.control.builtin", "quadrobust.engine.kernel")


def _shared_folder(config) -> Path:
    """One folder for all workers of a session (the parent of each worker's base temp; for
    remote workers, which get no base temp, one for all sessions: only more waiting)."""
    return config._tmp_path_factory.getbasetemp().parent


@pytest.hookimpl(trylast=True)  # after pytest's own pytest_configure made the temp factory
def pytest_configure(config):
    """Under pytest-xdist, the single-run kernels compile before collection imports them: the
    two halves side by side in two workers."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        _share_out(_shared_folder(config), _import_time_kernels())


def _lane_form_jobs() -> list[tuple[str, object]]:
    """(lock name, compile) for every registered plant's and controller's lane form, the
    costliest first."""
    from quadrobust.control.contract import controller_names, get_controller
    from quadrobust.model.lane_block import LANE_ADVANCE_SIGNATURE, LANE_STEP_SIGNATURE
    from quadrobust.model.parts import get_plant, plant_names

    forms = [(f"plant-{name}", get_plant(name).advance_lanes, LANE_ADVANCE_SIGNATURE)
             for name in plant_names()]
    forms += [(f"controller-{name}", get_controller(name).step_lanes, LANE_STEP_SIGNATURE)
              for name in controller_names()]
    first = ("plant-chapter", "controller-pidsmc", "controller-smc", "plant-rigid_body")
    forms.sort(key=lambda form: first.index(form[0]) if form[0] in first else len(first))
    return [(f"lane-form-{name}", lambda f=form, sig=sig: f.compile(sig))
            for name, form, sig in forms if form is not None]


def _float32_jobs() -> list[tuple[str, object]]:
    """(lock name, compile) for the float32 twins (engine/precision.py) of the lane kernel and
    of every lane form float32 covers (engine/lanes.py: FLOAT32_CONTROLLERS, FLOAT32_PLANTS)."""
    from quadrobust.control.contract import get_controller
    from quadrobust.engine import lane_kernel
    from quadrobust.engine.lanes import FLOAT32_CONTROLLERS, FLOAT32_PLANTS
    from quadrobust.engine.precision import signature32, twin32
    from quadrobust.model.lane_block import LANE_ADVANCE_SIGNATURE, LANE_STEP_SIGNATURE
    from quadrobust.model.parts import get_plant

    forms = [(f"plant-{n}", get_plant(n).advance_lanes, LANE_ADVANCE_SIGNATURE)
             for n in FLOAT32_PLANTS]
    forms += [(f"controller-{n}", get_controller(n).step_lanes, LANE_STEP_SIGNATURE)
              for n in FLOAT32_CONTROLLERS]
    jobs = [(f"float32-{name}", lambda f=form, sig=sig: twin32(f).compile(signature32(sig)))
            for name, form, sig in forms]
    jobs.insert(3, ("float32-lane-kernel", lambda: twin32(lane_kernel.simulate_blocks)))
    return jobs  # the plant, BsC, SMC, the loop, PIDSMC: the costliest early


def _fly_a_lane_batch() -> None:
    """A two-run lane batch: compiles the lane kernel (engine/lane_kernel.py) itself."""
    from quadrobust.engine import simulate

    setup, runs = simulate.prepare_batch("scenario1", "bsc", n_runs=2, duration=0.01)
    simulate.run_prepared(setup, runs)


@pytest.fixture(scope="session", autouse=True)
def _lane_forms_compiled(request):
    """Under pytest-xdist, every lane form and the lane kernel compile before the first test,
    shared out among the workers as above."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        folder = _shared_folder(request.config)
        _share_out(folder, _lane_form_jobs() + _float32_jobs())
        _share_out(folder, [("lane-kernel", _fly_a_lane_batch)])  # flies the forms compiled above


# --- a plugin that compiles in about a second ------------------------------------------------
#
# The example plugin (examples/pd_controller.py) builds its step on the package's cascade, whose
# compile takes 15-25 s in each process that loads it (a plugin's step is not cached). Tests
# about carrying a plugin (to cluster workers, into a resumed job's checks) use this one: its
# own compiled step, a PD about hover on height and attitude; the rest is BsC's registration.
HOVER_PLUGIN = '''"""A test plugin: a PD law about hover with its own compiled step."""
from dataclasses import replace

import numpy as np
from numba import njit

from quadrobust.control.contract import STEP_SIGNATURE, get_controller, register_controller
from quadrobust.model import layout as L

MASS, GRAVITY, INERTIA = L.P.mass, L.P.gravity, L.P.inertia
Q, DQ, Z, PHI, REF_Z = L.V.q, L.V.dq, L.Z, L.PHI, L.R.r + 2
KP = 4.0  # 1/s^2, height


@njit(STEP_SIGNATURE, cache=False)
def step(t, dt, state, ref, dist, omega_r_prev, mem, gains, nominal, u, cmd, diag):
    ez = state[Q + Z] - ref[REF_Z]
    u[0] = nominal[MASS] * (nominal[GRAVITY] - KP * ez - 3.0 * state[DQ + Z])
    for i in range(3):
        a = PHI + i
        u[1 + i] = -nominal[INERTIA + i] * (25.0 * state[Q + a] + 10.0 * state[DQ + a])
    cmd[0] = np.nan
    cmd[1] = np.nan
    return 0


register_controller(replace(get_controller("bsc"), name="hover", title="PD about hover (a test "
                            "plugin)", step=step, step_lanes=None, lane_group=None),
                    replace=True)
'''


@pytest.fixture
def isolated_registry(monkeypatch):
    """The controller registry as it is, restored after the test: a plugin the test loads
    (the hover plugin) stays out of the lists later tests in this process see."""
    from quadrobust.control import contract

    contract.controller_names()  # the built-in laws registered first (they load lazily)
    monkeypatch.setattr(contract, "_REGISTRY", dict(contract._REGISTRY))


def hover_plugin(path: Path, kp: str = "4.0") -> Path:
    """Write the hover plugin (controller 'hover') to path, its height gain as given."""
    path.write_text(HOVER_PLUGIN.replace("KP = 4.0", f"KP = {kp}"), encoding="utf-8")
    return path
