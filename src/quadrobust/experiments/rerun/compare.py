"""Bit-for-bit comparison of numbers, table cells and JSON trees, and readers of the stored
artefacts. Two numbers are equal when they have the same value and sign (so 0.0 and -0.0
differ); two NaNs are equal; a NaN (or a missing value) against a number is a difference."""

from __future__ import annotations

import csv
import json
import math
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np

Table = tuple[list[str], list[list[str]]]


class Tally:
    """Counts what was compared and how it differs."""

    def __init__(self) -> None:
        self.compared = 0
        self.differ = 0
        self.nan_vs_number = 0
        self.text = 0
        self.max_abs = 0.0
        self.structure: list[str] = []

    @property
    def differs(self) -> bool:
        return self.differ > 0 or bool(self.structure)

    def numbers(self, stored: Any, fresh: Any) -> None:
        a = np.asarray(stored, dtype=np.float64).ravel()
        b = np.asarray(fresh, dtype=np.float64).ravel()
        na, nb = np.isnan(a), np.isnan(b)
        equal = ((a == b) & (np.signbit(a) == np.signbit(b))) | (na & nb)
        one_nan = na ^ nb
        bad = ~equal
        self.compared += a.size
        self.differ += int(bad.sum())
        self.nan_vs_number += int(one_nan.sum())
        num = bad & ~one_nan
        if num.any():
            with np.errstate(invalid="ignore"):
                d = np.abs(a[num] - b[num])
            d = np.where(np.isnan(d), np.inf, d)  # inf against -inf
            self.max_abs = max(self.max_abs, float(d.max()))

    def cell(self, stored: str, fresh: str) -> None:
        """Two CSV cells: numbers if both read as numbers, else text compared exactly."""
        a, b = _number(stored), _number(fresh)
        if a is not None and b is not None:
            self.numbers(a, b)
            return
        self.compared += 1
        if stored == fresh:
            return
        self.differ += 1
        if (a is None and stored.strip() == "") or (b is None and fresh.strip() == ""):
            self.nan_vs_number += 1  # a missing value against a value
        else:
            self.text += 1

    def value(self, stored: Any, fresh: Any, where: str = "") -> None:
        """Two JSON values (None is a NaN written as null)."""
        if isinstance(stored, dict) and isinstance(fresh, dict):
            for k in stored:
                if k not in fresh:
                    self.structure.append(f"{where}{k}: not in the re-run")
            for k in fresh:
                if k not in stored:
                    self.structure.append(f"{where}{k}: missing")
                else:
                    self.value(stored[k], fresh[k], f"{where}{k}.")
            if list(stored) != list(fresh) and set(stored) == set(fresh):
                self.structure.append(f"{where or 'top level'}: keys in another order")
            return
        if isinstance(stored, list) and isinstance(fresh, list):
            if len(stored) != len(fresh):
                self.structure.append(f"{where or 'top level'}: {len(stored)} entries stored, "
                                      f"{len(fresh)} re-run")
            for i, (a, b) in enumerate(zip(stored, fresh, strict=False)):
                self.value(a, b, f"{where}[{i}].")
            return
        if _is_num(stored) and _is_num(fresh):
            try:
                self.numbers(float(stored), float(fresh))
            except OverflowError:  # an integer beyond float range stands where a number was
                self.compared += 1
                self.differ += 1
            return
        self.compared += 1
        if type(stored) is type(fresh) and stored == fresh:
            return
        self.differ += 1
        if (stored is None and _is_num(fresh)) or (fresh is None and _is_num(stored)):
            self.nan_vs_number += 1
        else:
            self.text += 1

    def describe(self) -> str:
        parts = []
        if self.differ:
            parts.append(f"{self.differ} of {self.compared} values differ")
            numeric = self.differ - self.nan_vs_number - self.text
            if numeric:
                parts.append(f"max abs difference {self.max_abs:.3g}")
            if self.nan_vs_number:
                parts.append(f"{self.nan_vs_number} a NaN or missing value against a number")
            if self.text:
                parts.append(f"{self.text} text value(s) differ")
        if self.structure:
            shown = "; ".join(self.structure[:4])
            more = len(self.structure) - 4
            parts.append(shown + (f"; and {more} more" if more > 0 else ""))
        return ", ".join(parts) if parts else f"{self.compared} values"


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def names(items: list[str], most: int = 6) -> str:
    """A list of names, shortened."""
    shown = ", ".join(items[:most])
    return shown + (f" and {len(items) - most} more" if len(items) > most else "")


def why(exc: BaseException) -> str:
    """An exception in one short line."""
    text = (str(exc).strip().splitlines() or [""])[0]
    text = text if len(text) <= 160 else text[:157] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def bits_equal(a: float, b: float) -> bool:
    t = Tally()
    t.numbers(a, b)
    return not t.differs


# --- tables ---------------------------------------------------------------------------------


def read_table(path: Path) -> Table:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except csv.Error as exc:
        raise ValueError(f"malformed CSV: {exc}") from None
    if not rows:
        raise ValueError("empty file (no header)")
    return rows[0], rows[1:]


def format_cell(v: Any) -> str:
    """A value as `io.tables.write_rows` writes it."""
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(float(v))
    return str(v)


def column_structure(tally: Tally, stored: list[str], fresh: list[str],
                     order: list[str] | None) -> None:
    """Columns missing from the stored file, columns the re-run does not have, and, when the
    stored `order` matters, the same columns in another order."""
    missing = [c for c in fresh if c not in stored]
    extra = [c for c in stored if c not in fresh]
    if missing:
        tally.structure.append(f"column(s) missing: {names(missing)}")
    if extra:
        tally.structure.append(f"column(s) not in the re-run: {names(extra)}")
    if order is not None and not missing and not extra and order != fresh:
        tally.structure.append("columns in another order")


def compare_tables(tally: Tally, stored: Table, fresh: Table,
                   key: tuple[str, ...] | None = None, label: str = "row") -> None:
    """Cell by cell. With `key`, each fresh row is matched to the stored row with the same key
    columns (stored rows without a fresh row are not compared); without, row by row."""
    sh, srows = stored
    fh, frows = fresh
    column_structure(tally, list(sh), list(fh), list(sh))
    cols = [c for c in fh if c in sh]
    sdicts = _dicts(tally, sh, srows)
    fdicts = [dict(zip(fh, r, strict=False)) for r in frows]
    if key is None:
        if len(sdicts) != len(fdicts):
            tally.structure.append(f"{len(sdicts)} rows stored, {len(fdicts)} re-run")
        pairs = list(zip(sdicts, fdicts, strict=False))
    else:
        if any(k not in sh for k in key):
            tally.structure.append(f"no key column(s) {', '.join(key)}")
            return
        index: dict[tuple[str, ...], dict[str, str]] = {}
        for r in sdicts:
            k = tuple(r.get(c, "") for c in key)
            if k in index:
                tally.structure.append(f"{label} {_key_text(key, k)} stored twice")
            index[k] = r
        pairs = []
        for r in fdicts:
            k = tuple(r.get(c, "") for c in key)
            if k not in index:
                tally.structure.append(f"{label} {_key_text(key, k)} missing")
            else:
                pairs.append((index[k], r))
    for s, f in pairs:
        for c in cols:
            tally.cell(s.get(c, ""), f.get(c, ""))


def _dicts(tally: Tally, header: list[str], rows: list[list[str]]) -> list[dict[str, str]]:
    out = []
    for i, r in enumerate(rows):
        if len(r) != len(header):
            tally.structure.append(f"row {i + 1} has {len(r)} fields, the header {len(header)}")
        out.append(dict(zip(header, r, strict=False)))
    return out


def _key_text(key: tuple[str, ...], values: tuple[str, ...]) -> str:
    return " ".join(f"{k}={v}" for k, v in zip(key, values, strict=True))


def typed_rows(table: Table, text_columns: tuple[str, ...] = ("controller", "status")
               ) -> list[dict[str, Any]]:
    """A stored per-run table back as rows of numbers (`run` as int), as the writer had them."""
    header, rows = table
    out = []
    for r in rows:
        row: dict[str, Any] = {}
        for k, v in zip(header, r, strict=False):
            if v == "":
                continue  # a missing value (write_rows writes it as an empty field)
            if k in text_columns:
                row[k] = v
            elif k == "run":
                row[k] = int(v)
            else:
                num = _number(v)
                row[k] = v if num is None else num
        out.append(row)
    return out


def parquet_table(path: Path) -> Table:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    header = list(table.column_names)
    return header, [[format_cell(r.get(k)) for k in header] for r in table.to_pylist()]


# --- JSON -----------------------------------------------------------------------------------


MAX_READ = 16 * 1024**3  # bytes: far above any folder quadrobust writes


def require_regular(path: Path) -> None:
    """Read only regular files of bounded size (a FIFO would block, /dev/zero never end)."""
    st = os.lstat(path)
    if not stat.S_ISREG(st.st_mode):
        raise ValueError("not a regular file")
    if st.st_size > MAX_READ:
        raise ValueError(f"{st.st_size} bytes, more than a results file holds")


def read_json(path: Path) -> Any:
    require_regular(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except RecursionError:
        raise ValueError("nested too deeply") from None


def as_written(data: Any) -> Any:
    """`data` as `io.folder.write_json` writes it and json reads it back."""
    return json.loads(json.dumps(data, default=lambda o: o.tolist()))


def clean_nan(rows: list[dict]) -> list[dict]:
    """NaN -> None, as the Monte Carlo summary.json is written."""
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in rows]


def compare_table_files(report: Any, stored: Path, fresh: Path, names: list[str],
                        origin: str) -> None:
    """Compare each table `name` (CSV cell by cell, JSON value by value) of the folder `stored`
    with its re-created twin in `fresh`, and report each one; `origin` says where the fresh
    numbers came from."""
    for name in names:
        tally = Tally()
        try:
            if name.endswith(".csv"):
                compare_tables(tally, read_table(stored / name), read_table(fresh / name))
            else:
                tally.value(read_json(stored / name), read_json(fresh / name))
        except (OSError, ValueError, TypeError, OverflowError, RecursionError) as exc:
            report.unchecked(name, f"unreadable ({why(exc)})")
            continue
        if tally.differs:
            report.differs(name, f"{origin}: {tally.describe()}")
        else:
            report.same(name, f"{origin}: {tally.compared} values, bit for bit")
