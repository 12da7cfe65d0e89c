"""The league job: load and check everything, tune (--tuned), fly, score, write the folder.

Output (docs/league.md): league.csv (one row per entry and controller, then the overall rows),
league.json (suite, versions, weights, ranking, sensitivity, every value), suite.toml (the suite
flown), tuned/ (with --tuned), figures/ and report.html.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust import __version__
from quadrobust.analysis.tuning import Objective
from quadrobust.control.contract import controller_names, get_controller
from quadrobust.errors import ConfigError
from quadrobust.io.folder import atomic_folder, write_json
from quadrobust.io.run_folder import versions
from quadrobust.io.tables import write_rows
from quadrobust.league import tuning as T
from quadrobust.league.run import Flight, batch_plan, prepare_flight, reduce_flight, table
from quadrobust.league.score import aggregate, sensitivity
from quadrobust.league.suite import METRICS, load_entries, load_suite, load_tuning

EXCLUDED = ("openloop",)  # replays a schedule: not a feedback law to rank


def league_controllers(text: str) -> list[str]:
    """`all` (every registered feedback controller) or a comma-separated list."""
    eligible = [n for n in controller_names() if n not in EXCLUDED]
    if text.strip() == "all":
        return eligible
    from quadrobust.experiments.study import parse_controllers

    for n in (n.strip() for n in text.split(",")):
        if n in EXCLUDED:
            raise ConfigError("--controllers", f"'{n}' replays an input schedule; it is not a "
                              "feedback controller the league can rank")
        if n and n not in eligible:
            raise ConfigError("--controllers", f"unknown controller '{n}'; the league ranks: "
                              f"{', '.join(eligible)} (or 'all')")
    return parse_controllers(text)


def run_league(out_dir: Path, controllers: list[str], tuned: bool = False,
               runs: int | None = None, suite_path: str | None = None, overwrite: bool = False,
               budget: int | None = None, progress: Any = None, threads: int | None = None,
               inputs: tuple[str, ...] = (), command: str = "", executor: Any = None
               ) -> dict[str, Any]:
    """The league job. `executor` (cluster/executor.py): where the tunings (one task per
    controller) and the flights (one task per entry and controller) run; this process with
    `threads` Numba threads by default."""
    from quadrobust.cluster.executor import InProcess
    from quadrobust.scenario.compile import compile_scenario

    ex = executor if executor is not None else InProcess(threads)
    suite, source = load_suite(suite_path)
    if budget is not None:
        suite = suite.model_copy(update={"tuning": suite.tuning.model_copy(
            update={"budget": budget})})
    if runs is not None and not any(e.study is not None for e in suite.entry):
        raise ConfigError("--runs", f"the suite {Path(source).name} has no Monte Carlo entry (an "
                          "entry with a study) whose runs it could set")
    entries = load_entries(suite, source, runs)
    tuning_scenarios = load_tuning(suite, source) if tuned else []
    for c in controllers:
        if tuned and not get_controller(c).tunable:
            raise ConfigError("--tuned", f"controller '{c}' declares nothing to tune")
    plans = {e.name: batch_plan(e, loaded, suite.suite.seed) for e, loaded in entries}
    objective = Objective()
    gains: dict[str, Any] = {c: get_controller(c).default_gains for c in controllers}
    tuned_info: dict[str, Any] = {}
    cache_dir = Path(out_dir) / "tuned"
    total = len(entries) * len(controllers) + (len(controllers) if tuned else 0)
    done = 0
    with atomic_folder(out_dir, overwrite, inputs) as tmp:
        if tuned:
            (tmp / "tuned").mkdir()
            keys = {c: T.tuning_key(c, suite.tuning, objective) for c in controllers}
            hits = {c: T.cached(cache_dir / f"{c}.toml", keys[c], c) for c in controllers}
            for c in controllers:
                if hits[c] is not None:
                    gains[c] = hits[c]
                    shutil.copyfile(cache_dir / f"{c}.toml", tmp / "tuned" / f"{c}.toml")
                    tuned_info[c] = {"cached": True}
                    done += 1
            fresh = [c for c in controllers if hits[c] is None]
            if progress is not None and fresh:
                progress(done, total, f"tuning {', '.join(fresh)} ({ex.where})")
            for c, (g, info) in zip(fresh, ex.call(T.tune, [
                    (c, suite.tuning, tuning_scenarios, objective) for c in fresh]), strict=True):
                gains[c] = g
                T.write_tuned(tmp / "tuned" / f"{c}.toml", keys[c], g, info, suite.tuning)
                tuned_info[c] = {"cached": False, **info}
                done += 1
        comps = {e.name: compile_scenario(loaded) for e, loaded in entries}
        pairs = {f"{s}/{c}": (e, loaded, c) for s, (e, loaded) in enumerate(entries)
                 for c in controllers}
        arrived: dict[str, Flight] = {}
        engines: dict[str, list[str]] = {c: [] for c in controllers}  # per controller, the
        # batch kernels that flew its flights (engine/lanes.py), each once

        def flights_to_fly():
            for key, (e, loaded, c) in pairs.items():
                yield key, *prepare_flight(e, loaded, c, gains[c], suite.scoring, plans[e.name],
                                           comps[e.name])

        def landed(key: str, res: Any) -> None:
            nonlocal done
            e, loaded, c = pairs[key]
            arrived[key] = reduce_flight(e, loaded, c, suite.scoring, res)
            if res.engine and res.engine not in engines[c]:
                engines[c].append(res.engine)
            done += 1
            if progress is not None:
                progress(done, total, f"{e.name}: {c}")

        ex.stream(flights_to_fly(), landed)
        flights = [arrived[key] for key in pairs]
        if progress is not None:
            progress(total, total, "scoring")
        names = [e.name for e, _ in entries]
        values = table(flights, names, controllers)
        weights = np.array(suite.scoring.weights.vector())
        agg = aggregate(values, weights, controllers)
        sens = sensitivity(values, weights, controllers, METRICS, suite.scoring.weight_draws,
                           suite.suite.seed)
        summary = _summary(suite, source, controllers, names, values, agg, sens, tuned,
                           tuned_info, command)
        summary["engine"] = {c: "; ".join(engines[c]) for c in controllers}
        write_rows(tmp / "league.csv", _rows(names, controllers, values, agg, flights))
        write_json(tmp / "league.json", summary)
        (tmp / "suite.toml").write_bytes(Path(source).read_bytes())
        from quadrobust.report.league_report import write_league_report

        write_league_report(tmp, summary, flights, [e for e, _ in entries])
    return summary


def _rows(names: list[str], controllers: list[str], values: np.ndarray, agg: dict[str, Any],
          flights: list[Flight]) -> list[dict[str, Any]]:
    runs = {(f.entry, f.controller): (f.runs, f.failed) for f in flights}
    rows = []
    for s, e in enumerate(names):
        for c, ctrl in enumerate(controllers):
            row = {"entry": e, "controller": ctrl, "runs": runs[(e, ctrl)][0],
                   "failed": runs[(e, ctrl)][1]}
            row.update({m: float(values[c, s, k]) for k, m in enumerate(METRICS)})
            row.update({f"rank_{m}": float(agg["ranks"][c, s, k]) for k, m in enumerate(METRICS)})
            row["score"] = float(agg["entry_score"][c, s])
            row["place"] = int(agg["entry_place"][c, s])
            rows.append(row)
    for c, ctrl in enumerate(controllers):
        rows.append({"entry": "overall", "controller": ctrl, "score": float(agg["overall"][c]),
                     "place": int(agg["place"][c])})
    return rows


def _clean(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


def _summary(suite: Any, source: str, controllers: list[str], names: list[str],
             values: np.ndarray, agg: dict[str, Any], sens: dict[str, Any], tuned: bool,
             tuned_info: dict[str, Any], command: str) -> dict[str, Any]:
    order = sorted(range(len(controllers)), key=lambda i: agg["place"][i])
    return {
        "format": "quadrobust-league", "version": 1, "quadrobust": __version__,
        **{"versions": versions()}, "command": command,
        "suite": {"name": suite.suite.name, "version": suite.suite.version,
                  "source": Path(source).name, "seed": suite.suite.seed},
        "tuned": tuned, "tuning": suite.tuning.model_dump() if tuned else None,
        "tuned_info": tuned_info, "metrics": list(METRICS),
        "weights": dict(zip(METRICS, suite.scoring.weights.vector(), strict=True)),
        "cvar_level": suite.scoring.cvar_level, "entries": names, "controllers": controllers,
        "ranking": [{"place": int(agg["place"][i]), "controller": controllers[i],
                     "score": float(agg["overall"][i])} for i in order],
        "per_entry": {e: {controllers[c]: {
            **{m: _clean(values[c, s, k]) for k, m in enumerate(METRICS)},
            "score": float(agg["entry_score"][c, s]), "place": int(agg["entry_place"][c, s])}
            for c in range(len(controllers))} for s, e in enumerate(names)},
        "sensitivity": sens,
    }
