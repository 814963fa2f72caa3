"""Find Numba cache entries older than the code compiled into them (a developer check).

Numba's on-disk cache (``cache=True``) keys a function on its own source file only, but a
compiled function also holds the code of the functions it calls (inlined or linked) and the
module constants it reads, from other files.  After an edit to ``neighbours.py`` alone, the
cached ``kernel.py`` functions that call its helpers go on running the old code.  A fresh clone
is not affected (it has no cache); a developer's tree is.  (Numba stamps a function's own
file by a digest, not by its time, so an edit there is caught; the files it calls into are
not stamped.)

The check goes by modification times: a checkout or rebase that rewrites an imported file
with the same content also counts as newer (clear and go on; nothing is lost but a compile).

``python tools/edmd_cache_check.py`` lists every live cache entry (``.nbc`` file of an index that
matches its function's own file, which Numba would load) of the functions of the
``hybridshear.edmd`` modules that is older than a ``hybridshear`` source file its module imports
(directly or through the modules it imports), and exits with 1 if there is one;
``--clear`` deletes those functions' entries (Numba then compiles them afresh).  The test
``tests/test_edmd_kernel.py::test_no_numba_cache_is_older_than_its_code`` runs the same check.
"""
from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path


def _origin(name: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError, AttributeError):
        return None  # a name imported from a module, not a module
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def imported_sources(path: Path, root: str = "hybridshear") -> set[Path]:
    """The source files of the ``root`` modules that the module at ``path`` imports, directly
    or through them (its own file excluded)."""
    seen: set[Path] = set()
    todo = [Path(path)]
    while todo:
        tree = ast.parse(todo.pop().read_text())
        for node in ast.walk(tree):
            srcs: list[Path | None] = []
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                    and node.module.split(".")[0] == root:
                # ``from P import M`` of a module M means M's file, not P's __init__
                for a in node.names:
                    sub = _origin(f"{node.module}.{a.name}")
                    srcs.append(sub if sub is not None else _origin(node.module))
            elif isinstance(node, ast.Import):
                srcs = [_origin(a.name) for a in node.names if a.name.split(".")[0] == root]
            for src in srcs:
                if src is not None and src not in seen:
                    seen.add(src)
                    todo.append(src)
    seen.discard(Path(path))
    return seen


def stale_entries(package: str = "hybridshear.edmd") -> list[tuple[Path, Path]]:
    """(cache entry, newer source file) for every cached function of ``package``'s modules
    whose entry is older than a source file its module imports."""
    from numba.core.dispatcher import Dispatcher
    pkg = importlib.import_module(package)
    out = []
    for info in pkgutil.iter_modules(pkg.__path__, package + "."):
        mod = importlib.import_module(info.name)
        deps = imported_sources(Path(mod.__file__))
        if not deps:
            continue
        newest = max(deps, key=lambda p: p.stat().st_mtime)
        t_dep = newest.stat().st_mtime
        for obj in vars(mod).values():
            cache = getattr(obj, "_cache", None) if isinstance(obj, Dispatcher) else None
            if cache is None or getattr(obj, "__module__", None) != mod.__name__:
                continue
            cache_file = getattr(cache, "_cache_file", None)
            if cache_file is None:  # a NullCache (cache=False)
                continue
            # the entries Numba would load: those of an index that matches the function's own
            # file (after an edit to that file Numba compiles afresh by itself)
            for name in cache_file._load_index().values():
                entry = Path(cache.cache_path) / name
                if entry.is_file() and entry.stat().st_mtime < t_dep:
                    out.append((entry, newest))
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--clear", action="store_true", help="delete the stale functions' entries")
    ns = p.parse_args()
    stale = stale_entries()
    for entry, src in stale:
        print(f"stale: {entry} (older than {src})")
        if ns.clear:  # the function's index and every entry of it
            base = entry.name.rsplit(".", 2)[0]
            for f in [entry.with_name(base + ".nbi"), *entry.parent.glob(base + ".*.nbc")]:
                f.unlink(missing_ok=True)
    if not stale:
        print("no stale Numba cache entries")
    return 1 if stale and not ns.clear else 0


if __name__ == "__main__":
    sys.exit(main())
