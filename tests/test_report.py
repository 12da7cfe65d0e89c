"""The report renderer: contents = headings, consecutive figure numbers, the best value of each
metric column marked (ties, NaN, 'not settled', diverged rows), units in metric headers, no
Python reprs in any cell, plotly.js once per page, and the min/max decimation."""

from __future__ import annotations

import math
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from quadrobust.report import metric_units
from quadrobust.report.render import figure_labels, fmt, table_parts, to_markdown, write_report
from quadrobust.report.render_html import to_html
from quadrobust.report.series import decode, encode, min_max_decimate
from quadrobust.report.setup_report import flatten, in_repo, source_ref
from quadrobust.report.tables import best_cells

PNG = (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00"
       b"\x00\x1f\x15\xc4\x89\x00\x00\x00\rIDATx\x9cc\xf8\x0f\x00\x00\x01\x01\x00\x05\x18\xd8N"
       b"\x00\x00\x00\x00IEND\xaeB`\x82")


# what a dict, list, tuple or a bare Python constant looks like when printed with str()
REPR = re.compile(r"\{['\"}]|\[['\"\]\d.-]|\b(True|False|None)\b|^\(.*\)$|': ")


class Page(HTMLParser):
    """Collects the contents' links, the headings' ids and texts, the cells and the figures."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.headings: list[tuple[str, str]] = []
        self.cells: list[tuple[str, str]] = []  # (class, text)
        self.headers: list[str] = []
        self.captions: list[str] = []
        self._in: list[tuple[str, dict]] = []
        self._text = ""

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a" and a.get("href", "").startswith("#"):
            self.links.append(a["href"][1:])
        self._in.append((tag, a))
        self._text = ""

    def handle_data(self, data):
        self._text += data

    def handle_endtag(self, tag):
        if not self._in:
            return
        _, a = self._in.pop()
        if tag in ("h2", "h3"):
            self.headings.append((a.get("id", ""), self._text))
        elif tag == "td":
            self.cells.append((a.get("class", ""), self._text))
        elif tag == "th":
            self.headers.append(self._text)
        elif tag == "strong" and self._in and self._in[-1][0] == "figcaption":
            self.captions.append(self._text)


def _blocks(png: Path) -> list[tuple]:
    nan, inf = float("nan"), float("inf")
    return [
        ("h", 1, "Title"),
        ("p", "intro"),
        ("h", 2, "Metrics"),
        ("h", 3, "Scenario A"),
        ("table", ["controller", "status", "rmse_pos", "tv_u_m", "ess_x", "settling_time_start"],
         [["a", "ok", 0.30, 2.0, -0.5, nan],
          ["b", "ok", 0.10, 2.0, 0.2, 1.5],
          ["c", "ok", 0.10, 3.0, -0.1, inf],
          ["d", "diverged", 0.01, 0.5, 0.0, 0.1]], {"best": True}),
        ("h", 2, "Figures"),
        ("img", png, "states of a and b", {"chapter": "Fig. 3"}),
        ("series", {"kind": "states", "group": "g", "columns": 1, "xlabel": "t [s]",
                    "caption": "interactive states",
                    "panels": [{"label": "x [m]", "traces": [
                        {"name": "a", "color": "#000000", "dash": "solid", "t0": 0.0,
                         "step": 0.1, **encode(np.array([0.0, 1.0, np.nan]))}]}]}),
        ("img", png, "inputs"),
        ("h", 3, "Figures"),  # a repeated heading gets its own anchor
        ("series", {"kind": "inputs", "group": "g", "columns": 1, "xlabel": "t [s]",
                    "caption": "standalone", "panels": []}),
        ("img", png, "trajectory"),
    ]


@pytest.fixture()
def page(tmp_path):
    figs = tmp_path / "figures"
    figs.mkdir()
    png = figs / "a_states.png"
    png.write_bytes(PNG)
    png.with_suffix(".pdf").write_bytes(b"%PDF-1.4\n")
    blocks = _blocks(png)
    write_report(blocks, tmp_path, "Title")
    return tmp_path, blocks


def test_contents_lists_every_heading_and_links_its_anchor(page):
    folder, blocks = page
    p = Page()
    p.feed((folder / "report.html").read_text())
    assert [t for _, t in p.headings] == [b[2] for b in blocks if b[0] == "h" and b[1] in (2, 3)]
    ids = [i for i, _ in p.headings]
    assert len(set(ids)) == len(ids) and all(ids)
    assert p.links == ids  # the contents: every heading, in order, by its anchor


def test_figures_are_numbered_consecutively_interactive_views_share_the_number(page):
    folder, blocks = page
    labels = figure_labels(blocks)
    assert list(labels.values()) == ["Figure 1", "Figure 1, interactive", "Figure 2",
                                     "Figure 3", "Figure 4"]
    p = Page()
    p.feed((folder / "report.html").read_text())
    assert p.captions == [f"{x}." for x in labels.values()]
    md = (folder / "report.md").read_text()
    assert re.findall(r"\*(Figure \d+)", md) == ["Figure 1", "Figure 2", "Figure 3", "Figure 4"]
    assert "Corresponds to the chapter's Fig. 3." in md
    assert "[PDF](figures/a_states.pdf)" in md
    html = (folder / "report.html").read_text()
    assert "href='figures/a_states.pdf'" in html


def test_best_value_per_metric_column_with_ties_nan_and_diverged_rows(page):
    _, blocks = page
    headers, cells, best = table_parts(blocks[4])
    # rmse_pos: b and c tie at 0.10 (d is lower but diverged); tv_u_m: a and b tie at 2.0;
    # ess_x: closest to zero is c (-0.1); settling: b (NaN and inf never win)
    assert best == {(1, 2), (2, 2), (0, 3), (1, 3), (2, 4), (1, 5)}
    assert cells[0][5] == "n/a" and cells[2][5] == "not settled"
    md = to_markdown(blocks, page[0])
    row_b = next(line for line in md.splitlines() if line.startswith("| b |"))
    assert row_b == "| b | ok | **0.1** | **2** | 0.2 | **1.5** |"
    p = Page()
    p.feed(to_html(blocks, "t", page[0]))
    marked = [t for cls, t in p.cells if "best" in cls]
    assert marked == ["2", "0.1", "2", "1.5", "0.1", "-0.1"]  # row by row


def test_one_metric_per_row_marks_the_best_of_each_row():
    nan = float("nan")
    block = ("table", ["metric", "a", "b", "c"],
             [["status", "ok", "ok", "diverged"], ["rmse_pos", 0.2, 0.2, 0.01],
              ["settling_time_start", nan, 3.0, 1.0], ["ess_x", -0.3, 0.1, 0.0]],
             {"by_row": True})
    headers, cells, best = table_parts(block)
    assert best == {(1, 1), (1, 2), (2, 2), (3, 2)}  # ties, NaN, the diverged c never wins
    assert [r[0] for r in cells] == ["status", "3-D RMSE [m]", "settle start [s]", "e_ss x [m]"]


def test_best_cells_directions_and_lone_values():
    rows = [[1.0, 5.0, "x"], [2.0, 7.0, "-"], [float("nan"), 7.0 + 1e-12, "3"]]
    assert best_cells(rows, {0: "lower", 1: "higher"}) == {(0, 0), (1, 1), (2, 1)}
    assert best_cells(rows, {2: "lower"}) == {(2, 2)}  # the only number: the others are text
    assert best_cells([[1.0]], {0: "lower"}) == set()  # one row: nothing to compare
    assert best_cells([["1"], ["0.5"]], {0: "lower"}) == {(1, 0)}  # numeric strings count
    with pytest.raises(ValueError, match="expected lower, higher or zero"):
        best_cells(rows, {0: "smaller"})


def test_metric_headers_carry_units_and_every_metric_declares_a_direction(page):
    _, blocks = page
    headers, _, _ = table_parts(blocks[4])
    assert headers == ["controller", "status", "3-D RMSE [m]", "TV u_m [N]", "e_ss x [m]",
                       "settle start [s]"]
    for name, m in metric_units.METRICS.items():
        assert m.unit and m.label, name
        assert m.better in ("lower", "higher", "zero", None), name
    assert metric_units.header("ci_u_phi") == "CI u_phi [N m]"
    assert metric_units.header("energy_u_theta") == "energy u_theta [(N m)^2 s]"
    assert metric_units.header("controller") == "controller"
    # every metric a run's summary holds has an entry
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.scenario.config import load_scenario

    s = load_scenario("scenario2", duration=0.2)
    summary = analyse(simulate(s, "pidsmc"), s).summary
    numeric = [k for k, v in summary.items() if isinstance(v, float)]
    assert [k for k in numeric if k not in metric_units.METRICS] == []


def test_fmt_never_prints_a_python_repr():
    assert fmt({"a": 1.0, "b": {"c": True}}) == "a = 1; b = c = yes"
    assert fmt([0.94031, 0.94031, 0.94031]) == "0.9403, 0.9403, 0.9403"
    assert fmt(np.array([1.5, 2.0])) == "1.5, 2"
    assert fmt(np.float64(math.inf)) == "not settled"
    assert fmt(None) == "-" and fmt(np.bool_(False)) == "no" and fmt(()) == "-"
    assert fmt({"b", "a"}) == "a, b"
    from quadrobust.control.builtin import Cascade

    assert fmt(Cascade()).startswith("command_filter = yes; omega_f = 50")


def test_setup_cells_hold_no_dict_or_list_repr(tmp_path):
    """The set-up of a real comparison: every table cell, heading and paragraph (all built from
    the runs' settings) is free of reprs."""
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.report.chapter_report import setup_blocks
    from quadrobust.scenario.config import load_scenario

    s = load_scenario("scenario2", duration=0.1)
    recs = [analyse(simulate(s, c), s) for c in ("bsc", "smc", "pidsmc", "pid", "se3", "lqr")]

    class C:
        variant, scenario, description, reference = "baseline", "scenario2", "x", "E38, §4"

    blocks = setup_blocks(recs, [C()])
    texts = []
    for b in blocks:
        if b[0] == "table":
            headers, cells, _ = table_parts(b)
            texts += headers + [c for row in cells for c in row]
        elif b[0] in ("p", "h"):
            texts.append(b[-1])
    bad = [t for t in texts if REPR.search(t)]
    assert bad == []
    assert "pid" in " ".join(texts) and "0.9403, 0.9403, 0.9403" in " ".join(texts)
    assert "docs/model.md E38, §4" in texts
    assert not [t for t in texts if re.search(r"\bspec\b", t)]


def test_citations_point_into_the_repository():
    assert in_repo("Set A (spec §5)") == "Set A (docs/model.md §5)"
    assert in_repo("spec E39 notes") == "docs/model.md E39 notes"
    assert source_ref("§8.1") == "docs/model.md §8.1" and source_ref("wind") == "wind"
    assert flatten({"a": {"b": 1, "c": [1, 2]}, "d": "x"}) == [("a.b", 1), ("a.c", [1, 2]),
                                                               ("d", "x")]
    src = Path(__file__).resolve().parents[1] / "src" / "quadrobust" / "report"
    for py in src.glob("*.py"):
        text = py.read_text()
        assert "spec/model.md" not in text and "shared/" not in text, py.name


def test_plotly_js_once_per_page_and_only_with_series(page):
    folder, blocks = page
    html = (folder / "report.html").read_text()
    assert html.count("Plotly.newPlot") == 1  # the one driver draws every series
    marker = "plotly.js v"
    assert html.count(marker) >= 1
    head = html.split("</head>")[0]
    assert head.count("<script>") == 1 and marker in head
    plain = to_html([b for b in blocks if b[0] != "series"], "t", folder)
    assert marker not in plain and "<script" not in plain


def test_min_max_decimation_keeps_the_envelope_in_time_order():
    t = np.arange(100_000) * 1e-3
    y = np.sin(2 * np.pi * 1.0 * t) + 0.3 * np.sign(np.sin(2 * np.pi * 200 * t))  # chatter
    pts, k = min_max_decimate(y, buckets=500)
    assert k == 200 and pts.size == 1000
    assert pts.max() == pytest.approx(y.max()) and pts.min() == pytest.approx(y.min())
    span = y[:k]
    first, second = pts[0], pts[1]
    assert {first, second} == {span.min(), span.max()}
    assert (np.argmin(span) < np.argmax(span)) == (first == span.min())
    short = np.arange(10.0)
    same, k0 = min_max_decimate(short, buckets=500)
    assert k0 == 0 and np.array_equal(same, short)
    gaps = np.array([np.nan] * 600 + [1.0, 2.0] * 1000)
    pts, k = min_max_decimate(gaps, buckets=100)
    assert np.isnan(pts[0]) and np.nanmax(pts) == 2.0


def test_int16_encoding_round_trips_within_its_step_and_keeps_gaps():
    rng = np.random.default_rng(1)
    y = np.concatenate([rng.normal(0.3, 2.0, 5000), [np.nan, np.inf], [1e-3]])
    tr = encode(y)
    back = decode(tr)
    ok = np.isfinite(y)
    span = np.ptp(y[ok])
    assert tr["dy"] == pytest.approx(span / 65534)
    assert np.max(np.abs(back[ok] - y[ok])) <= tr["dy"] / 2 * (1 + 1e-9)
    assert np.isnan(back[~ok]).all()
    flat = decode(encode(np.full(4, 2.5)))  # a constant: no range, exact
    assert np.array_equal(flat, np.full(4, 2.5))
    assert len(tr["q"]) == 4 * math.ceil(2 * y.size / 3)  # base64 of 2 bytes per value


def test_figure_captions_name_the_scenario_controllers_units_and_chapter_figure(tmp_path):
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.report.figure_report import figure_blocks
    from quadrobust.scenario.config import load_scenario

    s = load_scenario("scenario1", duration=0.3)
    recs = [analyse(simulate(s, c), s) for c in ("bsc", "pidsmc")]
    paths = []
    for stem in ("scenario1_states", "scenario1_inputs", "scenario1_errors",
                 "scenario1_pidsmc_measured"):
        p = tmp_path / f"{stem}.png"
        p.write_bytes(PNG)
        paths += [p, p.with_suffix(".pdf")]
    blocks = figure_blocks(paths, "scenario1", recs)
    kinds = [b[0] for b in blocks]
    assert kinds == ["img", "series", "img", "series", "img", "img"]  # a PDF is a link
    title = s.config.scenario.title
    states, inputs, errors, measured = (b for b in blocks if b[0] == "img")
    for b in (states, inputs, errors):
        assert title in b[2] and "BsC" in b[2] and "PIDSMC" in b[2]
        assert re.search(r"\[(m|rad|N|N m)\]", b[2])  # a unit
        assert "scenario1: scenario1" not in b[2]
    assert "[N]" in inputs[2] and "[N m]" in inputs[2]
    assert states[3] == {"chapter": "Fig. 3"} and inputs[3] == {"chapter": "Fig. 4"}
    assert errors[3] == {}
    assert "PIDSMC" in measured[2] and "BsC" not in measured[2]  # one controller's run
    spec = blocks[1][1]
    assert [p["label"] for p in spec["panels"]] == ["x [m]", "phi [rad]", "y [m]",
                                                    "theta [rad]", "z [m]", "psi [rad]"]
    names = [t["name"] for t in spec["panels"][0]["traces"]]
    assert sorted(names) == ["BsC", "PIDSMC", "reference"]
    assert "Every sample (1 ms)" in spec["caption"] and title in spec["caption"]
    x = decode(spec["panels"][0]["traces"][-1])  # the reference, within its 16-bit step
    step = spec["panels"][0]["traces"][-1]["dy"]
    assert np.allclose(x, recs[0].result["x_ref"], atol=step)


def test_interactive_traces_keep_the_figures_dashes_and_markers(tmp_path):
    """BsC and SMC are both solid: the interactive view gives each controller the figures'
    dash pattern and marker, the onsets a legend entry, and the time axis from the run's start."""
    from quadrobust.analysis.runs import analyse
    from quadrobust.engine.simulate import simulate
    from quadrobust.plots import style
    from quadrobust.report.figure_report import series_blocks
    from quadrobust.scenario.config import load_scenario

    s = load_scenario("scenario1", duration=5.5)
    recs = [analyse(simulate(s, c), s) for c in ("bsc", "smc", "pidsmc")]
    spec = series_blocks(recs, "states", "T")[0][1]
    traces = spec["panels"][0]["traces"]
    ctrl = [t for t in traces if t["name"] != "reference"]
    assert len({(t["dash"], t["symbol"]) for t in ctrl}) == 3
    assert {t["symbol"] for t in ctrl} == {"circle", "square", "triangle-up"}
    ref = [t for t in traces if t["name"] == "reference"][0]
    assert ref["dash"] == "dashdot" and "dash-dot" in spec["caption"]
    assert traces[-1] is ref  # drawn last: on top
    assert spec["onsets"] == [5.0] and spec["xrange"][0] == 0.0
    assert style.plotly_dash("-") == "solid"
    assert style.plotly_dash((0, (4, 1.5))) == "7px,3px"
    page = to_html([("series", spec)], "t")
    assert "disturbance onset" in page and "lines+markers" in page


def test_study_and_sweep_figures_get_real_captions():
    """The Monte Carlo and sweep pages captioned their figures with the bare file stem."""
    import inspect

    from quadrobust.report import montecarlo_report

    src = inspect.getsource(montecarlo_report)
    assert 'p.stem.replace("_", " ")' not in src and '"sweep") for p' not in src
    assert montecarlo_report.axis_header("mass") == "mass [kg]"
    assert montecarlo_report.axis_header("x0_dz") == "x0_dz [m/s]"
