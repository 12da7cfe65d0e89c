"""Resumable jobs: finished chunks are written as they go into a fixed partial folder next to
the output, so a job killed by Ctrl-C, SIGTERM or kill -9 continues with --resume and gives
the same results as an uninterrupted one. The output folder appears, complete, only at the end.

A job is a context manager: it holds the output's lock (`io/folder.py: output_lock`) from its
start to its end, so a second process on the same output, a `--resume` of a running job
included, is refused at once. Nothing in a partial folder is executed or unpickled: `job.json`
is validated against the job's schema and every chunk against the caller's check before use.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from quadrobust import __version__
from quadrobust.errors import ConfigError, OutputExistsError, PublishError, QuadrobustError
from quadrobust.io.folder import check_target, finish_folder, output_lock, publish, sha256

JOB_FILE = "job.json"
MAX_CHUNK_BYTES = 256 * 1024 * 1024


class Interrupted(QuadrobustError):
    """A resumable job was stopped; its finished chunks are kept."""


def partial_folder(out_dir: Path) -> Path:
    out_dir = Path(out_dir)
    return out_dir.parent / f".{out_dir.name}.partial"


def _read_json(path: Path, what: str) -> Any:
    try:
        if path.stat().st_size > MAX_CHUNK_BYTES:
            raise ConfigError(str(path), f"{what} is larger than {MAX_CHUNK_BYTES} bytes")
        return json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, RecursionError) as exc:
        raise ConfigError(str(path), f"{what} is not valid JSON ({exc}); the partial job was "
                          "damaged or edited: start again with --overwrite") from None
    except OSError as exc:
        raise ConfigError(str(path), f"cannot read {what} ({exc.strerror})") from None


class ResumableJob:
    """One job's partial folder: job.json (what the job is), chunks/ (what is done).

    `spec` is the job's resolved inputs (a new job) or None (resume); `schema` validates the
    job.json of a resumed job; `inputs` are the command's input files (never inside the output).
    """

    def __init__(self, out_dir: Path, spec: dict[str, Any] | None, overwrite: bool = False,
                 resume: bool = False, kind: str = "", schema: type[BaseModel] | None = None,
                 inputs: Iterable[str | Path] = ()):
        self.out_dir = Path(out_dir)
        self.partial = partial_folder(self.out_dir)
        self.chunks = self.partial / "chunks"
        self._spec, self._resume, self._kind, self._schema = spec, resume, kind, schema
        self._inputs = list(inputs)
        self.overwrite = overwrite
        self._created = False
        self._lock: Any = None
        self.job: dict[str, Any] = {}
        if not resume:  # the start check, before the lock and before anything is written
            check_target(self.out_dir, overwrite, self._inputs)

    def __enter__(self) -> ResumableJob:
        self._lock = output_lock(self.out_dir)
        self._lock.__enter__()
        try:
            self._open() if self._resume else self._create()
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        try:
            # a job that failed before finishing anything (bad input found late, a write error)
            # leaves nothing behind, so the corrected command is not refused
            if (exc is not None and self._created and not isinstance(exc, KeyboardInterrupt)
                    and self.partial.is_dir() and self.finished_chunks() == 0):
                shutil.rmtree(self.partial, ignore_errors=True)
        finally:
            self._lock.__exit__(exc_type, exc, tb)

    def _open(self) -> None:
        if self.partial.is_symlink():
            raise ConfigError(str(self.partial), "is a symbolic link; a partial job is resumed "
                              "only where it was written (move the folder itself)")
        job_file = self.partial / JOB_FILE
        if not job_file.is_file():
            raise QuadrobustError(f"{self.out_dir}: nothing to resume (no interrupted job at "
                                  f"{self.partial})")
        job = _read_json(job_file, "the job file")
        if not isinstance(job, dict):
            raise ConfigError(str(job_file), "expected a JSON object")
        if self._kind and job.get("kind") != self._kind:
            raise QuadrobustError(f"{self.out_dir}: the interrupted job is a {job.get('kind')}, "
                                  f"not a {self._kind}")
        started = job.get("quadrobust_version", "unknown")
        if started != __version__:  # finished and new chunks would come from other code
            raise QuadrobustError(
                f"{self.out_dir}: the interrupted job was started with quadrobust {started}, "
                f"this is {__version__}; its finished chunks and the new ones would not be "
                f"one study (CHANGELOG.md). Finish it with quadrobust {started}, or start "
                "again with --overwrite")
        raw = job
        self._verify_inputs(job_file, raw)  # first: an edited job.json is named as such
        if self._schema is not None:
            from quadrobust.config import validate

            body = {k: v for k, v in job.items() if k not in ("kind", "quadrobust_version")}
            job = {**job, **validate(self._schema, body, str(job_file)).model_dump()}
        self.job = job
        self.overwrite = bool(job.get("overwrite", False))
        check_target(self.out_dir, self.overwrite)  # the output may have appeared meanwhile
        if not self.chunks.is_dir():
            raise ConfigError(str(self.partial), "the partial job has no chunks/ folder; it was "
                              "damaged: start again with --overwrite")

    def _create(self) -> None:
        check_target(self.out_dir, self.overwrite, self._inputs)  # again, under the lock
        if os.path.lexists(self.partial):
            if not self.overwrite:
                raise OutputExistsError(f"{self.out_dir}: an interrupted job is kept at "
                                        f"{self.partial}; continue it with --resume "
                                        f"{self.out_dir}, or pass --overwrite to start again")
            _check_partial_is_ours(self.partial)
            shutil.rmtree(self.partial)
        assert self._spec is not None
        self.chunks.mkdir(parents=True)
        self._created = True
        self.job = {**self._spec, "overwrite": self.overwrite, "quadrobust_version": __version__}
        _atomic_write(self.partial / JOB_FILE, json.dumps(self.job, indent=1))

    def record_inputs(self, names: list[str]) -> None:
        """Seal the inputs saved in the partial folder: their SHA-256 go into job.json, and a
        resume refuses a partial whose inputs were edited since (its chunks would belong to
        another study)."""
        self.job["inputs"] = {n: sha256(self.partial / n) for n in names}
        self.job["sealed"] = _seal(self.job)
        _atomic_write(self.partial / JOB_FILE, json.dumps(self.job, indent=1))

    def _verify_inputs(self, job_file: Path, raw: dict[str, Any]) -> None:
        inputs = raw.get("inputs")
        if not isinstance(inputs, dict) or not inputs:
            raise ConfigError(str(job_file), "the job records no inputs; the partial job was "
                              "damaged or edited: start again with --overwrite", key="inputs")
        if raw.get("sealed") != _seal(raw):
            raise ConfigError(str(job_file), "its contents are not those the job was started "
                              "with (the seal recorded in it does not match); the partial job "
                              "was edited: start again with --overwrite", key="sealed")
        saved = {p.name for p in self.partial.iterdir() if _INPUT.match(p.name)}
        if saved - set(inputs):
            raise ConfigError(str(job_file), f"the saved inputs {sorted(saved - set(inputs))} "
                              "are not sealed in it; the partial job was edited: start again "
                              "with --overwrite", key="inputs")
        for name, digest in inputs.items():
            path = self.partial / str(name)
            if (not isinstance(name, str) or "/" in name or name.startswith(".")
                    or not path.is_file() or path.is_symlink() or sha256(path) != digest):
                raise ConfigError(str(path), "this input of the interrupted job is missing or "
                                  "was changed after the job started; its finished chunks "
                                  "would not belong to the same study: start again with "
                                  "--overwrite")

    def done(self, name: str) -> bool:
        path = self.chunks / f"{name}.json"
        if os.path.lexists(path) and (path.is_symlink() or not path.is_file()):
            raise ConfigError(str(path), "a finished chunk must be a plain file; the partial "
                              "job was damaged or edited: start again with --overwrite")
        return path.is_file()

    def save(self, name: str, data: Any) -> None:
        _atomic_write(self.chunks / f"{name}.json", json.dumps(data))

    def load(self, name: str, check: Callable[[Any], None] | None = None) -> Any:
        """A finished chunk, validated by `check` (which raises ValueError saying what is
        wrong) before anything uses it."""
        path = self.chunks / f"{name}.json"
        data = _read_json(path, "a finished chunk")
        if check is not None:
            try:
                check(data)
            except (ValueError, TypeError, KeyError) as exc:
                raise ConfigError(str(path), f"malformed chunk: {exc}; the partial job was "
                                  "damaged or edited: start again with --overwrite") from None
        return data

    def finished_chunks(self) -> int:
        return len(list(self.chunks.glob("*.json"))) if self.chunks.is_dir() else 0

    def result_folder(self) -> Path:
        """Where the final outputs are written (inside the partial folder, then moved)."""
        final = self.partial / "result"
        if final.exists():
            shutil.rmtree(final)
        final.mkdir()
        return final

    def finish(self) -> None:
        final = self.partial / "result"
        finish_folder(final)
        try:
            publish(final, self.out_dir, self.overwrite)
        except PublishError:
            shutil.rmtree(self.partial, ignore_errors=True)  # the result was kept aside
            raise
        shutil.rmtree(self.partial, ignore_errors=True)


_PARTIAL_ENTRY = re.compile(r"^(job\.json|chunks|result|(case\d+_)?(scenario|vehicle)\.toml"
                            r"|\.job\.json\.tmp-\d+)$")
_INPUT = re.compile(r"^(case\d+_)?(scenario|vehicle)\.toml$")


def _seal(job: dict[str, Any]) -> str:
    """SHA-256 of the job's record (all but the seal), to notice a job.json edited after the
    start. Not a signature: whoever edits the file can compute it again; it catches edits by
    hand and by other tools, and every value is still validated."""
    import hashlib

    body = {k: v for k, v in job.items() if k != "sealed"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


_CHUNK_ENTRY = re.compile(r"^(\.?[A-Za-z0-9_-]+\.json(\.tmp-\d+)?)$")


def _check_partial_is_ours(partial: Path) -> None:
    """`--overwrite` removes a partial job folder only if it is one: job.json, chunks/ with
    chunk files, the saved inputs, result/. Anything else there is someone's, and stays."""
    if partial.is_symlink() or not partial.is_dir() or not (partial / JOB_FILE).is_file():
        raise OutputExistsError(f"{partial}: not replaced: it is not a partial job quadrobust "
                                "wrote (no job.json); move it, or choose another --out")
    strange = [p.name for p in partial.iterdir() if not _PARTIAL_ENTRY.match(p.name)
               or (p.is_symlink())]
    chunks = partial / "chunks"
    if chunks.is_dir() and not chunks.is_symlink():
        strange += [f"chunks/{p.name}" for p in chunks.iterdir()
                    if not _CHUNK_ENTRY.match(p.name) or not p.is_file() or p.is_symlink()]
    if strange:
        raise OutputExistsError(f"{partial}: not replaced: it holds files quadrobust did not "
                                f"write ({', '.join(sorted(strange)[:5])}); move them away first")


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
