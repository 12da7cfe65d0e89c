"""Per-run tables (Monte Carlo runs, sweep points, summaries) as CSV and, optionally, Parquet."""

from __future__ import annotations

import csv
from pathlib import Path

from quadrobust.errors import ConfigError

PARQUET_HINT = "it needs pyarrow: pip install 'quadrobust[parquet]'"


def table_keys(rows: list[dict]) -> list[str]:
    """Column names in order of first appearance (rows may lack columns, e.g. sampled values)."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    return keys


def write_rows(path: Path, rows: list[dict]) -> None:
    """CSV with floats at full precision (repr); a missing value is an empty field."""
    keys = table_keys(rows)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for r in rows:
            w.writerow([repr(r[k]) if isinstance(r.get(k), float) else r.get(k, "") for k in keys])


def require_parquet(option: str = "--parquet") -> None:
    """Refuse the option before anything runs when pyarrow is not installed."""
    try:
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise ConfigError(option, PARQUET_HINT) from exc


def write_rows_parquet(path: Path, rows: list[dict]) -> None:
    """The same table as write_rows, as Parquet: one typed column per key (missing -> null)."""
    require_parquet()
    import pyarrow as pa
    import pyarrow.parquet as pq

    keys = table_keys(rows)
    table = pa.table({k: [r.get(k) for r in rows] for k in keys})
    pq.write_table(table, path)
