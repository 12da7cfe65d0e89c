"""Which files a folder holds: MANIFEST.json (sizes and SHA-256 of what quadrobust wrote),
files no re-run knows (never taken as identical), and what is not a numeric artefact."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path, PurePosixPath

from quadrobust.experiments.rerun.compare import why
from quadrobust.experiments.rerun.report import Report
from quadrobust.io.folder import files_under, sha256

MANIFEST = "MANIFEST.json"
BOOKKEEPING = {"COMPLETE", MANIFEST}
# files that hold no numbers to compare: figures and the rendered reports
NOT_NUMERIC = {".png", ".pdf", ".svg", ".eps", ".ps", ".jpg", ".jpeg", ".gif", ".mp4", ".html",
               ".htm", ".md", ".css", ".js"}
SYSTEM_FILES = {".DS_Store", "Thumbs.db", "desktop.ini"}  # left by file browsers

# a role per file: "compared" (its numbers are checked), "input" (configuration the re-run
# reads), None (unknown to this kind of folder)
Roles = Callable[[str], str | None]


def is_bookkeeping(rel: str) -> bool:
    return PurePosixPath(rel).name in BOOKKEEPING


def check_unknown(folder: Path, report: Report, roles: Roles) -> list[str]:
    """Report files the folder kind does not know; return the non-numeric ones (figures,
    reports), which are not compared."""
    skipped = []
    for rel in files_under(folder):
        if is_bookkeeping(rel) or roles(rel) is not None:
            continue
        if (PurePosixPath(rel).suffix.lower() in NOT_NUMERIC
                or PurePosixPath(rel).name in SYSTEM_FILES):
            skipped.append(rel)
        else:
            report.unchecked(rel, "unknown file: quadrobust does not write it here, so its "
                             "contents are not compared")
    return skipped


def describe_skipped(skipped: list[str]) -> str:
    if not skipped:
        return ""
    groups: dict[str, int] = {}
    for rel in skipped:
        top = rel.split("/")[0] + "/" if "/" in rel else rel
        groups[top] = groups.get(top, 0) + 1
    shown = ", ".join(f"{g} ({n} files)" if g.endswith("/") else g for g, n in groups.items())
    return f"{shown}: figures, rendered reports and file-browser files are not numeric artefacts"


def check_manifest(folder: Path, report: Report, roles: Roles, prefix: str = "") -> set[str]:
    """Check the folder's MANIFEST.json, if it has one: every listed file present with its
    size and SHA-256. A missing file is 'not fully checked'; a changed one is reported (its
    numbers are compared on their own); a file with numbers it does not list is reported.
    Returns the relative paths of the listed files that changed."""
    path = folder / MANIFEST
    what = prefix + MANIFEST
    if not os.path.lexists(path):
        report.unchecked(what, "missing: without it, a file removed or edited since the folder "
                         "was written cannot be told (folders of quadrobust 0.2 have none)")
        return set()
    try:
        from quadrobust.experiments.rerun.compare import read_json

        files = read_json(path)["files"]
        if not isinstance(files, dict):
            raise TypeError("'files' is not a table")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        report.unchecked(what, f"unreadable ({why(exc)}); the files it lists "
                         "are not checked against it")
        return set()
    changed: set[str] = set()
    missing = 0
    gone_folders: dict[str, int] = {}
    for rel, entry in files.items():
        parts = PurePosixPath(rel).parts
        if (not isinstance(rel, str) or not parts or rel.startswith("/") or ".." in parts
                or not isinstance(entry, dict) or not isinstance(entry.get("bytes"), int)
                or not isinstance(entry.get("sha256"), str)):
            report.unchecked(what, f"malformed entry {rel!r}")
            continue
        file = folder / rel
        if not file.is_file():
            missing += 1
            gone = _gone_folder(folder, rel)
            if gone is None:
                report.unchecked(prefix + rel, f"missing: {MANIFEST} lists it")
            else:
                gone_folders[gone] = gone_folders.get(gone, 0) + 1
            continue
        size = file.stat().st_size
        if size != entry["bytes"] or sha256(file) != entry["sha256"]:
            changed.add(rel)
            how = (f"{size} bytes, {entry['bytes']} written" if size != entry["bytes"]
                   else "same size, other SHA-256")
            role = roles(rel)
            tail = {"compared": "its numbers are compared on their own",
                    "input": "the re-run used it as it is now"}.get(role or "", "not compared")
            report.differs(prefix + rel, f"changed since it was written ({MANIFEST}: {how}); "
                           f"{tail}")
    for gone, count in gone_folders.items():
        report.unchecked(prefix + gone + "/", f"missing: {MANIFEST} lists {count} file(s) in it")
    listed = set(files)
    for rel in files_under(folder):
        if rel in listed or is_bookkeeping(rel):
            continue
        if roles(rel) is not None:
            report.unchecked(prefix + rel, f"not listed in {MANIFEST} (quadrobust did not "
                             "write it there, or wrote it later)")
    n = len(files)
    if changed:
        report.differs(what, f"{n} files listed: {len(changed)} changed, {missing} missing")
    elif missing:
        report.unchecked(what, f"{n} files listed: {missing} missing")
    else:
        report.same(what, f"{n} listed files present, with the sizes and SHA-256 it records")
    return changed


def _gone_folder(folder: Path, rel: str) -> str | None:
    """The outermost folder of `rel` that does not exist (None: its folder exists)."""
    parts = PurePosixPath(rel).parts[:-1]
    for k in range(1, len(parts) + 1):
        if not (folder.joinpath(*parts[:k])).is_dir():
            return "/".join(parts[:k])
    return None
