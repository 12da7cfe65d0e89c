"""Reading TOML files and validating them with strict pydantic models.

Every loader in quadrobust goes through `read_toml` and `validate`, so every bad file gets the
same kind of message: the file, the key path, the line where the TOML parser gives one, and
what was expected (for an unknown key, the allowed keys).
"""

from __future__ import annotations

import codecs
import difflib
import math
import os
import re
import sys
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from quadrobust.errors import ConfigError

MAX_CONFIG_BYTES = 256 * 1024  # a scenario, vehicle, gains or study file is a few kB
MAX_TOML_DEPTH = 32  # tables and arrays in one another; the deepest real key has about 5
BOM_MESSAGE = ("starts with a UTF-8 byte-order mark (BOM), which TOML does not allow; save the "
               "file as UTF-8 without BOM")

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every configuration model: unknown keys, wrong types and non-finite numbers fail."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


def read_toml(path: str | Path, max_bytes: int = MAX_CONFIG_BYTES) -> dict[str, Any]:
    """Parse a TOML file, refusing files that are too large to be a configuration."""
    path = Path(path)
    source = str(path)
    try:
        data = _read_bytes(path, source, max_bytes)
    except OSError as exc:  # permission denied, name too long, I/O error: say so, no traceback
        raise ConfigError(source, f"cannot be read ({exc.strerror or exc})") from None
    if data.startswith(codecs.BOM_UTF8):
        raise ConfigError(source, BOM_MESSAGE)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(source, f"not UTF-8 text ({exc.reason})") from None
    return parse_toml(text, source)


def _read_bytes(path: Path, source: str, max_bytes: int) -> bytes:
    """The file's bytes, after saying precisely why a path that is not a readable regular
    file is refused (a FIFO or device is refused too: reading it could block forever)."""
    if path.is_symlink() and not path.exists():
        raise ConfigError(source, f"is a symbolic link to {os.readlink(path)}, which does not exist")
    if path.is_dir():
        raise ConfigError(source, "is a directory (expected a TOML file)")
    if not path.exists():
        raise ConfigError(source, "file not found (expected a TOML file)")
    if not path.is_file():
        raise ConfigError(source, "is not a regular file (expected a TOML file)")
    size = path.stat().st_size
    if size > max_bytes:
        raise ConfigError(source, f"file is {size} bytes, larger than the {max_bytes} bytes allowed")
    with path.open("rb") as f:
        data = f.read(max_bytes + 1)  # at most one byte past the cap, whatever stat said
    if len(data) > max_bytes:
        raise ConfigError(source, f"file is larger than the {max_bytes} bytes allowed")
    return data


def parse_toml(text: str, source: str) -> dict[str, Any]:
    if text.startswith("\ufeff"):
        raise ConfigError(source, BOM_MESSAGE)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"line (\d+)", msg)
        line = int(m.group(1)) if m else None
        raise ConfigError(source, f"malformed TOML: {msg}", line=line) from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise ConfigError(source, "malformed TOML: arrays or inline tables nested too deeply "
                          f"(a configuration needs at most {MAX_TOML_DEPTH} levels)") from None
    except ValueError:  # Python refuses to read integers of more than 4300 digits
        raise ConfigError(source, "malformed TOML: a number has too many digits to be read "
                          "(far beyond the floating-point range)") from None
    check_depth(data, source)
    return data


def check_depth(data: Any, source: str) -> None:
    """Refuse data nested deeper than MAX_TOML_DEPTH (dotted table headers nest without any
    bracket), so nothing downstream (validation, merging, messages) recurses without bound."""
    stack: list[tuple[Any, int, tuple[Any, ...]]] = [(data, 0, ())]
    while stack:
        value, depth, loc = stack.pop()
        if depth > MAX_TOML_DEPTH:
            shown = join_key("", loc[:6]) + (".." if len(loc) > 6 else "")
            raise ConfigError(source, f"tables or arrays are nested more than {MAX_TOML_DEPTH} "
                              f"levels deep (at '{shown}'); a configuration needs a few")
        if isinstance(value, dict):
            stack.extend((v, depth + 1, loc + (k,)) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((v, depth + 1, loc + (i,)) for i, v in enumerate(value))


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
    except RecursionError:  # data nested deeper than any configuration (not from a file)
        raise ConfigError(source, "nested too deeply to validate", key=prefix or None) from None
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
        elif etype == "float_type" and _beyond_float(err.get("input")):
            digits = int(abs(err["input"]).bit_length() * math.log10(2)) + 1  # no str(): 4300 cap
            msg = (f"expected a number, got an integer of about {digits} digits, beyond the "
                   f"floating-point range (about {sys.float_info.max:.3g})")
        else:
            got = err.get("input")
            try:
                shown = repr(got)
            except (ValueError, RecursionError):  # an int too long to print, or deep data
                shown = f"a {type(got).__name__}"
            if len(shown) > 60:
                shown = shown[:57] + "..."
            msg = f"{err['msg']} (got {shown})"
        raise ConfigError(source, msg, key=key or None) from None


def _beyond_float(v: Any) -> bool:
    """An integer that has no float (TOML allows 1 followed by 400 zeros)."""
    if not isinstance(v, int) or isinstance(v, bool):
        return False
    try:
        float(v)
    except OverflowError:
        return True
    return False
