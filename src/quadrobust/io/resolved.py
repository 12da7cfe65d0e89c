"""The complete resolved configuration a time-series file carries: the run block of run.toml and
the resolved scenario, plant, nominal vehicle and gains (the same tables as the run folder's
scenario.toml, vehicle.toml, nominal.toml and gains.toml)."""

from __future__ import annotations

import json
from typing import Any

from quadrobust import __version__
from quadrobust.engine.result import Result


def _dump(obj: Any) -> Any:
    if obj is None:
        return None
    for method in ("resolved", "model_dump"):
        if hasattr(obj, method):
            return getattr(obj, method)()
    return obj


def resolved_config(result: Result, attrs: dict[str, Any] | None = None) -> dict[str, Any]:
    """`attrs` (what write_run passes: {"run": ...}) completed with the resolved scenario,
    plant, nominal and gains of the result's configuration, where `attrs` lacks them."""
    out: dict[str, Any] = dict(attrs or {})
    run = dict(out.get("run") or {})
    run.setdefault("quadrobust_version", __version__)
    run.setdefault("controller", result.controller)
    run.setdefault("scenario", result.scenario)
    run.setdefault("status", result.status)
    run.setdefault("status_code", int(result.status_code))
    run.setdefault("t_stop", float(result.t_stop))
    out["run"] = run
    cfg = result.config
    for key, source in (("scenario", "scenario"), ("plant", "plant"), ("nominal", "nominal"),
                        ("gains", "gains")):
        if key not in out and cfg.get(source) is not None:
            out[key] = _dump(cfg[source])
    return json.loads(json.dumps(out, default=_json_default))


def _json_default(obj: Any) -> Any:
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return str(obj)


def config_json(config: dict[str, Any]) -> str:
    """The configuration as one compact JSON text, keys in their order."""
    return json.dumps(config, separators=(",", ":"))
