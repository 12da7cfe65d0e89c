"""`--resume DIR` continues exactly the job that was started: options given beside it must agree.

The partial folder holds every resolved input of the job (job.json, the saved scenarios and
vehicles). A resume reads only those. An option the user types beside `--resume` is compared
with what the job recorded, after resolving it the same way a new job would (a scenario file is
loaded and compared resolved, with its vehicle; a study or gains file by its validated
content), and any disagreement is refused with exit 2 before anything changes. Options that do
not change the results (`--threads`, `--plugin`) may differ.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from quadrobust.errors import ConfigError, QuadrobustError
from quadrobust.io.resumable import JOB_FILE, partial_folder

# options that may be given beside --resume with any value: they do not change the numbers
FREE = {"resume", "threads", "plugin"}


def recorded_job(out_dir: Path) -> dict[str, Any]:
    path = partial_folder(out_dir) / JOB_FILE
    if not path.is_file():
        raise QuadrobustError(f"{out_dir}: nothing to resume (no interrupted job at "
                              f"{partial_folder(out_dir)})")
    try:
        job = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise ConfigError(str(path), f"cannot read the job file ({exc})") from None
    if not isinstance(job, dict):
        raise ConfigError(str(path), "expected a JSON object")
    return job


def _saved(partial: Path, prefix: str = "") -> dict[str, Any]:
    from quadrobust.io.run_folder import load_saved_scenario

    s = load_saved_scenario(partial, prefix)
    return {"scenario": s.resolved(), "vehicle": s.vehicle.model_dump()}


def _given(scenario: str, duration: float | None) -> dict[str, Any]:
    from quadrobust.scenario.config import load_scenario

    s = load_scenario(scenario, duration=duration)
    return {"scenario": s.resolved(), "vehicle": s.vehicle.model_dump()}


def _refuse(option: str, given: Any, recorded: Any, out_dir: Path) -> None:
    shown_g, shown_r = (repr(v) if len(repr(v)) < 80 else repr(v)[:77] + "..."
                        for v in (given, recorded))
    raise ConfigError(option, f"disagrees with the job being resumed ({shown_g} given, the job "
                      f"at {partial_folder(out_dir)} has {shown_r}); a resumed job is the job "
                      "that was started: leave the option out, or start a new job with "
                      "--overwrite")


def check_agreement(kind: str, out_dir: Path, given: dict[str, Any]) -> None:
    """`given`: the options typed beside --resume (name -> parsed value; `scenario` as the
    command-line text, `duration` as a float). Raises ConfigError on any disagreement."""
    job = recorded_job(out_dir)
    if job.get("kind") != kind:
        raise QuadrobustError(f"{out_dir}: the interrupted job is a {job.get('kind')}, not a "
                              f"{kind}")
    partial = partial_folder(out_dir)
    given = {k: v for k, v in given.items() if k not in FREE}
    out = given.pop("out_dir", None)
    if out is not None and Path(out).resolve() != Path(out_dir).resolve():
        _refuse("--out", str(out), str(out_dir), out_dir)
    scenario = given.pop("scenario", None)
    duration = given.pop("duration", None)
    if kind == "tune":
        scenarios = scenario or []
        n = int(job.get("n_scenarios", 0))
        saved = [_saved(partial, f"case{k}_") for k in range(n)]
        if scenarios and len(scenarios) != n:
            _refuse("--scenario", scenarios, f"{n} scenario(s)", out_dir)
        for k, text in enumerate(scenarios):
            if _given(text, duration) != saved[k]:
                _refuse("--scenario", text, f"scenario {saved[k]['scenario']['scenario']['name']}"
                        " as saved", out_dir)
        if duration is not None and not scenarios and any(
                s["scenario"]["simulation"]["duration"] != duration for s in saved):
            _refuse("--duration", duration, "the saved scenarios' durations", out_dir)
    else:
        saved = _saved(partial)
        if scenario is not None and _given(scenario, duration) != saved:
            _refuse("SCENARIO", scenario, f"{saved['scenario']['scenario']['name']} as saved "
                    "(with its vehicle)", out_dir)
        if duration is not None and saved["scenario"]["simulation"]["duration"] != duration:
            _refuse("--duration", duration, saved["scenario"]["simulation"]["duration"], out_dir)
    for name, value in given.items():
        recorded = _recorded_value(kind, name, job)
        if value != recorded:
            _refuse(f"--{name.replace('_', '-')}", value, recorded, out_dir)


def _recorded_value(kind: str, name: str, job: dict[str, Any]) -> Any:
    if name == "param":  # sweep axes: compare the grids
        return [(n, list(v)) for n, v in job.get("axes", [])]
    if name == "controller" and kind == "tune":
        return job.get("controller")
    if name == "sampling":  # jobs from before sampling methods sampled at random
        return job.get("sampling", "random")
    if name == "precision":  # jobs from before the float32 lane batch flew float64
        return job.get("precision", "float64")
    return job.get(name)
