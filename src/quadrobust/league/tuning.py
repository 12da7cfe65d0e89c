"""`league --tuned`: every controller tuned with the same budget, objective and seed before it is
scored, and the tuned gains cached in the league's folder (tuned/CONTROLLER.toml).

A cached file is used again only if its key matches: a hash of the controller, its default
gains, the suite's [tuning] table, the objective and quadrobust's version, written as the
file's first line. Anything else is tuned afresh; the gains file itself is read through the
controller's own loader (validated, no code runs).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from quadrobust import __version__
from quadrobust.analysis.study_config import Study
from quadrobust.analysis.tuning import Objective, cmaes, gains_at
from quadrobust.control.contract import get_controller
from quadrobust.io import tomlw
from quadrobust.league.suite import Tuning

KEY_PREFIX = "# league-tuning-key: "


def tuning_key(controller: str, tuning: Tuning, objective: Objective) -> str:
    ctrl = get_controller(controller)
    text = json.dumps({"controller": controller, "default": ctrl.default_gains.model_dump(),
                       "tuning": tuning.model_dump(), "objective": objective.model_dump(),
                       "version": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def cached(path: Path, key: str, controller: str) -> Any | None:
    """The gains in a cached file whose key matches, else None."""
    if not path.is_file():
        return None
    with open(path, encoding="utf-8", errors="replace") as fh:
        first = fh.readline().rstrip("\n")
    if first != KEY_PREFIX + key:
        return None
    return get_controller(controller).load_gains(str(path))


def tune(controller: str, tuning: Tuning, scenarios: list[Any], objective: Objective,
         progress: Any = None) -> tuple[Any, dict[str, Any]]:
    """CMA-ES on the suite's tuning scenarios (loaded: suite.load_tuning; experiments/tune.py's
    objective); the default gains come back if nothing better is found."""
    from quadrobust.experiments.tune import Evaluator

    ev = Evaluator(controller, scenarios, objective, Study(), 1, tuning.seed)
    space = ev.space
    result = cmaes(ev, space.x0, space.lower, space.upper, tuning.budget, tuning.seed,
                   progress=progress)
    j0, _ = ev.breakdown(ev.default)
    best, j1 = ev.default, j0
    try:  # an inadmissible best point (every candidate broke a condition) keeps the defaults
        candidate = gains_at(space, ev.default, result.best_x)
    except ValueError:
        candidate = None
    if candidate is not None:
        j, _ = ev.breakdown(candidate)
        if j < j0:
            best, j1 = candidate, j
    return best, {"objective_default": j0, "objective_tuned": j1,
                  "evaluations": result.evaluations}


def write_tuned(path: Path, key: str, gains: Any, info: dict[str, Any], tuning: Tuning) -> None:
    header = (f"{KEY_PREFIX}{key}\n# tuned by quadrobust league {__version__}: scenarios "
              f"{', '.join(tuning.scenarios)} ({tuning.duration} s), budget {tuning.budget}, seed "
              f"{tuning.seed}; objective {info['objective_default']:.6g} at the defaults, "
              f"{info['objective_tuned']:.6g} tuned\n")
    path.write_text(header + tomlw.dumps(gains.model_dump()), encoding="utf-8")
