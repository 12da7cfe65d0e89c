"""report.html in a real browser (Playwright driving Debian's Chromium), offline.

On the report of a short `quadrobust compare`: the page loads with no console error and no
failed or outside request, every contents link resolves to a heading, every image decoded,
every interactive graph rendered its traces, zooming (Plotly.relayout and a mouse drag)
changes the time axis, the linked graphs follow, and hovering shows values.
"""

from __future__ import annotations

import os
import shutil

import pytest
from typer.testing import CliRunner

from quadrobust.cli import app

pytestmark = pytest.mark.slow  # a comparison and a browser: about 20 s


def chromium_path() -> str:
    path = os.environ.get("QUADROBUST_CHROMIUM") or shutil.which("chromium")
    if not path:
        pytest.fail("no Chromium found: install the Debian package `chromium` "
                    "(apt-get install chromium) or set QUADROBUST_CHROMIUM to its executable")
    return path


def test_a_missing_chromium_fails_and_says_what_to_install(monkeypatch):
    monkeypatch.delenv("QUADROBUST_CHROMIUM", raising=False)
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(pytest.fail.Exception, match="install the Debian package `chromium`"):
        chromium_path()


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser") / "cmp"
    res = CliRunner().invoke(app, ["compare", "scenario1", "--duration", "3", "--controllers",
                                   "bsc,smc,pidsmc", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out / "report.html"


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def loaded(browser, report):
    """The page, loaded once; the tests below run in order on it (zoom, then hover)."""
    page = browser.new_page(viewport={"width": 1300, "height": 900})
    errors: list[str] = []
    outside: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"failed request {r.url}"))

    def offline(route):
        if route.request.url.startswith("file://"):
            route.continue_()
        else:  # the page must need nothing from a network
            outside.append(route.request.url)
            route.abort()

    page.route("**/*", offline)
    page.goto(report.as_uri(), wait_until="load")
    page.wait_for_function(
        "[...document.querySelectorAll('div.series')].every(d => d.querySelector('.main-svg'))",
        timeout=30_000)
    yield page, errors, outside
    page.close()


def test_page_loads_offline_without_errors(loaded):
    page, errors, outside = loaded
    assert errors == [] and outside == []
    assert page.title() == "Comparison on scenario1"


def test_contents_links_resolve_to_headings(loaded):
    page, *_ = loaded
    links = page.eval_on_selector_all("nav#contents a", "as => as.map(a => a.hash.slice(1))")
    headings = page.eval_on_selector_all("main h2, main h3", "hs => hs.map(h => h.id)")
    assert links == headings and len(links) > 5
    for anchor in links:  # each resolves, and following it scrolls to its heading
        assert page.evaluate(f"document.getElementById({anchor!r}) !== null"), anchor
    target = "figures"
    assert target in links
    page.click(f"nav#contents a[href='#{target}']")
    page.wait_for_timeout(200)
    top = page.evaluate(f"document.getElementById({target!r}).getBoundingClientRect().top")
    assert abs(top) < 50 and page.evaluate("window.scrollY") > 1000


def test_every_image_decoded(loaded):
    page, *_ = loaded
    widths = page.eval_on_selector_all("img", "is => is.map(i => i.complete && i.naturalWidth)")
    assert len(widths) >= 6 and all(w > 0 for w in widths)
    pdfs = page.eval_on_selector_all("figcaption a", "as => as.map(a => a.getAttribute('href'))")
    assert any(h.endswith(".pdf") and h.startswith("figures/") for h in pdfs)


def test_every_interactive_graph_has_its_traces(loaded):
    page, *_ = loaded
    graphs = page.evaluate("""[...document.querySelectorAll('div.series')].map(d => {
        const spec = JSON.parse(document.getElementById(d.id + '-data').textContent);
        const want = spec.panels.reduce((n, p) => n + p.traces.length, 0);
        return [want, d.data.length, d.querySelectorAll('.main-svg .scatterlayer .trace').length,
                d.data.every(t => t.y.some(v => v !== null))];
    })""")
    assert len(graphs) == 2  # the states and the inputs
    for want, have, drawn, values in graphs:
        assert want == have == drawn and want > 0 and values


def test_zoom_changes_the_time_axis_and_the_linked_graphs_follow(loaded):
    page, *_ = loaded
    ranges = page.evaluate("""async () => {
        const [a, b] = document.querySelectorAll('div.series');
        await Plotly.relayout(a, {'xaxis.range': [1, 2]});
        await new Promise(r => setTimeout(r, 300));
        return [a._fullLayout.xaxis.range, a._fullLayout.xaxis2.range,
                b._fullLayout.xaxis.range];
    }""")
    for r in ranges:  # the graph, its other panels (matched axes), the scenario's other graph
        assert r == pytest.approx([1, 2])
    page.evaluate("Plotly.relayout(document.querySelector('div.series'), "
                  "{'xaxis.autorange': true})")
    page.wait_for_timeout(300)
    full = page.evaluate("document.querySelector('div.series')._fullLayout.xaxis.range")
    assert full[1] - full[0] > 2.5  # back to the whole 3 s run
    # a mouse drag across the first panel zooms to what it covered
    graph = page.locator("div.series").first
    graph.scroll_into_view_if_needed()
    box = graph.locator(".nsewdrag").first.bounding_box()
    page.mouse.move(box["x"] + 0.2 * box["width"], box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + box["height"] / 2, steps=8)
    page.mouse.up()
    page.wait_for_timeout(300)
    dragged = page.evaluate("document.querySelector('div.series')._fullLayout.xaxis.range")
    assert full[0] < dragged[0] < dragged[1] < full[1]
    assert dragged[1] - dragged[0] == pytest.approx(0.3 * (full[1] - full[0]), rel=0.15)


def test_hover_shows_values(loaded):
    page, errors, outside = loaded
    graph = page.locator("div.series").first
    graph.scroll_into_view_if_needed()
    box = graph.locator(".nsewdrag").first.bounding_box()
    page.mouse.move(box["x"] + 0.6 * box["width"], box["y"] + box["height"] / 2)
    page.wait_for_timeout(300)
    text = graph.locator(".hoverlayer").text_content() or ""
    assert "BsC" in text and any(ch.isdigit() for ch in text)
    assert errors == [] and outside == []  # nothing went wrong while zooming and hovering
