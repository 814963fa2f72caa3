"""The longest functions (and methods) of the package and the workflows, by lines.

Usage: ``python tools/longest_functions.py [N] [DIR ...]`` (default 10, ``hybridshear workflows``).
A function's length is from its ``def`` (decorators excluded) to its last line, docstring
included; nested functions count in their parent and again on their own.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path


def functions(roots: list[str]) -> list[tuple[int, str]]:
    """(lines, "path:qualified.name") of every function under ``roots``."""
    out = []
    for root in roots:
        for path in sorted(Path(root).rglob("*.py")):
            tree = ast.parse(path.read_text(), str(path))

            def walk(node, prefix=""):
                for child in ast.iter_child_nodes(node):
                    if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        name = prefix + child.name
                        out.append((child.end_lineno - child.lineno + 1, f"{path}:{name}"))
                        walk(child, name + ".")
                    elif isinstance(child, ast.ClassDef):
                        walk(child, prefix + child.name + ".")
            walk(tree)
    return sorted(out, key=lambda t: (-t[0], t[1]))


def main(argv: list[str]) -> int:
    n = int(argv[0]) if argv and argv[0].isdigit() else 10
    roots = [a for a in argv if not a.isdigit()] or ["hybridshear", "workflows"]
    print("| lines | function |\n|---|---|")
    for lines, name in functions(roots)[:n]:
        print(f"| {lines} | `{name}` |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
