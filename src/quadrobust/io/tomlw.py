"""A small TOML writer for resolved configurations (tables, arrays of inline tables, scalars)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

Comment = Callable[[tuple[str, ...]], "str | None"]  # key path -> a trailing comment, or None


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_scalar(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_scalar(x)}" for k, x in v.items()
                                if x is not None) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


_ESCAPES = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}


def _string(v: str) -> str:
    """A TOML basic string: quotes, backslashes and every control character escaped (TOML 1.0
    forbids raw U+0000-U+001F and U+007F in strings), so any text reads back as written; a
    lone surrogate, which UTF-8 cannot encode, becomes U+FFFD."""
    out = []
    for ch in v:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        elif 0xD800 <= ord(ch) <= 0xDFFF:  # a lone surrogate (undecodable bytes of argv)
            out.append("\\uFFFD")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _scalar(k)


def dumps(data: dict[str, Any], comment: Comment | None = None) -> str:
    """TOML text of a nested dict; None values are left out (TOML has no null). `comment`
    gives a trailing comment (a unit, say) per key path; a comment never changes the data."""
    lines: list[str] = []
    _table(data, [], lines, comment or (lambda path: None))
    return "\n".join(lines).strip() + "\n"


def _note(text: str | None) -> str:
    if not text:
        return ""
    return "  # " + " ".join(text.split())  # one line: a newline would end the comment


def _table(data: dict[str, Any], path: list[str], lines: list[str], comment: Comment) -> None:
    scalars = {k: v for k, v in data.items() if not isinstance(v, dict) and v is not None}
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    if path and (scalars or not tables):
        lines.append("")
        lines.append("[" + ".".join(_key(p) for p in path) + "]")
    for k, v in scalars.items():
        note = _note(comment((*path, k)))
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            lines.append(f"{_key(k)} = [{note}")
            lines.extend(f"  {_scalar(x)}," for x in v)
            lines.append("]")
        else:
            lines.append(f"{_key(k)} = {_scalar(v)}{note}")
    for k, v in tables.items():
        _table(v, path + [k], lines, comment)
