"""Gain tuning by CMA-ES in log space (the `cma` package), each generation in one batch.

The objective is a weighted sum of metrics, each normalised by its value at the default gains
(so the default gains score the sum of the weights), plus an absolute rotor-feasibility penalty
and a divergence penalty. It is averaged over the given scenarios and, for robust tuning, over
a sample of plants. Constraints from the theory are bounds: gains stay positive (log space),
SMC's K > D and PIDSMC's eta > K_D D with D the largest disturbance of the channel group.
What a controller tunes it declares itself (Controller.tunable), so a new law tunes the moment it
registers.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from quadrobust.config import StrictModel, read_toml, validate
from quadrobust.control.contract import Tunable
from quadrobust.errors import ConfigError

SPAN = 10.0  # bounds: default / SPAN .. default * SPAN


class Objective(StrictModel):
    """Weights of the objective (defaults: position ITAE, yaw ITAE, input TV, feasibility)."""

    position_itae: float = Field(1.0, ge=0.0)
    yaw_itae: float = Field(1.0, ge=0.0)
    position_rmse: float = Field(0.0, ge=0.0)
    input_tv: float = Field(0.1, ge=0.0)
    feasibility: float = Field(10.0, ge=0.0)
    divergence_penalty: float = Field(1000.0, gt=0.0)


def load_objective(path: str | None) -> Objective:
    if path is None:
        return Objective()
    data = read_toml(Path(path))
    if set(data) - {"objective"}:
        raise ConfigError(str(path), f"expected one table [objective], found {sorted(data)}")
    return validate(Objective, data.get("objective", {}), str(path), prefix="objective")


def terms(m: dict[str, float], ok: bool, duration: float) -> dict[str, float]:
    """The raw terms of the objective for one run's whole-run metrics."""
    return {
        "position_itae": m["itae_x"] + m["itae_y"] + m["itae_z"],
        "yaw_itae": m["itae_psi"],
        "position_rmse": m["rmse_pos"],
        "input_tv": [m["tv_u_m"], m["tv_u_phi"], m["tv_u_theta"], m["tv_u_psi"]],
        "feasibility": m["infeasible_time"] / duration,
        "diverged": 0.0 if ok else 1.0,
    }


def _ratio(value: float, ref: float) -> float:
    """value / ref; a term that is exactly zero at the default gains is taken unnormalised."""
    return value / ref if ref > 0 else value


def score(t: dict[str, Any], ref: dict[str, Any], w: Objective) -> tuple[float, dict[str, float]]:
    """Weighted, normalised objective and its breakdown."""
    parts = {
        "position_itae": w.position_itae * _ratio(t["position_itae"], ref["position_itae"]),
        "yaw_itae": w.yaw_itae * _ratio(t["yaw_itae"], ref["yaw_itae"]),
        "position_rmse": w.position_rmse * _ratio(t["position_rmse"], ref["position_rmse"]),
        "input_tv": w.input_tv * float(np.mean([_ratio(a, b) for a, b in zip(
            t["input_tv"], ref["input_tv"], strict=True)])),
        "feasibility": w.feasibility * t["feasibility"],
        "divergence": w.divergence_penalty * t["diverged"],
    }
    total = sum(v for v in parts.values() if math.isfinite(v))
    if not all(math.isfinite(v) for v in parts.values()):
        total += w.divergence_penalty
    return total, parts


def get_path(data: Any, path: tuple[str, ...]) -> Any:
    for key in path:
        data = data[key] if isinstance(data, (dict, list, tuple)) else getattr(data, key)
    return data


@dataclass
class Space:
    """The tuned coordinates: the controller's tunables with log bounds and the default point."""

    controller: str
    tunables: tuple[Tunable, ...]
    x0: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return [t.label for t in self.tunables]


def make_space(controller: str, default: Any, disturbance_bound: dict[str, float]) -> Space:
    from quadrobust.control.contract import get_controller

    tunables = get_controller(controller).tunable
    if not tunables:
        raise ConfigError("CONTROLLER", f"no tuning space for '{controller}'; tunable: "
                          f"{', '.join(tunable_controllers())}")
    x0, lo, hi, notes = [], [], [], []
    for t in tunables:
        v = float(get_path(default, t.paths[0]))
        lower, upper = v / SPAN, v * SPAN
        if t.floor is not None:
            got = t.floor(default, disturbance_bound)
            if got is not None and got[0] > lower:
                lower = got[0]
                notes.append(got[1])
        if not lower < upper:
            raise ConfigError("CONTROLLER", f"{controller}: {t.label} cannot be tuned: its lower "
                              f"bound {lower:.4g} is not below {upper:.4g} (10x the default)")
        x = min(max(v, lower * 1.0001), upper)
        x0.append(math.log(x))
        lo.append(math.log(lower))
        hi.append(math.log(upper))
    return Space(controller, tunables, np.array(x0), np.array(lo), np.array(hi), notes)


def tunable_controllers() -> list[str]:
    from quadrobust.control.contract import controller_names, get_controller

    return [n for n in controller_names() if get_controller(n).tunable]


def gains_at(space: Space, default: Any, x: np.ndarray) -> Any:
    """The gains model at log-coordinates x (validated, so theory constraints are checked)."""
    data = default.model_dump()
    for t, val in zip(space.tunables, x, strict=True):
        for path in t.paths:
            node = data
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = float(math.exp(val))
    return type(default).model_validate(data)


@dataclass
class TuneResult:
    best_x: np.ndarray
    best_f: float
    history: list[dict[str, float]]
    evaluations: int


CHECKPOINT_NAME = "cma_generations.json"
CHECKPOINT_FORMAT = "quadrobust-cma-generations"
CHECKPOINT_VERSION = 1
CHECKPOINT_KEYS = {"format", "version", "dimension", "popsize", "budget", "cma_seed", "sigma0",
                   "evaluations", "generations"}


def checkpoint_file(checkpoint: Path) -> Path:
    """The JSON checkpoint a `checkpoint` argument names: itself if it ends in .json, else
    CHECKPOINT_NAME in its folder (so the older `chunks/cma_state.pkl` argument still works;
    that file itself is never opened)."""
    checkpoint = Path(checkpoint)
    return checkpoint if checkpoint.suffix == ".json" else checkpoint.parent / CHECKPOINT_NAME


class _Track:
    """What the generation loop keeps besides the optimiser: history, best point, count."""

    def __init__(self, x0: np.ndarray):
        self.history: list[dict[str, float]] = []
        self.best_x = np.array(x0, dtype=float)
        self.best_f = math.inf
        self.evals = 0
        self.generations: list[dict[str, list]] = []

    def step(self, es: Any, pop: np.ndarray, fv: np.ndarray) -> None:
        """One generation's bookkeeping, the same on a live run and on a replay."""
        self.evals += len(pop)
        if len(pop) == es.popsize:
            es.tell(list(pop), list(fv))
        i = int(np.argmin(fv))
        if fv[i] < self.best_f:
            self.best_f, self.best_x = float(fv[i]), pop[i].copy()
        self.history.append({"generation": len(self.history) + 1, "evaluations": self.evals,
                             "best_so_far": self.best_f, "generation_best": float(fv[i]),
                             "generation_mean": float(np.mean(fv)), "sigma": float(es.sigma)})
        self.generations.append({"x": pop.tolist(), "f": fv.tolist()})


def _write_checkpoint(path: Path, head: dict[str, Any], track: _Track) -> None:
    """All generations so far as plain JSON (floats as repr, so they read back exactly),
    written to a temporary file and renamed into place."""
    import os

    text = json.dumps({**head, "evaluations": track.evals, "generations": track.generations})
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _json_constant(name: str) -> float:
    if name == "Infinity":
        return math.inf
    raise _BadCheckpoint(f"{name} is not allowed")


class _BadCheckpoint(Exception):
    pass


def _number(v: Any, inf_ok: bool = False) -> bool:
    """A JSON number (not a boolean) that is finite as a float64, or +inf where allowed."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        v = float(v)
    except OverflowError:
        return False
    return math.isfinite(v) or (inf_ok and v == math.inf)


def _bad_checkpoint(path: Path, msg: str) -> ConfigError:
    return ConfigError(str(path), f"CMA-ES checkpoint of the interrupted tuning: {msg}; it was "
                       "edited or written by other code (start again with --overwrite)")


def _read_checkpoint(path: Path, head: dict[str, Any]) -> list[tuple[np.ndarray, np.ndarray]]:
    """The recorded generations, checked against the schema and this job's settings; anything
    wrong raises ConfigError naming the file. Plain JSON only: nothing is executed."""
    def bad(msg: str) -> ConfigError:
        return _bad_checkpoint(path, msg)

    if not path.is_file():
        raise bad("not a regular file")
    n, popsize, budget = head["dimension"], head["popsize"], head["budget"]
    limit = 65536 + 48 * budget * (n + 1)  # far above what `budget` evaluations can write
    size = path.stat().st_size
    if size > limit:
        raise bad(f"{size} bytes, more than {budget} evaluations can need")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"), parse_constant=_json_constant)
    except _BadCheckpoint as exc:
        raise bad(str(exc)) from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError
        raise bad(f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise bad(f"expected a JSON object, found {type(data).__name__}")
    if set(data) != CHECKPOINT_KEYS:
        missing, extra = sorted(CHECKPOINT_KEYS - set(data)), sorted(set(data) - CHECKPOINT_KEYS)
        raise bad(f"keys missing {missing}, unknown {extra}")
    for key, want in head.items():
        got = data[key]
        if type(got) is not type(want) or got != want:
            raise bad(f"'{key}' is {got!r}, this job has {want!r}")
    gens = data["generations"]
    if not isinstance(gens, list):
        raise bad(f"'generations' is a {type(gens).__name__}, expected a list")
    out: list[tuple[np.ndarray, np.ndarray]] = []
    evals = 0
    for k, g in enumerate(gens, start=1):
        at = f"generation {k}"
        if not isinstance(g, dict) or set(g) != {"x", "f"}:
            raise bad(f"{at} is not an object with keys 'x' and 'f'")
        x, f = g["x"], g["f"]
        if not isinstance(x, list) or not isinstance(f, list):
            raise bad(f"{at}: 'x' and 'f' must be lists")
        if evals >= budget:
            raise bad(f"{at} comes after the budget of {budget} evaluations was spent")
        size_k = min(popsize, budget - evals)
        if len(x) != size_k or len(f) != size_k:
            raise bad(f"{at} has {len(x)} points and {len(f)} values, expected {size_k} "
                      f"(population {popsize}, {budget - evals} evaluations left)")
        for j, row in enumerate(x, start=1):
            if not isinstance(row, list) or len(row) != n:
                raise bad(f"{at}, point {j}: expected a list of {n} numbers")
            if not all(_number(v) for v in row):
                raise bad(f"{at}, point {j}: expected finite numbers")
        if not all(_number(v, inf_ok=True) for v in f):
            raise bad(f"{at}: objective values must be finite numbers (or +Infinity)")
        evals += size_k
        out.append((np.array(x, dtype=float).reshape(size_k, n), np.array(f, dtype=float)))
    if type(data["evaluations"]) is not int or data["evaluations"] != evals:
        raise bad(f"'evaluations' is {data['evaluations']!r}, the generations hold {evals}")
    return out


def _check_recorded_values(path: Path, f_batch: Callable[[np.ndarray], np.ndarray],
                           recorded: list[tuple[np.ndarray, np.ndarray]], track: Any) -> None:
    """The replay checks the populations; the objective values it cannot check without
    flying them again. Fly again the last recorded generation and the best point so far (one
    generation's work at most, plus one point): an edited value there, which would steer the
    rest of the run or become the "tuned" gains, is caught. The objective is deterministic, so
    the values must be equal bit for bit."""
    x_last, f_last = recorded[-1]
    points = np.vstack([x_last, track.best_x[None, :]])
    rng = np.random.get_state()
    fresh = np.asarray(f_batch(points), dtype=float)
    np.random.set_state(rng)
    if fresh[:-1].tobytes() != np.asarray(f_last, dtype=float).tobytes():
        raise _bad_checkpoint(path, f"the objective values of generation {len(recorded)} are "
                              "not those its points give when flown again")
    if fresh[-1] != track.best_f:
        raise _bad_checkpoint(path, "the best objective value recorded is not the one its "
                              "point gives when flown again")


def cmaes(f_batch: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, lower: np.ndarray,
          upper: np.ndarray, budget: int, seed: int, sigma0: float = 0.5,
          popsize: int | None = None, progress: Callable[[int, int, str], None] | None = None,
          checkpoint: Path | None = None) -> TuneResult:
    """Minimise f over the box by CMA-ES with at most `budget` evaluations; each generation's
    population is evaluated in one call of f_batch((popsize, n) -> (popsize,)).

    With `checkpoint`, every generation's population and objective values are written, as
    plain JSON, to `checkpoint_file(checkpoint)` after the generation. If that file exists the
    run continues from it by replay: the optimiser is built again with the same options and
    seed (its constructor seeds NumPy's global generator, from which cma draws all its samples)
    and told the recorded generations, each asked population checked bit for bit against the
    recorded one; so a resumed run gives the same gains as an uninterrupted one. The objective
    is never re-evaluated on replay, and the global generator's state is kept unchanged across
    f_batch so that whatever it draws cannot make the replay differ. A file that fails the
    checks raises ConfigError naming it."""
    import cma

    if budget < 2:
        raise ConfigError("--budget", f"needs at least 2 evaluations, got {budget}")
    opts = {"bounds": [list(lower), list(upper)], "seed": seed + 1, "maxfevals": budget,
            "verbose": -9, "tolfun": 1e-9, "tolx": 1e-8}
    if popsize is not None:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(list(x0), sigma0, opts)  # seeds np.random from opts["seed"]
    track = _Track(x0)
    path = checkpoint_file(checkpoint) if checkpoint is not None else None
    head = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "dimension": len(x0),
            "popsize": int(es.popsize), "budget": int(budget), "cma_seed": int(seed + 1),
            "sigma0": float(sigma0)}
    if path is not None and (path.exists() or path.is_symlink()):
        recorded = _read_checkpoint(path, head)
        for k, (x, fv) in enumerate(recorded, start=1):
            if es.stop() or track.evals >= budget:
                raise _bad_checkpoint(path, f"generation {k} was recorded after the "
                                      "optimiser stopped")
            pop = np.array(es.ask())[: len(x)]
            if pop.shape != x.shape or pop.tobytes() != x.tobytes():
                raise _bad_checkpoint(path, f"generation {k}'s population is not the one "
                                      "the optimiser asks for on replay")
            track.step(es, pop, fv)
        if recorded:
            _check_recorded_values(path, f_batch, recorded, track)
    while not es.stop() and track.evals < budget:
        pop = np.array(es.ask())
        if track.evals + len(pop) > budget:
            pop = pop[: budget - track.evals]
        rng = np.random.get_state()
        fv = np.asarray(f_batch(pop), dtype=float)
        np.random.set_state(rng)
        track.step(es, pop, fv)
        if path is not None:
            _write_checkpoint(path, head, track)
        if progress is not None:
            progress(track.evals, budget, f"best {track.best_f:.4g}")
        if len(pop) < es.popsize:
            break
    return TuneResult(track.best_x, track.best_f, track.history, track.evals)
