"""report.html: one self-contained page that works offline.

A table of contents built from the headings (each heading anchored), numbered figures (the PNG
embedded, its PDF and PNG linked beside it), tables with units and the best value of each metric
marked, and the interactive time series drawn by Plotly: plotly.js is embedded once per page,
each series' data sits in a JSON script element, and one driver script draws them all and links
the time axes of the series of one scenario (zoom one, the others follow).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from quadrobust.report.render import (
    Block,
    best_legend,
    chapter_note,
    figure_labels,
    fmt,
    heading_anchors,
    table_parts,
)
from quadrobust.report.tables import number

CSS = """
body{font-family:system-ui,sans-serif;margin:0;line-height:1.45;color:#222}
main{max-width:1150px;margin:0 auto;padding:1em 2em 4em}
nav#contents{font-size:85%;background:#f7f7f7;border:1px solid #ddd;padding:.5em 1em;
 margin:1em 0}
nav#contents ul{margin:.2em 0;padding-left:1.3em}
nav#contents a{text-decoration:none;color:#1a4f8b}
@media (min-width:1500px){nav#contents{position:fixed;left:0;top:0;bottom:0;width:300px;
 overflow:auto;margin:0;border-width:0 1px 0 0}main{margin-left:320px}}
h1,h2,h3,h4{scroll-margin-top:.5em}
div.table{overflow-x:auto;margin:1em 0}
table{border-collapse:collapse;font-size:82%}
td,th{border:1px solid #ccc;padding:2px 6px;vertical-align:top}
td.num{text-align:right;font-variant-numeric:tabular-nums}
th{background:#f0f0f0;text-align:center}
td.best{font-weight:bold;background:#dff0d8}
p.legend{font-size:80%;color:#555;margin-top:-.6em}
figure{margin:1.5em 0}
figure img{max-width:100%;border:1px solid #eee}
figcaption{font-size:85%;color:#333;max-width:60em}
figcaption a{margin-left:.4em}
div.series{width:100%}
"""

# draws every series: point i is at t0 + i * step with the value y0 + q_i * dy, q_i the i-th
# little-endian int16 of the base64 text q (report/series.py encode), the panels on a grid
# of shared-x subplots, the series of one group (one scenario) zoomed together
DRIVER = """
(function(){
  var groups = {};
  function draw(el){
    var spec = JSON.parse(document.getElementById(el.id + '-data').textContent);
    var cols = spec.columns, rows = Math.ceil(spec.panels.length / cols);
    var data = [], layout = {grid:{rows:rows, columns:cols, pattern:'independent',
      ygap:0.25, xgap:0.12}, height:(cols === 1 ? 160 : 190) * rows + 90, margin:{l:60, r:20, t:30, b:45},
      hovermode:'x unified', legend:{orientation:'h', y:1.02, yanchor:'bottom', x:0},
      showlegend:true};
    spec.panels.forEach(function(p, k){
      var ax = k === 0 ? '' : String(k + 1);
      layout['xaxis' + ax] = {matches: k === 0 ? undefined : 'x', showticklabels:true,
        range: spec.xrange, autorange: spec.xrange ? false : true,
        title: k >= spec.panels.length - cols ? {text:spec.xlabel} : undefined};
      layout['yaxis' + ax] = {title:{text:p.label, font:{size:11}}};
      (spec.onsets || []).forEach(function(t){  // disturbance onsets, solid grey as in the figures
        (layout.shapes = layout.shapes || []).push({type:'line', xref:'x' + ax,
          yref:'y' + ax + ' domain', x0:t, x1:t, y0:0, y1:1, layer:'below',
          line:{color:'#b8b8b8', width:1, dash:'solid'}});
      });
      p.traces.forEach(function(tr){
        var b = atob(tr.q), n = b.length / 2, x = new Array(n), y = new Array(n);
        for (var i = 0; i < n; i++) {
          var q = b.charCodeAt(2 * i) | (b.charCodeAt(2 * i + 1) << 8);
          if (q >= 32768) q -= 65536;  // little-endian int16
          x[i] = tr.t0 + i * tr.step;
          y[i] = q === -32768 ? null : tr.y0 + q * tr.dy;
        }
        var trace = {x:x, y:y, name:tr.name, type:'scatter', mode:'lines',
          legendgroup:tr.name, showlegend:k === 0, legendrank:1000 + (tr.rank || 0),
          xaxis:'x' + ax, yaxis:'y' + ax,
          line:{color:tr.color, width:1.2, dash:tr.dash},
          hovertemplate:'%{y:.5g}'};
        if (tr.symbol) {  // the figures' marker, about ten along the line (size 0 elsewhere)
          var every = Math.max(1, Math.floor(n / 10)), off = (tr.rank || 0) * Math.floor(every / 4);
          var size = new Array(n);
          for (var j = 0; j < n; j++) size[j] = (j % every === off % every) ? 6 : 0;
          trace.mode = 'lines+markers';
          trace.marker = {symbol:tr.symbol, size:size, color:tr.color};
        }
        data.push(trace);
      });
    });
    if ((spec.onsets || []).length) {  // the onsets in the legend, as in the figures
      data.push({x:[null], y:[null], name:'disturbance onset', type:'scatter', mode:'lines',
        line:{color:'#b8b8b8', width:1}, hoverinfo:'skip', legendrank:3000});
    }
    layout.legend.itemsizing = 'constant';
    Plotly.newPlot(el, data, layout, {responsive:true, displaylogo:false});
    (groups[spec.group] = groups[spec.group] || []).push(el);
    el.on('plotly_relayout', function(ev){
      if (el._linking) return;
      var upd = {};
      if (ev['xaxis.range[0]'] !== undefined) {
        upd['xaxis.range'] = [ev['xaxis.range[0]'], ev['xaxis.range[1]']];
      } else if (ev['xaxis.range'] !== undefined) {
        upd['xaxis.range'] = ev['xaxis.range'];
      } else if (ev['xaxis.autorange']) {
        upd['xaxis.autorange'] = true;
      } else return;
      groups[spec.group].forEach(function(other){
        if (other === el) return;
        other._linking = true;
        Plotly.relayout(other, upd).then(function(){ other._linking = false; });
      });
    });
  }
  document.querySelectorAll('div.series').forEach(draw);
})();
"""


def _contents(blocks: list[Block], anchors: dict[int, str]) -> str:
    """Nested lists of the headings below the title (level 2 and 3)."""
    out = ["<nav id='contents'><strong>Contents</strong>"]
    depth = 1
    for i, b in enumerate(blocks):
        if b[0] != "h" or b[1] < 2 or b[1] > 3:
            continue
        level = b[1]
        while depth < level:
            out.append("<ul>")
            depth += 1
        while depth > level:
            out.append("</ul>")
            depth -= 1
        out.append(f"<li><a href='#{anchors[i]}'>{html.escape(b[2])}</a></li>")
    out.extend("</ul>" for _ in range(depth - 1))
    out.append("</nav>")
    return "".join(out)


def _table(b: Block) -> str:
    headers, cells, best = table_parts(b)
    raw = [list(r) for r in b[2]]
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = []
    for r, row in enumerate(cells):
        tds = []
        for j, c in enumerate(row):
            cls = ["num"] if number(raw[r][j]) is not None or c in ("n/a", "not settled") else []
            if (r, j) in best:
                cls.append("best")
            attr = f" class='{' '.join(cls)}'" if cls else ""
            tds.append(f"<td{attr}>{html.escape(c)}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
    out = (f"<div class='table'><table><thead><tr>{head}</tr></thead>"
           f"<tbody>{''.join(body)}</tbody></table></div>")
    if best:
        out += f"<p class='legend'>Highlighted: {html.escape(best_legend(b))}</p>"
    return out


def _links(path: Path, folder: Path | None) -> str:
    if folder is None:
        return ""
    links = []
    for suffix in (".pdf", ".png"):
        p = path.with_suffix(suffix)
        if p.is_file():
            rel = html.escape(p.relative_to(folder).as_posix())
            links.append(f"<a href='{rel}'>{suffix[1:].upper()}</a>")
    return " ".join(links)


def _figure(b: Block, label: str, folder: Path | None) -> str:
    path = Path(b[1])
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    fig_id = label.lower().replace(" ", "-")
    return (f"<figure id='{fig_id}'><img src='data:image/png;base64,{data}' "
            f"alt='{html.escape(label)}: {html.escape(b[2])}'>"
            f"<figcaption><strong>{html.escape(label)}.</strong> {html.escape(b[2])}"
            f"{html.escape(chapter_note(b))} {_links(path, folder)}</figcaption></figure>")


def _series(b: Block, label: str, k: int) -> str:
    spec = b[1]
    data = json.dumps(spec, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return (f"<figure class='interactive'><div class='series' id='series-{k}'></div>"
            f"<script type='application/json' id='series-{k}-data'>{data}</script>"
            f"<figcaption><strong>{html.escape(label)}.</strong> "
            f"{html.escape(spec['caption'])} Drag to zoom (double-click resets); the time axes "
            "of this scenario's interactive figures move together.</figcaption></figure>")


def plotly_js() -> str:
    from plotly.offline import get_plotlyjs

    return get_plotlyjs()


def to_html(blocks: list[Block], title: str, folder: Path | None = None) -> str:
    anchors = heading_anchors(blocks)
    labels = figure_labels(blocks)
    has_series = any(b[0] == "series" for b in blocks)
    out = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
           "<meta name='viewport' content='width=device-width, initial-scale=1'>"
           f"<title>{html.escape(title)}</title><style>{CSS}</style>"]
    if has_series:
        out.append(f"<script>{plotly_js()}</script>")
    out.append("</head><body><main>")
    placed = False
    for i, b in enumerate(blocks):
        kind = b[0]
        if kind == "h" and b[1] >= 2 and not placed:
            out.append(_contents(blocks, anchors))
            placed = True
        if kind == "h":
            out.append(f"<h{b[1]} id='{anchors[i]}'>{html.escape(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{html.escape(b[1])}</p>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{html.escape(fmt(x))}</li>" for x in b[1])
                       + "</ul>")
        elif kind == "table":
            out.append(_table(b))
        elif kind == "img":
            out.append(_figure(b, labels[i], folder))
        elif kind == "series":
            out.append(_series(b, labels[i], i))
    if has_series:
        out.append(f"<script>{DRIVER}</script>")
    out.append("</main></body></html>")
    return "\n".join(out)
