"""Numba's kernel cache, kept consistent with the package's sources.

Numba keys a cached kernel on the source of the one file that defines it. A change in a file the
kernel inlines (`model/plant.py` into `engine/kernel.py`, `control/cascade.py` into
`control/chapter.py`) leaves the machine code of the old source in use, and so does an upgrade
that leaves `__pycache__` behind (pip removes only the files it installed). So at import the
package hashes its own sources; when the hash differs from the one its kernel cache was built
from, it removes its cached kernels (`*.nbi`, `*.nbc`) and Numba compiles them again.

This module must not import Numba: `quadrobust scenarios` and `show` do not load the kernels.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parent
STAMP_NAME = "quadrobust-sources.sha256"
# Sub-packages that no kernel reaches: nothing outside them imports them at module level (a
# function may import one when it is called; tests/test_kernel_cache.py checks this on the
# package's own sources), so their code cannot be inlined or frozen into a kernel, and an edit
# to a figure or a report does not recompile the engine (about 70 s).
KERNEL_FREE = ("analysis", "cli", "cluster", "examples", "experiments", "io", "league", "plots",
               "report", "templates")


def source_digest(root: Path = PACKAGE_ROOT, skip: tuple[str, ...] = ()) -> str:
    """SHA-256 of every .py file under root, with its relative path, leaving out the top-level
    folders named in skip."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        if path.relative_to(root).parts[0] in skip:
            continue
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()


def cache_locations(root: Path = PACKAGE_ROOT) -> list[Path]:
    """Where Numba may keep the kernels of the files under root: next to them (`__pycache__`),
    or mirrored under NUMBA_CACHE_DIR, or under the user-wide cache when the package is not
    writable (numba/core/caching.py: _InTreeCacheLocator, _UserProvidedCacheLocator,
    _UserWideCacheLocator)."""
    mirror = Path(*root.parts[1:]) if root.is_absolute() else root
    places = [root]
    if os.environ.get("NUMBA_CACHE_DIR"):
        places.append(Path(os.environ["NUMBA_CACHE_DIR"]) / mirror)
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    places.append(Path(xdg) / "numba" / mirror)
    return places


def invalidate_stale_kernels(root: Path = PACKAGE_ROOT) -> bool:
    """Remove the cached kernels of root's files if they were built from other sources, and
    record the current sources' hash (KERNEL_FREE left out). Returns whether kernels were removed.

    The hash is kept in the first writable place, in the order Numba itself tries (next to the
    sources, then NUMBA_CACHE_DIR, then the user-wide cache), so that a read-only installation
    records it where its kernels go and does not discard them at every start."""
    digest = source_digest(root, skip=KERNEL_FREE)
    places = cache_locations(root)
    for place in places:
        try:
            if (place / "__pycache__" / STAMP_NAME).read_text(encoding="ascii") == digest:
                return False
        except OSError:
            continue
    removed = False
    for place in places:
        if not place.is_dir():
            continue
        for path in place.rglob("*.nb[ic]"):
            try:
                path.unlink()
                removed = True
            except OSError:
                pass
    for place in places:
        try:
            (place / "__pycache__").mkdir(parents=True, exist_ok=True)
            (place / "__pycache__" / STAMP_NAME).write_text(digest, encoding="ascii")
            break
        except OSError:
            continue
    return removed
