"""report.md and a self-contained report.html from blocks built out of the results.

Blocks:
  ("h", level, text)                      a heading (anchored, listed in the HTML's contents)
  ("p", text)                             a paragraph
  ("list", items)                         a bulleted list
  ("table", headers, rows[, options])     a table; a header that is a metric name (metric_units)
                                          shows its label and unit; options: {"best": True}
                                          marks the best value of every metric column,
                                          {"better": {header: "lower"|"higher"|"zero"}} of the
                                          named columns, {"by_row": True}: one metric per row
                                          (its name first), the best of each row
  ("img", path, caption[, options])       a PNG figure, numbered "Figure N"; options:
                                          {"chapter": "Fig. 3"} names the chapter's figure it
                                          corresponds to;
                                          the PDF beside the PNG is linked
  ("series", spec)                        an interactive Plotly time series (report.html only;
                                          report/series.py builds the spec); right after an
                                          "img" it is that figure's interactive view
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from quadrobust.report import metric_units
from quadrobust.report.tables import best_cells

Block = tuple[Any, ...]


def fmt(v: Any) -> str:
    """A cell or a value in text: numbers to 4 significant digits, never a Python repr."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "not settled"
        return f"{v:.4g}"
    if v is None:
        return "-"
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if hasattr(v, "model_dump"):  # a settings model: its fields, not its repr
        v = v.model_dump()
    if isinstance(v, (set, frozenset)):
        v = sorted(v, key=str)
    if isinstance(v, dict):
        return "; ".join(f"{k} = {fmt(x)}" for k, x in v.items()) or "-"
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x) for x in v) or "-"
    return str(v)


def table_parts(block: Block) -> tuple[list[str], list[list[str]], set[tuple[int, int]]]:
    """Headers with units, cells as text, and the (row, column) cells holding a best value."""
    headers, rows = list(block[1]), [list(r) for r in block[2]]
    options = block[3] if len(block) > 3 else {}
    if options.get("by_row"):
        best = _best_by_row(headers, rows)
    else:
        better: dict[int, str] = {}
        for j, h in enumerate(headers):
            way = options.get("better", {}).get(h)
            if way is None and options.get("best"):
                way = metric_units.better(h)
            if way is not None:
                better[j] = way
        status = headers.index("status") if "status" in headers else None
        best = best_cells(rows, better, status)
    labels = [metric_units.header(h) for h in headers]
    metric_col = 0 if options.get("by_row") else (
        headers.index("metric") if "metric" in headers else None)
    cells = [[metric_units.header(c) if j == metric_col and isinstance(c, str) else fmt(c)
              for j, c in enumerate(r)] for r in rows]
    return labels, cells, best


def best_legend(block: Block) -> str:
    """The sentence under a table with marked values."""
    options = block[3] if len(block) > 3 else {}
    where = "row" if options.get("by_row") else "column"
    return (f"the best value of each {where} (the lowest, or the highest where higher is "
            "better; a signed error: the closest to zero); ties all marked; n/a, not settled "
            "and diverged runs never.")


def _best_by_row(headers: list[str], rows: list[list[Any]]) -> set[tuple[int, int]]:
    """A table with one metric per row (its name in the first cell) and one run per column
    after the first: the best of each row; a "status" row rules out the runs not "ok"."""
    columns = [[r[j] for r in rows] for j in range(1, len(headers))]  # one per run
    better = {i: way for i, r in enumerate(rows) if (way := metric_units.better(r[0]))}
    status = next((i for i, r in enumerate(rows) if r[0] == "status"), None)
    return {(i, j + 1) for j, i in best_cells(columns, better, status)}


def figure_labels(blocks: list[Block]) -> dict[int, str]:
    """'Figure N' for every figure block (by index); an interactive series right after a
    figure is that figure's interactive view and shares its number."""
    labels: dict[int, str] = {}
    n = 0
    for i, b in enumerate(blocks):
        if b[0] == "img":
            n += 1
            labels[i] = f"Figure {n}"
        elif b[0] == "series":
            if i > 0 and blocks[i - 1][0] == "img":
                labels[i] = f"Figure {n}, interactive"
            else:
                n += 1
                labels[i] = f"Figure {n}"
    return labels


def chapter_note(block: Block) -> str:
    options = block[3] if len(block) > 3 else {}
    chap = options.get("chapter")
    return f" Corresponds to the chapter's {chap}." if chap else ""


def slug(text: str, taken: set[str]) -> str:
    """An anchor from a heading's text, unique among `taken` (which it joins)."""
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
    s, k = base, 2
    while s in taken:
        s, k = f"{base}-{k}", k + 1
    taken.add(s)
    return s


def heading_anchors(blocks: list[Block]) -> dict[int, str]:
    taken: set[str] = {"contents"}
    return {i: slug(b[2], taken) for i, b in enumerate(blocks) if b[0] == "h"}


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: list[Block], folder: Path) -> str:
    out: list[str] = []
    labels = figure_labels(blocks)
    for i, b in enumerate(blocks):
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "list":
            out.extend(f"- {fmt(item)}" for item in b[1])
        elif kind == "table":
            headers, cells, best = table_parts(b)
            out.append("| " + " | ".join(_md_cell(h) for h in headers) + " |")
            out.append("|" + "---|" * len(headers))
            out.extend("| " + " | ".join(
                f"**{_md_cell(c)}**" if (r, j) in best else _md_cell(c)
                for j, c in enumerate(row)) + " |" for r, row in enumerate(cells))
            if best:
                out.append("")
                out.append("Bold: " + best_legend(b))
        elif kind == "img":
            rel = Path(b[1]).relative_to(folder).as_posix()
            out.append(f"![{labels[i]}]({rel})")
            pdf = Path(b[1]).with_suffix(".pdf")
            link = f" [PDF]({pdf.relative_to(folder).as_posix()})" if pdf.is_file() else ""
            out.append(f"*{labels[i]}: {b[2]}{chapter_note(b)}*{link}")
        elif kind == "series":
            if labels[i].endswith("interactive"):
                continue
            out.append(f"*{labels[i]} (interactive, in report.html): {b[1]['caption']}*")
        out.append("")
    return "\n".join(out)


def write_report(blocks: list[Block], folder: Path, title: str) -> list[Path]:
    from quadrobust.report.render_html import to_html

    md = folder / "report.md"
    md.write_text(to_markdown(blocks, folder), encoding="utf-8")
    page = folder / "report.html"
    page.write_text(to_html(blocks, title, folder), encoding="utf-8")
    return [md, page]
