"""One file written beside its destination, then moved into place: what `init` and `animate`
share (io/folder.py does the same for whole output folders, and its rename_noreplace moves
the file without replacing one that appeared meanwhile)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from quadrobust.errors import ConfigError


def name_max(folder: Path) -> int:
    """The longest file name the folder's file system takes, in bytes (255 where unknown)."""
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255


def check_name_length(path: Path, where: str, shown: str) -> None:
    """Bad input (exit 2), not an OSError at the end of the work (exit 74)."""
    size, limit = len(os.fsencode(path.name)), name_max(path.absolute().parent)
    if size > limit:
        raise ConfigError(where, f"{shown}: the name is {size} bytes long; the file system "
                          f"allows at most {limit}")


def temporary_beside(path: Path, prefix: str, suffix: str, data: bytes = b"") -> Path:
    """A new hidden file in path's folder holding `data`, created O_EXCL under a random name
    (tempfile.mkstemp): never a link or file someone planted at a guessable name, and short
    whatever path's length; its mode is what a plain open() would give (0666 less the umask)."""
    fd, name = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=path.absolute().parent)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(name, 0o666 & ~mask)
    return Path(name)
