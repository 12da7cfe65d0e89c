"""Resumable jobs: finished chunks are written as they go into a fixed partial folder next to
the output, so a job killed by Ctrl-C, SIGTERM or kill -9 continues with --resume and gives
the same results as an uninterrupted one. The output folder appears, complete, only at the end.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from quadrobust import __version__
from quadrobust.errors import OutputExistsError, QuadrobustError
from quadrobust.io.folder import COMPLETE_MARKER, check_target

JOB_FILE = "job.json"


class Interrupted(QuadrobustError):
    """A resumable job was stopped; its finished chunks are kept."""


def partial_folder(out_dir: Path) -> Path:
    out_dir = Path(out_dir)
    return out_dir.parent / f".{out_dir.name}.partial"


class ResumableJob:
    """One job's partial folder: job.json (what the job is), chunks/ (what is done)."""

    def __init__(self, out_dir: Path, job: dict[str, Any] | None, overwrite: bool = False,
                 resume: bool = False, kind: str = ""):
        self.out_dir = Path(out_dir)
        self.partial = partial_folder(self.out_dir)
        self.chunks = self.partial / "chunks"
        if resume:
            if not (self.partial / JOB_FILE).is_file():
                raise QuadrobustError(f"{self.out_dir}: nothing to resume (no interrupted job at "
                                      f"{self.partial})")
            self.job = json.loads((self.partial / JOB_FILE).read_text(encoding="utf-8"))
            if kind and self.job.get("kind") != kind:
                raise QuadrobustError(f"{self.out_dir}: the interrupted job is a "
                                      f"{self.job.get('kind')}, not a {kind}")
            started = self.job.get("quadrobust_version", "unknown")
            if started != __version__:  # finished and new chunks would come from other code
                raise QuadrobustError(
                    f"{self.out_dir}: the interrupted job was started with quadrobust {started}, "
                    f"this is {__version__}; its finished chunks and the new ones would not be "
                    f"one study (CHANGELOG.md). Finish it with quadrobust {started}, or start "
                    "again with --overwrite")
            return
        check_target(self.out_dir, overwrite)
        if self.partial.exists():
            if not overwrite:
                raise OutputExistsError(f"{self.out_dir}: an interrupted job is kept at "
                                        f"{self.partial}; continue it with --resume "
                                        f"{self.out_dir}, or pass --overwrite to start again")
            shutil.rmtree(self.partial)
        self.chunks.mkdir(parents=True)
        assert job is not None
        self.job = {**job, "quadrobust_version": __version__}
        _atomic_write(self.partial / JOB_FILE, json.dumps(self.job, indent=1))

    def done(self, name: str) -> bool:
        return (self.chunks / f"{name}.json").is_file()

    def save(self, name: str, data: Any) -> None:
        _atomic_write(self.chunks / f"{name}.json", json.dumps(data))

    def load(self, name: str) -> Any:
        return json.loads((self.chunks / f"{name}.json").read_text(encoding="utf-8"))

    def finished_chunks(self) -> int:
        return len(list(self.chunks.glob("*.json")))

    def result_folder(self) -> Path:
        """Where the final outputs are written (inside the partial folder, then moved)."""
        final = self.partial / "result"
        if final.exists():
            shutil.rmtree(final)
        final.mkdir()
        return final

    def finish(self, overwrite: bool) -> None:
        final = self.partial / "result"
        (final / COMPLETE_MARKER).write_text("complete\n", encoding="utf-8")
        if self.out_dir.exists():
            if not overwrite:
                raise OutputExistsError(f"{self.out_dir}: output folder exists; pass --overwrite")
            old = self.out_dir.with_name(f".{self.out_dir.name}.old-{os.getpid()}")
            self.out_dir.rename(old)
            final.rename(self.out_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            final.rename(self.out_dir)
        shutil.rmtree(self.partial, ignore_errors=True)


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
