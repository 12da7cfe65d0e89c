"""The documentation stands on its own (docs/model.md, docs/equations.md).

Every relative link of README.md and docs/*.md resolves to a file of the repository (and its
#anchor to a heading or an explicit anchor of the target page); no doc or source file names a
path outside the repository; every erratum E1..E41 and every section "spec §N" cited in src/ or
the docs has its entry in docs/model.md. Each checker is also run on a small synthetic tree, to
show that it finds what it is meant to find.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL = Path("docs/model.md")
N_ERRATA = 41
# paths of the project's working area that the repository does not hold (written split, so that
# this file does not name them itself)
OUTSIDE = tuple("".join(p) for p in (("../", "shared"), ("shared/", "spec"), ("shared/", "seed"),
                                     ("spec/", "model.md"), ("seed/", "chapter.txt"),
                                     ("/work", "/shared")))
SOURCE_SUFFIXES = {".py", ".toml", ".md", ".txt", ".html", ".css", ".js", ".json", ".cfg"}

_FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.S | re.M)
_CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$", re.M)
_EXPLICIT_ID = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.I)
_TAG = re.compile(r"<[^>]+>")
_NOQA = re.compile(r"#\s*noqa:[^\n]*")
_ERRATUM_RANGE = re.compile(r"\bE(\d{1,3})\s*(?:-|–|\.\.)\s*E?(\d{1,3})\b")
_ERRATUM = re.compile(r"\bE(\d{1,3})\b")
_SECTION = re.compile(r"§\s?(\d+(?:\.\d+)*)")


def doc_files(root: Path) -> list[Path]:
    """README.md and docs/*.md of the tree at root."""
    files = [root / "README.md"] if (root / "README.md").is_file() else []
    return files + sorted((root / "docs").glob("*.md"))


def source_files(root: Path) -> list[Path]:
    """The text files of src/ (no caches)."""
    return sorted(p for p in (root / "src").rglob("*")
                  if p.is_file() and p.suffix in SOURCE_SUFFIXES and "__pycache__" not in p.parts)


def _prose(text: str) -> str:
    """Markdown without fenced code blocks and code spans (where links are not links)."""
    return _CODE_SPAN.sub("", _FENCE.sub("", text))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: its text, lower case, punctuation dropped, spaces -> '-'."""
    text = _TAG.sub("", heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """The anchors of a markdown page: explicit <a id="..."> and its headings' slugs (repeated
    headings get -1, -2, ... as on GitHub)."""
    text = _FENCE.sub("", path.read_text(encoding="utf-8"))
    out = set(_EXPLICIT_ID.findall(text))
    seen: dict[str, int] = {}
    for _, title in _HEADING.findall(text):
        s = slug(title)
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def broken_links(root: Path) -> list[str]:
    """'file: target (why)' for every relative link of the docs that does not resolve inside
    root, or whose #anchor names no heading of a markdown target."""
    root = root.resolve()
    problems = []
    for doc in doc_files(root):
        for target in _LINK.findall(_prose(doc.read_text(encoding="utf-8"))):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:
                continue
            path_part, _, anchor = target.partition("#")
            dest = (doc.parent / path_part).resolve() if path_part else doc
            where = f"{doc.relative_to(root)}: {target}"
            if not dest.is_relative_to(root):
                problems.append(f"{where} (outside the repository)")
            elif not dest.exists():
                problems.append(f"{where} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                problems.append(f"{where} (no heading or anchor '{anchor}' in "
                                f"{dest.relative_to(root)})")
    return problems


def outside_paths(root: Path) -> list[str]:
    """'file:line: text' for every doc or source line that names a path outside the repository."""
    root = root.resolve()
    problems = []
    files = doc_files(root) + source_files(root)
    files += [p for p in (root / "CHANGELOG.md", root / "pyproject.toml") if p.is_file()]
    for path in files:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for bad in OUTSIDE:
                if bad in line:
                    problems.append(f"{path.relative_to(root)}:{n}: names '{bad}'")
    return problems


def cited_errata(text: str) -> set[int]:
    """The erratum numbers a text cites: E7, and every number of a range E7-E9 (lint codes of
    '# noqa:' comments are not errata)."""
    text = _NOQA.sub("", text)
    out = {int(n) for n in _ERRATUM.findall(text)}
    for a, b in _ERRATUM_RANGE.findall(text):
        out.update(range(int(a), int(b) + 1))
    return out


def erratum_entries(root: Path) -> dict[int, int]:
    """Erratum number -> how many entries docs/model.md gives it (an <a id="eN"> at a bold EN)."""
    text = (root / MODEL).read_text(encoding="utf-8")
    counts: dict[int, int] = {}
    for n, m in re.findall(r"<a id=\"e(\d+)\"></a>\*\*E(\d+)\*\*", text):
        if n == m:
            counts[int(n)] = counts.get(int(n), 0) + 1
    return counts


def section_headings(root: Path) -> dict[str, str]:
    """Section number (e.g. '3.5') -> its anchor, for the headings '§N ...' of docs/model.md that
    carry their explicit anchor sN (dots as '-')."""
    text = (root / MODEL).read_text(encoding="utf-8")
    out = {}
    for _, title in _HEADING.findall(text):
        m = re.match(r"<a id=\"(s[\d-]+)\"></a>§(\d+(?:\.\d+)*)\s", title)
        if m and m.group(1) == "s" + m.group(2).replace(".", "-"):
            out[m.group(2)] = m.group(1)
    return out


def missing_entries(root: Path) -> list[str]:
    """Errata and sections cited in src/ or the docs that docs/model.md does not have."""
    root = root.resolve()
    entries = erratum_entries(root)
    sections = section_headings(root)
    problems = [f"{MODEL}: E{n} has {entries.get(n, 0)} entries (expected 1)"
                for n in range(1, N_ERRATA + 1) if entries.get(n, 0) != 1]
    problems += [f"{MODEL}: entry E{n} beyond E{N_ERRATA}" for n in entries if n > N_ERRATA]
    for path in source_files(root) + doc_files(root):
        text = path.read_text(encoding="utf-8")
        name = path.relative_to(root)
        for n in sorted(cited_errata(text)):
            if n not in entries:
                problems.append(f"{name}: cites E{n}, which {MODEL} does not list")
        for sec in sorted(set(_SECTION.findall(text))):
            if sec not in sections:
                problems.append(f"{name}: cites §{sec}, which {MODEL} has no heading for")
    return problems


# --- the repository as it is ---------------------------------------------------------------


def test_every_relative_link_resolves_inside_the_repository():
    assert broken_links(ROOT) == []


def test_no_doc_or_source_names_a_path_outside_the_repository():
    assert outside_paths(ROOT) == []


def test_every_cited_erratum_and_section_has_its_entry_in_model_md():
    assert missing_entries(ROOT) == []


def test_model_md_lists_all_errata_and_the_numbered_sections():
    entries = erratum_entries(ROOT)
    assert sorted(entries) == list(range(1, N_ERRATA + 1))
    sections = section_headings(ROOT)
    expected = {"0", "1", "1.1", "1.2", "1.3", "1.4", "2", "3", "3.1", "3.2", "3.3", "3.4",
                "3.5", "3.6", "4", "5", "6", "7", "8", *(f"8.{i}" for i in range(1, 10))}
    assert set(sections) == expected
    # and the code does cite them: a check that finds nothing would prove nothing
    cited = set()
    for path in source_files(ROOT):
        cited |= set(_SECTION.findall(path.read_text(encoding="utf-8")))
    assert {"1.2", "1.3", "3.5", "7"} <= cited


def test_equations_md_says_where_spec_sections_are():
    text = (ROOT / "docs/equations.md").read_text(encoding="utf-8")
    assert "](model.md)" in text and "spec §N" in text


# --- the checkers find what they should ----------------------------------------------------


def _tree(tmp_path: Path, readme: str, docs: dict[str, str], src: str = "") -> Path:
    (tmp_path / "docs").mkdir()
    (tmp_path / "src" / "pkg").mkdir(parents=True)
    (tmp_path / "README.md").write_text(readme, encoding="utf-8")
    for name, text in docs.items():
        (tmp_path / "docs" / name).write_text(text, encoding="utf-8")
    (tmp_path / "src" / "pkg" / "mod.py").write_text(src, encoding="utf-8")
    return tmp_path


def _model(errata: range = range(1, N_ERRATA + 1), sections: tuple[str, ...] = ("1", "1.2")) -> str:
    heads = "".join(f"## <a id=\"s{s.replace('.', '-')}\"></a>§{s} Title {s}\n\n" for s in sections)
    items = "".join(f"- <a id=\"e{n}\"></a>**E{n}** (Eq. 1). *Printed:* a. *Used:* b.\n"
                    for n in errata)
    return heads + "## Errata\n\n" + items


def test_broken_links_are_found(tmp_path):
    root = _tree(tmp_path, "[ok](docs/a.md) [gone](docs/missing.md) [web](https://x.org/y.md)\n"
                           "`[code](not/a/link.md)`\n",
                 {"a.md": "# A page\n\n[up](../README.md) [out](../../elsewhere.md) "
                          "[ok](model.md#s1-2) [bad anchor](model.md#s9) [slug](#a-page) "
                          "[no slug](#nowhere)\n",
                  "model.md": _model()})
    assert broken_links(root) == [
        "README.md: docs/missing.md (no such file)",
        "docs/a.md: ../../elsewhere.md (outside the repository)",
        "docs/a.md: model.md#s9 (no heading or anchor 's9' in docs/model.md)",
        "docs/a.md: #nowhere (no heading or anchor 'nowhere' in docs/a.md)",
    ]


@pytest.mark.parametrize("bad", OUTSIDE)
def test_outside_paths_are_found(tmp_path, bad):
    root = _tree(tmp_path, "# r\n", {"model.md": _model()}, src=f"x = 1\n# see {bad}/x\n")
    assert outside_paths(root) == [f"src/pkg/mod.py:2: names '{bad}'"]


def test_missing_errata_and_sections_are_found(tmp_path):
    root = _tree(tmp_path, "E1-E3 and spec §1.2\n",
                 {"model.md": _model(errata=range(1, N_ERRATA), sections=("1", "1.2")),
                  "b.md": "E41 (spec §3.5)\n"},
                 src="x = 1  # spec §1, E2; E44\nimport y  # noqa: E402\n")
    assert missing_entries(root) == [
        f"{MODEL}: E41 has 0 entries (expected 1)",
        "src/pkg/mod.py: cites E44, which docs/model.md does not list",
        "docs/b.md: cites E41, which docs/model.md does not list",
        "docs/b.md: cites §3.5, which docs/model.md has no heading for",
    ]


def test_errata_ranges_count_every_number():
    assert cited_errata("E7-E9, E34–E36, E1..E3 and E25; # noqa: E402") == \
        {1, 2, 3, 7, 8, 9, 25, 34, 35, 36}


def test_ci_runs_the_readme_commands_exactly():
    """The README's first two commands, and .ci/run installs the test extra and runs the second
    command's test command as written (the README says that CI runs exactly it)."""
    fence = _FENCE.search((ROOT / "README.md").read_text(encoding="utf-8")).group(0)
    lines = [line for line in fence.splitlines()[1:-1] if line.strip()]
    assert lines[0] == "pip install . && quadrobust reproduce"
    install, test = lines[1].split(" && ")
    assert install == 'pip install ".[test]"'
    ci = [line for line in (ROOT / ".ci/run").read_text(encoding="utf-8").splitlines()
          if line and not line.startswith("#")]
    assert ci[-1] == test and 'pip install --quiet ".[test]"' in ci
