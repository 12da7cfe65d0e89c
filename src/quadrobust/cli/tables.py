"""Terminal tables that fit the terminal (80 columns when the output is piped) without cutting a
value: as they are when they fit; else transposed (one row per column, one column per row);
else split into several tables, each repeating the key columns.

Rich shrinks a table that is too wide by cutting its cells ("0.09…"); a researcher who pipes the
summary into a file then reads truncated numbers. Here a cell is never narrower than its longest
value, and headers wrap at spaces only.
"""

from __future__ import annotations

import sys

from rich.console import Group
from rich.table import Table
from rich.text import Text

BORDER = 3  # rich's box: "│ " before a cell and " " after it
EDGE = 1  # the closing "│"


def table_width() -> int:
    """The width tables must fit: the terminal's, or 80 when stdout is not a terminal."""
    if sys.stdout.isatty():
        from shutil import get_terminal_size

        return max(40, get_terminal_size((80, 24)).columns)
    return 80


def _longest_word(text: str) -> int:
    return max([len(w) for w in text.split()] or [0])


def _need(header: str, cells: list[str]) -> int:
    """The narrowest a column can be: its header's longest word, and its longest value -- or,
    in a column of text, its longest word (text wraps at spaces; a number never wraps)."""
    numbers = all(_is_number(c) or " " not in c for c in cells)
    return max([_longest_word(header)]
               + [len(c) if numbers else _longest_word(c) for c in cells])


def _widths(headers: list[str], rows: list[list[str]]) -> list[int]:
    return [_need(h, [r[i] for r in rows]) for i, h in enumerate(headers)]


def _total(widths: list[int]) -> int:
    return sum(w + BORDER for w in widths) + EDGE


def _fitted(headers: list[str], rows: list[list[str]], width: int) -> list[int]:
    """Column widths: the natural ones when they fit, else the widest columns narrowed one
    character at a time, never below _need (so only headers wrap)."""
    need = _widths(headers, rows)
    w = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(headers)]
    while _total(w) > width:
        slack = [(wi - ni, i) for i, (wi, ni) in enumerate(zip(w, need, strict=True)) if wi > ni]
        if not slack:
            break
        w[max(slack)[1]] -= 1
    return w


def _table(title: str, headers: list[str], rows: list[list[str]], numeric: list[bool],
           width: int) -> Table:
    t = Table(title=title, title_justify="left")
    for h, w, num in zip(headers, _fitted(headers, rows, width), numeric, strict=True):
        t.add_column(Text(h), justify="right" if num else "left", width=w, overflow="fold")
    for r in rows:
        t.add_row(*(Text(c) for c in r))  # Text: a "[m]" in a cell is never read as markup
    return t


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text in ("", "n/a", "nan", "inf", "-inf")
    return True


def fit_table(title: str, headers: list[str], rows: list[list[str]], keys: int = 1,
              width: int | None = None) -> Group:
    """The table, fitted to `width` (default table_width()). `keys`: how many leading columns
    name a row (repeated in every part when the table is split)."""
    width = table_width() if width is None else width
    rows = [[str(c) for c in r] for r in rows]
    if any(len(r) != len(headers) for r in rows):
        raise ValueError("every row needs one cell per header")
    numeric = [bool(rows) and all(_is_number(r[i]) for r in rows) for i in range(len(headers))]
    if _total(_widths(headers, rows)) <= width:
        return Group(_table(title, headers, rows, numeric, width))
    # transposed: the key cells of each row become its column header
    names = [" ".join(r[:keys]) for r in rows]
    t_headers = [" / ".join(headers[:keys])] + names
    t_rows = [[headers[i]] + [r[i] for r in rows] for i in range(keys, len(headers))]
    if _total(_widths(t_headers, t_rows)) <= width:
        return Group(_table(title + " (transposed)", t_headers, t_rows,
                            [False] + [True] * len(rows), width))
    # split: as many value columns per part as fit beside the key columns
    parts: list[Table] = []
    key_w = _widths(headers[:keys], [r[:keys] for r in rows])
    i = keys
    while i < len(headers):
        j = i + 1
        while (j < len(headers) and _total(key_w + _widths(headers[i:j + 1],
                                                           [r[i:j + 1] for r in rows])) <= width):
            j += 1
        cols = list(range(keys)) + list(range(i, j))
        parts.append(_table(f"{title} ({len(parts) + 1})" if parts or j < len(headers) else title,
                            [headers[c] for c in cols], [[r[c] for c in cols] for r in rows],
                            [numeric[c] for c in cols], width))
        i = j
    return Group(*parts)
