#!/usr/bin/env python
"""The speed–accuracy atlas (issue 14 item 1): every method against a converged reference, per scene.

Scenes: φ ∈ {0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.58, 0.6} × e_n ∈ {0.95, 0.9, 0.8, 0.7}, smooth,
plus rough (e_t = 1) at φ ∈ {0.1, 0.3, 0.5}, e_n = 0.9; sheared, γ̇ = d = m = 1.  Per scene:

* the reference: EDMD at 3 box sizes below the critical size of the stability map, each run long
  enough (from the per-block variance of its pilot run) for the 1/N extrapolation to reach a
  relative standard error ≤ 0.2 % in T, p, −P_xy, ν and η*;
* every method at its settings (EDMD N and run length, DSMC N and δt, LAMMPS k and dt, theory)
  as error against CPU cost, the systematic part (against the reference) and the statistical part
  (the point's own standard error) separated, with the Pareto front.

Everything runs through one sweep store (``OUT/store``), one point at a time in the order of
:func:`hybridshear.workflow.atlas.next_tasks` (cheapest informative first); a stopped run resumes
where it was.  The report (``--report``, also written at the end of a run) reads whatever the store
holds: ``references.csv``, ``points.csv``, ``cost.json``, one chart per scene
(``charts/<scene>.png``), ``maps.png`` and ``maps.csv``, and the planner refitted from the atlas with
its held-out check (``plan_model.json``, ``planner_check.csv``).

Usage::

    python workflows/atlas.py [OUT] [--quick] [--until HH:MM] [--report] [--no-lammps]

``OUT`` defaults to ``workflows/results/atlas`` (``--quick``: ``/tmp/atlas_quick``).  ``--quick``
is three scenes with small sizes and loose targets (minutes); ``--report`` only writes the report
from the store; ``--until`` stops starting new points at that time of day.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
import time
from pathlib import Path

from hybridshear.sweep.store import Store
from hybridshear.workflow import atlas
from hybridshear.workflow.atlas_report import write_report

ROOT = Path(__file__).resolve().parent


def _deadline(text: str | None) -> float | None:
    if not text:
        return None
    try:
        h, m = (int(x) for x in text.split(":"))
        now = dt.datetime.now()
        when = now.replace(hour=h, minute=m, second=0, microsecond=0)
    except ValueError:
        raise SystemExit(f"--until {text!r} is invalid: allowed HH:MM") from None
    if when < now:
        when += dt.timedelta(days=1)
    return when.timestamp()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="three scenes, minutes")
    ap.add_argument("--report", action="store_true", help="only write the report from the store")
    ap.add_argument("--no-lammps", action="store_true", help="leave the LAMMPS settings out")
    ap.add_argument("--until", default=None, metavar="HH:MM",
                    help="start no new point after this time of day")
    ap.add_argument("--cost", action="store_true", help="print the cost summary and exit")
    ns = ap.parse_args(argv)
    try:
        deadline = _deadline(ns.until)
    except SystemExit as exc:
        print(exc, file=sys.stderr)
        return 2
    design = atlas.QUICK if ns.quick else atlas.FULL
    out = ns.out or (Path("/tmp/atlas_quick") if ns.quick else ROOT / "results" / "atlas")
    store = Store(out / "store")
    lammps = not ns.no_lammps
    if ns.cost:
        print(json.dumps(atlas.cost_summary(design, atlas.Ledger(store), lammps), indent=1))
        return 0
    if not ns.report:
        store.check_writable()
        t0 = time.time()
        n = atlas.run_all(design, store, lammps=lammps, deadline=deadline,
                          log=lambda s: print(s, file=sys.stderr, flush=True))
        print(f"atlas: ran {n} points in {time.time() - t0:.0f} s", file=sys.stderr)
    write_report(design, store, out, lammps=lammps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
