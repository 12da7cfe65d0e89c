"""A job's progress after its runs (analysis, tables, figures, report): the callback
`progress(done, total, what)` of cli/common.py's progress_bar, when the caller gave one."""

from __future__ import annotations

from typing import Any


def phase(progress: Any, done: int, total: int, what: str) -> None:
    """`what` starts with the phase word ("tables: ...", "report: ..."): a new word starts
    that phase's count and time remaining."""
    if progress is not None:
        progress(done, total, what)
