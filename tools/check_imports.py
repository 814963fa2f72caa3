"""Check the import layering of the hybridshear package (ARCHITECTURE.md).

Usage::

    python tools/check_imports.py [--table]

Reads every module of ``hybridshear/`` with :mod:`ast` (nothing is imported or run) and collects its
``hybridshear.*`` imports, at module level and inside functions (lazy imports count).  Each module
belongs to a *unit*: its top-level subpackage (``edmd``, ``io`` …) or top-level module (``scene``,
``errors`` …); command-line modules (``cli.py``, ``__main__.py``, ``bench.py`` and every
``command.py``, ``run_command.py``, ``bench.py`` inside a package) form the unit ``cli``.

Fails (exit 1) when

* a library module imports :mod:`hybridshear.cli`;
* a unit imports one that :data:`ALLOWED` does not list for it;
* the graph of units has a cycle.

Imports inside a module-level ``__getattr__`` are compatibility re-exports of moved names (e.g.
``hybridshear.scene.Scene``, defined in ``edmd/scene.py``) and are listed but not counted.
``--table`` prints the unit → imported units table.
"""
from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "hybridshear"
CLI_FILES = {"command.py", "run_command.py", "bench.py", "cli.py", "__main__.py"}
#: unit → the units it may import (ARCHITECTURE.md); "cli" may import everything
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "collide": set(),
    "stats": set(),
    "progress": set(),
    "lees_edwards": set(),
    "checks": {"errors", "stats", "scene", "io", "theory", "methods"},
    "__init__": {"errors", "scene", "edmd"},
    "scene": {"errors"},
    "io": {"errors", "scene", "__init__", "lees_edwards"},
    "theory": {"errors", "scene", "io"},
    "edmd": {"errors", "scene", "io", "theory", "collide", "stats", "progress", "checks", "lees_edwards"},
    "dsmc": {"errors", "scene", "io", "theory", "collide", "stats", "progress", "checks"},
    "lammps": {"errors", "scene", "io", "theory", "stats", "progress", "checks"},
    "analysis": {"errors", "scene", "io", "theory", "stats", "progress"},
    "methods": {"errors", "scene", "io"},
    "sweep": {"errors", "scene", "io", "methods", "progress", "checks"},
    "planner": {"errors", "scene", "io", "theory", "methods"},
    "workflow": {"errors", "stats", "scene", "io", "theory", "edmd", "dsmc", "lammps", "analysis",
                 "methods", "sweep", "checks"},
}


def unit_of(path: Path) -> str:
    rel = path.relative_to(ROOT)
    if path.name in CLI_FILES:
        return "cli"
    if len(rel.parts) == 1:
        return rel.stem
    return rel.parts[0]


def _target_unit(name: str) -> str | None:
    parts = name.split(".")
    if parts[0] != "hybridshear":
        return None
    if len(parts) == 1:
        return "__init__"
    sub = parts[1]
    if (ROOT / sub).is_dir() or (ROOT / f"{sub}.py").exists():
        if sub in ("cli", "__main__", "bench"):
            return "cli"
        return sub
    return "__init__"


def imports_of(path: Path) -> tuple[list[tuple[int, str]], list[tuple[int, str]]]:
    """(counted, compat) lists of (line, imported hybridshear module) of one file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    compat_nodes = set()
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "__getattr__":
            compat_nodes |= {id(n) for n in ast.walk(node)}
    counted, compat = [], []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
            if node.module == "hybridshear":  # from hybridshear import methods
                names = [f"hybridshear.{a.name}" for a in node.names]
        for n in names:
            if n.split(".")[0] == "hybridshear":
                (compat if id(node) in compat_nodes else counted).append((node.lineno, n))
    return counted, compat


def collect() -> tuple[dict[str, set[str]], list[str], list[str]]:
    graph: dict[str, set[str]] = {}
    problems, notes = [], []
    for path in sorted(ROOT.rglob("*.py")):
        src = unit_of(path)
        counted, compat = imports_of(path)
        graph.setdefault(src, set())
        for line, mod in counted:
            dst = _target_unit(mod)
            if dst is None or dst == src:
                continue
            where = f"{path.relative_to(ROOT.parent)}:{line}"
            if dst == "cli" and src != "cli":
                problems.append(f"{where}: library module imports the command line ({mod})")
                continue
            if src != "cli" and dst not in ALLOWED.get(src, set()):
                problems.append(f"{where}: {src} may not import {dst} ({mod})")
            graph[src].add(dst)
        for line, mod in compat:
            if _target_unit(mod) == src:
                continue
            notes.append(f"{path.relative_to(ROOT.parent)}:{line}: compatibility re-export "
                         f"{mod} (not counted)")
    return graph, problems, notes


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the unit graph as a list of units, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if state.get(v) is None:
                c = visit(v)
                if c:
                    return c
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if state.get(u) is None:
            c = visit(u)
            if c:
                return c
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="print unit -> imported units")
    ns = ap.parse_args(argv)
    graph, problems, notes = collect()
    cycle = find_cycle({k: v for k, v in graph.items() if k != "cli"})
    if cycle:
        problems.append("import cycle between units: " + " -> ".join(cycle))
    if ns.table:
        for u in sorted(graph, key=lambda k: (k == "cli", k)):
            print(f"{u:10s} -> {', '.join(sorted(graph[u])) or '(nothing)'}")
        for n in notes:
            print(n)
    for p in problems:
        print(p, file=sys.stderr)
    print(f"{len(graph)} units, {sum(map(len, graph.values()))} edges: "
          + ("layering ok (no cycle, no library -> cli import)" if not problems else
             f"{len(problems)} problem(s)"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
