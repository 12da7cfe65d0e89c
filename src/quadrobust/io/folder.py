"""Results folders: checked before anything runs, written aside, published without replacing.

The rules (docs/reliability.md, promises 5 and 11-13):

- `check_target` runs before any work. It refuses a symbolic link, the current directory or one
  of its ancestors, a folder that holds an input of the command, a place that cannot be written,
  and an existing folder unless `--overwrite` was given *and* the folder is one quadrobust
  completed: its `COMPLETE` marker and its `MANIFEST.json` list exactly the files in it, with
  their sizes and SHA-256. Anything else is left untouched.
- One writer per output: a job holds `output_lock(folder)` (a `filelock` lock on the sibling
  file `.NAME.lock`) from its start check to its publication; a second process is refused at
  once.
- Everything is written into a hidden temporary sibling; the manifest, then the marker, are
  written last, and the folder is renamed into place with `rename_noreplace`, which fails when
  the target exists. A folder that appeared while the job ran is never replaced: the result is
  moved to a visible sibling and the error says where it is.
- `--overwrite` moves the old folder aside, publishes the new one, then deletes only the files
  its manifest lists; anything else is kept and reported.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import shutil
import stat
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from quadrobust.errors import OutputExistsError, PublishError, QuadrobustError

COMPLETE_MARKER = "COMPLETE"
MANIFEST = "MANIFEST.json"
_BOOKKEEPING = {COMPLETE_MARKER, MANIFEST}
MAX_OUT_NAME = 200  # bytes: names beside it add up to 40 (".NAME.partial-XXXXXXXX", ".kept-...")


# --- the start check ----------------------------------------------------------------------


def _contains(outer: Path, inner: Path) -> bool:
    return outer == inner or outer in inner.parents


def check_target(folder: Path, overwrite: bool, inputs: Iterable[str | Path] = ()) -> None:
    """Refuse (OutputExistsError) any output the command must not write or replace."""
    folder = Path(folder)
    if folder.is_symlink():
        target = os.readlink(folder)
        state = "" if folder.exists() else ", which does not exist"
        raise OutputExistsError(f"{folder}: is a symbolic link (to {target}{state}); give a "
                                "real folder as the output")
    if len(os.fsencode(folder.name)) > MAX_OUT_NAME:
        raise OutputExistsError(f"{folder}: the folder name is {len(os.fsencode(folder.name))} "
                                f"bytes long; at most {MAX_OUT_NAME} leaves room for the "
                                "temporary and lock names beside it")
    where = folder.resolve()
    cwd = Path.cwd().resolve()
    if _contains(where, cwd):
        raise OutputExistsError(f"{folder}: is the current directory or one of its ancestors "
                                f"({where}); quadrobust never writes or replaces it, give a new "
                                "folder as the output")
    for item in inputs:
        path = Path(item).resolve()
        if _contains(where, path):
            raise OutputExistsError(f"{folder}: holds an input of this command ({item}); give "
                                    "an output folder that holds none of the inputs")
    if folder.exists():
        if not folder.is_dir():
            raise OutputExistsError(f"{folder}: exists and is not a folder")
        if not overwrite:
            raise OutputExistsError(f"{folder}: output folder exists; pass --overwrite to "
                                    "replace it")
        check_replaceable(folder)
    check_writable(folder)


def check_writable(folder: Path) -> None:
    """The nearest existing ancestor of `folder` must be a folder this process can create in
    (probed with an empty temporary folder, removed at once: root ignores permission bits)."""
    parent = Path(folder).absolute().parent
    while not parent.exists():
        if parent.is_symlink():
            raise OutputExistsError(f"{folder}: {parent} is a dangling symbolic link")
        parent = parent.parent
    if not parent.is_dir():
        raise OutputExistsError(f"{folder}: cannot be created, {parent} is not a folder")
    try:
        probe = tempfile.mkdtemp(prefix=".quadrobust-probe-", dir=parent)
        os.rmdir(probe)
    except OSError as exc:
        raise OutputExistsError(f"{folder}: cannot write in {parent} ({exc.strerror})") from None


def check_replaceable(folder: Path) -> None:
    """Refuse to replace a folder that quadrobust did not complete, or that changed since."""
    folder = Path(folder)
    listed = read_manifest(folder)
    if not (folder / COMPLETE_MARKER).is_file() or listed is None:
        raise OutputExistsError(
            f"{folder}: not replaced: it is not a results folder quadrobust completed (no "
            f"{COMPLETE_MARKER} marker or no {MANIFEST}); --overwrite only replaces those. "
            "Move or delete it yourself, or choose another --out")
    extra = sorted(p for p in files_under(folder) if p not in listed and p not in _BOOKKEEPING)
    needed = {parent.as_posix() for rel in listed for parent in Path(rel).parents}
    extra += sorted(d + "/" for d in _folders_under(folder) if d not in needed)
    if extra:
        shown = ", ".join(extra[:5]) + (f" and {len(extra) - 5} more" if len(extra) > 5 else "")
        raise OutputExistsError(f"{folder}: not replaced: it holds files quadrobust did not "
                                f"write ({shown}); move them away first")
    for rel, entry in listed.items():
        path = folder / rel
        if not path.is_file() or path.is_symlink():
            raise OutputExistsError(f"{folder}: not replaced: {rel}, which quadrobust wrote, "
                                    "is missing or no longer a plain file")
        if path.stat().st_size != entry["bytes"] or sha256(path) != entry["sha256"]:
            raise OutputExistsError(f"{folder}: not replaced: {rel} was changed after quadrobust "
                                    "wrote it; move it away first")


# --- the manifest -------------------------------------------------------------------------


def files_under(folder: Path) -> list[str]:
    """Every entry under `folder` that is not a folder, as a relative POSIX path."""
    out = []
    for root, dirs, files in os.walk(folder):
        base = Path(root)
        for name in files + [d for d in dirs if (base / d).is_symlink()]:
            out.append((base / name).relative_to(folder).as_posix())
    return sorted(out)


def _folders_under(folder: Path) -> list[str]:
    out = []
    for root, dirs, _files in os.walk(folder):
        out += [(Path(root) / d).relative_to(folder).as_posix() for d in dirs
                if not (Path(root) / d).is_symlink()]
    return out


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_manifest(folder: Path) -> None:
    from quadrobust import __version__

    files = {rel: {"bytes": (folder / rel).stat().st_size, "sha256": sha256(folder / rel)}
             for rel in files_under(folder) if rel not in _BOOKKEEPING}
    write_json(folder / MANIFEST, {"written_by": f"quadrobust {__version__}", "files": files})


def read_manifest(folder: Path) -> dict[str, dict[str, Any]] | None:
    """The files a folder's manifest lists, or None if it has no valid manifest."""
    path = Path(folder) / MANIFEST
    try:
        files = json.loads(path.read_text(encoding="utf-8"))["files"]
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None
    if not isinstance(files, dict):
        return None
    for rel, entry in files.items():
        if (not isinstance(entry, dict) or not isinstance(entry.get("bytes"), int)
                or not isinstance(entry.get("sha256"), str) or rel.startswith("/")
                or ".." in Path(rel).parts):
            return None
    return files


# --- one writer per output ----------------------------------------------------------------


def lock_file(folder: Path) -> Path:
    folder = Path(folder)
    return folder.parent / f".{folder.name}.lock"


@contextlib.contextmanager
def output_lock(folder: Path) -> Iterator[None]:
    """Hold the output's lock or fail at once: another quadrobust job is writing there."""
    from filelock import FileLock, Timeout

    path = lock_file(folder)
    _check_lock_file(path)
    made = [p for p in [path.parent, *path.parent.parents] if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(path), timeout=0)
    try:
        try:
            lock.acquire()
        except Timeout:
            raise OutputBusyError(f"{folder}: a quadrobust job is running on this output now "
                                  f"(it holds {path}); wait for it to finish, or choose another "
                                  "--out. Nothing was changed") from None
        try:
            yield
        finally:
            # unlink while holding (a process waiting on the old file sees it unlinked and
            # retries), and only an empty regular file: the lock files quadrobust makes
            with contextlib.suppress(OSError):
                st = path.lstat()
                if stat.S_ISREG(st.st_mode) and st.st_size == 0:
                    path.unlink()
            lock.release()
    finally:
        for parent in made:  # folders made for the output and left empty go again
            with contextlib.suppress(OSError):
                parent.rmdir()


def _check_lock_file(path: Path) -> None:
    """A lock file quadrobust made is an empty regular file (one left by a killed job is reused);
    anything else at that name is the user's and is neither used nor removed."""
    if os.path.lexists(path):
        st = path.lstat()
        if not stat.S_ISREG(st.st_mode) or st.st_size != 0:
            raise OutputExistsError(f"{path}: is in the way of the output's lock file (it is not "
                                    "an empty file quadrobust made); move it, or choose another "
                                    "--out")


class OutputBusyError(OutputExistsError):
    """Another process holds the output's lock."""


# --- publishing ---------------------------------------------------------------------------

_RENAME_NOREPLACE = 1
_AT_FDCWD = -100


def rename_noreplace(src: Path, dst: Path) -> None:
    """Rename `src` to `dst`, failing with FileExistsError when `dst` exists (even an empty
    folder, which a plain rename would replace). Linux renameat2(RENAME_NOREPLACE); where the
    call or the file system lacks it, a check then rename (the output lock covers quadrobust's
    own writers in that window)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        fn = None
    if fn is not None:
        res = fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), _RENAME_NOREPLACE)
        if res == 0:
            return
        err = ctypes.get_errno()
        if err not in (errno.ENOSYS, errno.EINVAL):
            raise OSError(err, os.strerror(err), str(dst))
    if os.path.lexists(dst):
        raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(dst))
    os.rename(src, dst)


PUBLISHED: list[Path] = []  # outputs this process published (the CLI's messages read it)


def publish(tmp: Path, folder: Path, overwrite: bool) -> None:
    """Move a complete `tmp` to `folder`; replace only a folder `check_replaceable` accepts."""
    old = None
    if overwrite and os.path.lexists(folder):
        try:
            check_replaceable(folder)  # again: it may have changed while the job ran
        except OutputExistsError as exc:
            kept = _keep_aside(tmp, folder)
            raise PublishError(f"{exc}; it changed while this job was running, so this job's "
                               f"complete result was kept at {kept}") from None
        old = folder.with_name(f".{folder.name}.old-{os.getpid()}")
        rename_noreplace(folder, old)
    try:
        rename_noreplace(tmp, folder)
    except FileExistsError:
        note = ""
        if old is not None:  # put the old folder back where it was, if nothing took its place
            try:
                rename_noreplace(old, folder)
            except OSError:
                note = f"; the folder it was to replace was moved, unchanged, to {old}"
        kept = _keep_aside(tmp, folder)
        raise PublishError(f"{folder}: appeared while this job was running and was left "
                           f"untouched; this job's complete result was kept at {kept}{note}"
                           ) from None
    PUBLISHED.append(Path(folder).absolute())
    if old is not None:
        remove_written(old)


def _keep_aside(tmp: Path, folder: Path) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(1000):
        kept = folder.with_name(f"{folder.name}.kept-{stamp}" + (f"-{k}" if k else ""))
        try:
            rename_noreplace(tmp, kept)
            return kept
        except FileExistsError:
            continue
    return tmp


def remove_written(old: Path) -> None:
    """Delete the files an old results folder's manifest lists (and its bookkeeping), then its
    empty folders; anything else stays, and the folder with it."""
    listed = read_manifest(old) or {}
    for rel in [*listed, *_BOOKKEEPING]:
        with contextlib.suppress(OSError):
            (old / rel).unlink()
    for root, _dirs, _files in sorted(os.walk(old), key=lambda w: -len(w[0])):
        with contextlib.suppress(OSError):
            os.rmdir(root)


@contextlib.contextmanager
def atomic_folder(folder: Path, overwrite: bool = False,
                  inputs: Iterable[str | Path] = (), locked: bool = False) -> Iterator[Path]:
    """Yield a temporary folder; on success write its manifest and marker and publish it at
    `folder`. The output's lock is held throughout (`locked=True`: the caller already holds
    it); on any failure the temporary folder goes."""
    folder = Path(folder)
    inputs = list(inputs)
    check_target(folder, overwrite, inputs)
    with contextlib.nullcontext() if locked else output_lock(folder):
        check_target(folder, overwrite, inputs)  # again, under the lock
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = None
        try:
            # a plain mkdir (mode 0o777 less the umask, as any folder the user makes) inside
            # the try, so a signal right after it still removes the folder
            for k in range(1000):
                candidate = folder.with_name(f".{folder.name}.partial-{os.getpid()}-{k}")
                try:
                    os.mkdir(candidate)
                except FileExistsError:
                    continue
                tmp = candidate
                break
            if tmp is None:
                raise OutputExistsError(f"{folder}: no free temporary name beside it")
            yield tmp
            finish_folder(tmp)
            publish(tmp, folder, overwrite)
        except PublishError:  # the complete result was kept aside, under the name it gives
            raise
        except BaseException:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            raise


def finish_folder(tmp: Path) -> None:
    """The last two writes of every results folder: its manifest, then its marker."""
    write_manifest(tmp)
    (tmp / COMPLETE_MARKER).write_text("complete\n", encoding="utf-8")


def write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n",
                    encoding="utf-8")


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def require_complete(folder: Path) -> None:
    """Readers call this: an incomplete folder is never taken for a complete one."""
    if not (Path(folder) / COMPLETE_MARKER).is_file():
        raise QuadrobustError(f"{folder}: not a complete quadrobust results folder "
                              f"(no {COMPLETE_MARKER} marker)")
