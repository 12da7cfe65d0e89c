"""report.md and a self-contained report.html from blocks built out of the results."""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Any

Block = tuple[Any, ...]  # ("h", level, text) | ("p", text) | ("list", items) |
#                          ("table", headers, rows) | ("img", path, caption)


def fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "not settled"
        return f"{v:.4g}"
    return str(v)


def to_markdown(blocks: list[Block], folder: Path) -> str:
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "list":
            out.extend(f"- {item}" for item in b[1])
        elif kind == "table":
            headers, rows = b[1], b[2]
            out.append("| " + " | ".join(headers) + " |")
            out.append("|" + "---|" * len(headers))
            out.extend("| " + " | ".join(fmt(c).replace("|", "\\|") for c in row) + " |"
                       for row in rows)
        elif kind == "img":
            out.append(f"![{b[2]}]({Path(b[1]).relative_to(folder).as_posix()})")
            out.append(f"*{b[2]}*")
        out.append("")
    return "\n".join(out)


CSS = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
       "table{border-collapse:collapse;font-size:85%;margin:1em 0}"
       "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
       "th{background:#f0f0f0}img{max-width:100%}figcaption{font-size:85%;color:#444}")


def to_html(blocks: list[Block], title: str) -> str:
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
           f"<style>{CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{html.escape(b[1])}</p>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{html.escape(h)}</th>" for h in b[1])
            body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt(c))}</td>" for c in row)
                           + "</tr>" for row in b[2])
            out.append(f"<table><tr>{head}</tr>{body}</table>")
        elif kind == "img":
            data = base64.b64encode(Path(b[1]).read_bytes()).decode("ascii")
            out.append(f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(b[2])}'>"
                       f"<figcaption>{html.escape(b[2])}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(blocks: list[Block], folder: Path, title: str) -> list[Path]:
    md = folder / "report.md"
    md.write_text(to_markdown(blocks, folder), encoding="utf-8")
    page = folder / "report.html"
    page.write_text(to_html(blocks, title), encoding="utf-8")
    return [md, page]
