"""Reading TOML files and validating them with strict pydantic models.

Every loader in quadrobust goes through `read_toml` and `validate`, so every bad file gets the
same kind of message: the file, the key path, the line where the TOML parser gives one, and
what was expected (for an unknown key, the allowed keys).
"""

from __future__ import annotations

import difflib
import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from quadrobust.errors import ConfigError

MAX_CONFIG_BYTES = 256 * 1024  # a scenario, vehicle, gains or study file is a few kB

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys, wrong types and non-finite numbers fail."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


def read_toml(path: str | Path, max_bytes: int = MAX_CONFIG_BYTES) -> dict[str, Any]:
    """Parse a TOML file, refusing files that are too large to be a configuration."""
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise ConfigError(source, "file not found (expected a TOML file)")
    size = path.stat().st_size
    if size > max_bytes:
        raise ConfigError(source, f"file is {size} bytes, larger than the {max_bytes} bytes allowed")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(source, f"not UTF-8 text ({exc.reason})") from None
    return parse_toml(text, source)


def parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"line (\d+)", msg)
        line = int(m.group(1)) if m else None
        raise ConfigError(source, f"malformed TOML: {msg}", line=line) from None


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Follow `loc` through nested models and return the field names at its parent."""
    current: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        if not fields or part not in fields:
            return None
        ann = fields[part].annotation
        current = _first_model(ann)
        if current is None:
            return None
    fields = getattr(current, "model_fields", None)
    return sorted(fields) if fields else None


def _first_model(ann: Any) -> type[BaseModel] | None:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in getattr(ann, "__args__", ()) or ():
        found = _first_model(arg)
        if found is not None:
            return found
    return None


def join_key(prefix: str, loc: tuple[Any, ...]) -> str:
    parts = [prefix] if prefix else []
    for p in loc:
        if isinstance(p, int):
            parts[-1:] = [f"{parts[-1]}[{p}]"] if parts else [f"[{p}]"]
        else:
            parts.append(str(p))
    return ".".join(parts)


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: tables merge key by key, other values in `over` replace."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def validate(model: type[M], data: Any, source: str, prefix: str = "") -> M:
    """Validate `data` against `model`; turn the first pydantic error into a ConfigError."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-")))
        key = join_key(prefix, loc)
        etype = err["type"]
        if etype == "extra_forbidden":
            allowed = _allowed_keys(model, loc) or []
            close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            msg = f"unknown key{hint}; allowed keys: {', '.join(allowed)}"
        elif etype == "missing":
            msg = "required key is missing"
        elif etype == "finite_number":
            msg = "expected a finite number, got inf or nan"
        else:
            got = err.get("input")
            shown = repr(got)
            if len(shown) > 60:
                shown = shown[:57] + "..."
            msg = f"{err['msg']} (got {shown})"
        raise ConfigError(source, msg, key=key or None) from None
