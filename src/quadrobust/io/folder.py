"""Results folders written atomically: everything goes into a hidden temporary sibling, a
completeness marker is written last, and the folder is renamed into place. An existing folder
is replaced only with overwrite=True, and only once the new one is complete."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quadrobust.errors import OutputExistsError, QuadrobustError

COMPLETE_MARKER = "COMPLETE"


def check_target(folder: Path, overwrite: bool) -> None:
    if folder.exists() and not overwrite:
        raise OutputExistsError(f"{folder}: output folder exists; pass --overwrite to replace it")
    if folder.exists() and not folder.is_dir():
        raise OutputExistsError(f"{folder}: exists and is not a folder")


@contextlib.contextmanager
def atomic_folder(folder: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary folder; on success mark it complete and move it to `folder`."""
    folder = Path(folder)
    check_target(folder, overwrite)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.partial-", dir=folder.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)
    try:
        yield tmp
        (tmp / COMPLETE_MARKER).write_text("complete\n", encoding="utf-8")
        if folder.exists():
            old = folder.with_name(f".{folder.name}.old-{os.getpid()}")
            folder.rename(old)
            tmp.rename(folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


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
