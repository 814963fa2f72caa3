"""``hybridshear bench TARGET``: benchmarks that print numbers (medians of repeats).

Besides the registration, the checks the bench modules share, done before anything is timed: a
number flag (:func:`number`), the output and input paths (:func:`check_bench_paths`) and a saved
bench for ``--against`` (:func:`read_rows`).
"""
from __future__ import annotations

import importlib
import json
import math

#: target name → module with ``add_arguments(parser)`` and ``main(ns) -> int``
TARGETS = {"edmd": "hybridshear.edmd.bench", "dsmc": "hybridshear.dsmc.bench",
           "analysis": "hybridshear.analysis.bench", "lammps": "hybridshear.lammps.bench"}


def register(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks (collisions per second, ns per particle-step)")
    bsub = p.add_subparsers(dest="target", metavar="TARGET", parser_class=type(p))
    for name, modname in TARGETS.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        bp = bsub.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0])
        mod.add_arguments(bp)
        bp.set_defaults(func=mod.main)


def number(flag: str, value: float, *, zero_ok: bool = False) -> float:
    """``value`` if it is a finite number > 0 (>= 0 with ``zero_ok``), else ``InputError``
    naming ``flag`` and the allowed range."""
    from hybridshear.errors import InputError
    if not (math.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
        raise InputError(f"{flag}={value!r} is invalid: allowed a finite number "
                         f"{'>=' if zero_ok else '>'} 0")
    return value


def check_bench_paths(json_path: str | None, inputs: dict[str, str | None]) -> None:
    """Refuse, before any timing, a ``--json`` output that cannot be written (a folder, a
    missing folder's file parent …; ``-`` is standard output) and input files that cannot be
    read.  ``--json`` may name the ``--against`` file (the old numbers are read first)."""
    from hybridshear.io.paths import check_paths
    check_paths({"--json": json_path}, text=("--json",), stdout=("--json",), inputs=inputs,
                same_ok=[("--json", "--against")])


def read_rows(flag: str, path: str, keys: dict[str, type | tuple[type, ...]],
              what: str) -> list[dict]:
    """The rows of a saved bench (a JSON list of objects, each with ``keys`` of the given types),
    else ``InputError`` naming ``flag``, the file and ``what`` it must be."""
    from hybridshear.errors import InputError

    def bad(why: str) -> InputError:
        return InputError(f"{flag}={path!r} is invalid ({why}): allowed {what}")
    try:
        with open(path) as fh:
            rows = json.load(fh)
    except (OSError, ValueError) as exc:  # UnicodeDecodeError is a ValueError
        raise bad(str(exc)) from None
    if not isinstance(rows, list) or not rows:
        raise bad("not a non-empty JSON list")
    for i, r in enumerate(rows):
        if not isinstance(r, dict):
            raise bad(f"row {i} is not an object")
        for k, t in keys.items():
            v = r.get(k)
            if not isinstance(v, t) or isinstance(v, bool):
                raise bad(f"row {i} has no {k!r} of type "
                          f"{'/'.join(x.__name__ for x in (t if isinstance(t, tuple) else (t,)))}")
    return rows
