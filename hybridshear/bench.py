"""``hybridshear bench TARGET``: benchmarks that print numbers (medians of repeats)."""
from __future__ import annotations

import importlib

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
