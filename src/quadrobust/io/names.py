"""Names from files (scenario, variant, controller names, titles) made into safe file names.

A scenario file may name itself ``"../../x"`` or ``"a/b"``; such a name must never choose where
quadrobust writes. Every name that becomes part of a path goes through `safe_name` (letters,
digits, ``-`` and ``_``; everything else, dots and separators included, becomes ``_``), and a set
of paths built from names is checked with `check_unique` before anything is written, so two
names that map to the same file are refused instead of one overwriting the other.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from quadrobust.errors import ConfigError

MAX_NAME = 80  # characters kept of a name in a file name
_UNSAFE = re.compile(r"[^A-Za-z0-9_-]")


def safe_name(text: str) -> str:
    """`text` as a file-name component: [A-Za-z0-9_-] only, at most MAX_NAME characters."""
    name = _UNSAFE.sub("_", str(text))[:MAX_NAME]
    return name or "_"


def check_unique(names: Iterable[tuple[str, str]], source: str) -> None:
    """`names` are (original, file name) pairs: refuse two entries that give one file name."""
    seen: dict[str, str] = {}
    for original, file_name in names:
        if file_name in seen:
            other = seen[file_name]
            what = (f"'{original}' is named twice" if other == original else
                    f"'{other}' and '{original}' would both be written as '{file_name}' (names "
                    "become letters, digits, '-' and '_' in file names)")
            raise ConfigError(source, f"{what}; rename one of them")
        seen[file_name] = original
