"""The kernel cache follows the package's sources (quadrobust/kernel_cache.py)."""

from __future__ import annotations

import ast

from quadrobust.kernel_cache import (
    KERNEL_FREE,
    PACKAGE_ROOT,
    STAMP_NAME,
    invalidate_stale_kernels,
    source_digest,
)


def _tree(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "a.py").write_text("x = 1\n")
    (root / "sub" / "b.py").write_text("y = 2\n")
    return root


def _kernels(root):
    cache = root / "sub" / "__pycache__"
    for name in ("b.f-3.py311.nbi", "b.f-3.py311.1.nbc", "b.cpython-311.pyc"):
        (cache / name).write_bytes(b"old")
    return cache


def test_kernels_built_from_other_sources_are_removed_and_the_rest_kept(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    root = _tree(tmp_path)
    cache = _kernels(root)
    assert invalidate_stale_kernels(root)  # no stamp yet: built from unknown sources
    assert sorted(p.name for p in cache.iterdir()) == ["b.cpython-311.pyc"]
    assert (root / "__pycache__" / STAMP_NAME).read_text() == source_digest(root)

    _kernels(root)  # compiled again from these sources: kept
    assert not invalidate_stale_kernels(root)
    assert len(list(cache.glob("*.nb?"))) == 2

    (root / "a.py").write_text("x = 3\n")  # a file the kernels may inline changes
    assert invalidate_stale_kernels(root)
    assert not list(cache.glob("*.nb?"))
    assert not invalidate_stale_kernels(root)

    _kernels(root)
    (root / "plots").mkdir()
    (root / "plots" / "figure.py").write_text("title = 'a'\n")  # a folder no kernel reaches
    assert not invalidate_stale_kernels(root)
    assert len(list(cache.glob("*.nb?"))) == 2


def _module_level_imports(tree: ast.AST):
    """Imports that bind a module-level (or class-level) name: those a kernel could read as a
    global. An import inside a function runs when the function is called, in Python only."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node
        yield from _module_level_imports(node)


def test_no_module_the_kernels_can_reach_imports_a_kernel_free_folder():
    """The premise of KERNEL_FREE: code outside those folders never imports them at module
    level, so no kernel can inline or freeze a value from them."""
    offenders = []
    for path in sorted(PACKAGE_ROOT.rglob("*.py")):
        rel = path.relative_to(PACKAGE_ROOT)
        if rel.parts[0] in KERNEL_FREE:
            continue
        for node in _module_level_imports(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.level > 0:
                offenders.append(f"{rel}: relative import")
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                if parts[0] == "quadrobust" and len(parts) > 1 and parts[1] in KERNEL_FREE:
                    offenders.append(f"{rel}: {name}")
    assert offenders == []
    assert len(list(PACKAGE_ROOT.rglob("*.py"))) > 50  # the walk saw the package


def test_the_premise_check_sees_module_level_imports_and_ignores_function_level_ones():
    tree = ast.parse("from quadrobust.io import views\nclass A:\n    import quadrobust.plots\n"
                     "def f():\n    from quadrobust.report import render\n")
    found = [n.module if isinstance(n, ast.ImportFrom) else n.names[0].name
             for n in _module_level_imports(tree)]
    assert found == ["quadrobust.io", "quadrobust.plots"]


def test_kernels_mirrored_under_numba_cache_dir_are_removed_too(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    numba_dir = tmp_path / "numba-cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(numba_dir))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    mirror = numba_dir / root.relative_to(root.anchor) / "sub"
    mirror.mkdir(parents=True)
    (mirror / "b.f-3.py311.nbi").write_bytes(b"old")
    assert invalidate_stale_kernels(root)
    assert not mirror.joinpath("b.f-3.py311.nbi").exists()


def test_the_digest_depends_on_names_and_contents(tmp_path):
    root = _tree(tmp_path)
    d0 = source_digest(root)
    (root / "sub" / "b.py").rename(root / "sub" / "c.py")
    d1 = source_digest(root)
    (root / "sub" / "c.py").write_text("y = 3\n")
    assert len({d0, d1, source_digest(root)}) == 3


def test_a_package_that_cannot_hold_the_stamp_keeps_it_in_the_user_cache(tmp_path, monkeypatch):
    """Read-only installation: Numba then caches in the user-wide folder, and so does the stamp,
    so a second start keeps the kernels compiled by the first."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    root = tmp_path / "pkg"
    root.mkdir()
    (root / "a.py").write_text("x = 1\n")
    (root / "__pycache__").write_text("a file where the folder would be: nothing can go there")
    invalidate_stale_kernels(root)
    user = tmp_path / "xdg" / "numba" / root.relative_to(root.anchor)
    assert (user / "__pycache__" / STAMP_NAME).read_text() == source_digest(root)
    (user / "__pycache__" / "a.f-1.py311.nbi").write_bytes(b"compiled by the first start")
    assert not invalidate_stale_kernels(root)
    assert (user / "__pycache__" / "a.f-1.py311.nbi").exists()
