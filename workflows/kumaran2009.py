#!/usr/bin/env python
"""Seed 001 (Kumaran 2009, sheared dense inelastic spheres) by event-driven MD: PNG + CSV + report.

All state points run through the sweep machinery (:func:`hybridshear.sweep.run_sweep`: Dask, one
result document per point in ``OUT/store``; a rerun skips finished points and resumes interrupted
ones).  Outputs in ``OUT``:

* ``table1.csv`` — seed 001 Table 1 from the checks: per family the grid point just below the
  lowest point whose verdict (every check of :mod:`hybridshear.checks`, judged now) is not ok,
  the name of that point's first failing check (``first_failure``), its φ and whether the
  family's walk is finished (``complete``), beside the paper's φ_max.  ``--table1`` walks each
  family from the paper's φ_max up in steps of 0.005 (to 0.635) until a point fails, then runs
  the step below the failure if it is not run yet, through the store, one point at a time; the
  e_t = e_n families also get their eq. 3.25 fit range 0.52 … 0.57 (Table 2).
* ``table2.csv`` — the eq. 3.25 fit ν* = ν0*/(φ_ad − φ)^a of the points the checks pass with
  0.52 ≤ φ ≤ our φ_max (pairwise procedure of eqs 3.26–3.27), beside the paper's Table 2 and the
  fit before the checks excluded points (``*_before``); ``excluded`` lists the rejected φ.
* ``fig15_temperature.png`` T/(γ̇d)²; ``fig17_nu.png`` ν/γ̇; ``fig18_nu_star.png`` ν*;
  ``fig19_inv_nu_star.png`` 1/ν* with the fits; ``fig20_p_over_nu.png``, ``fig21_shear_over_nu.png``,
  ``fig22_dissipation.png`` p/ν, −σ_xy/ν and D/(νT) with the kinetic-theory prediction (below);
  ``fig03_order_smooth.png`` Q6, q6 against φ for N = 256, 500, 1372 (smooth);
  ``fig04_order_rough.png`` the same for rough spheres (N = 500).
* ``points.csv`` — every point (the ``hybridshear table`` CSV of the store); ``report.md``.

Theory beside Figs 20–22 (kept simple, as the paper's Chapman–Enskog curves are not reproduced):
χ from the measured collision frequency by eq. 3.21, χ = ν/(2 n² √(π T_t)); then with the measured
T_t the Enskog pressure p = n T [1 + 2(1 + e_n) φ χ] (inelastic Enskog equation of state), the
elastic Enskog shear viscosity in the first Sonine approximation (Chapman & Cowling §16.41),
η = η0 [(1 + 8φχ/5)²/χ + (768/25π) φ² χ], η0 = (5/16)√(T/π), −σ_xy = η γ̇, and the dissipation
of Gaussian colliding pairs D = ν (1 − e_n²) T_t (translational, normal restitution only; rough
spheres with e_t = 1 lose no tangential energy, e_t = e_n points get no theory line).

Protocol: FCC start, N = 500, 2×10⁴ + 2×10⁴ collisions per particle, 20 blocks, φ = 0.40 … 0.63
in steps of 0.01 (order parameters: N = 256, 1372 too, φ in steps of 0.02).  ``--quick``: 1000 + 500
collisions per particle and a coarser φ grid below 0.52 — a few minutes on two cores with the same
outputs (the numbers are then short-run estimates, not the paper's protocol).

The library: the paper's tables :mod:`hybridshear.workflow.sheared_paper`; the Table 1 grid and
walk :mod:`~hybridshear.workflow.sheared_table1`; the judged families, Tables 1 and 2
:mod:`~hybridshear.workflow.sheared_tables`; the fit and the theory values
:mod:`~hybridshear.workflow.sheared_states`; the figures
:mod:`~hybridshear.workflow.sheared_figures`; the report :mod:`~hybridshear.workflow.sheared_report`.

Usage: ``python workflows/kumaran2009.py OUT [--quick] [--workers N | --scheduler ADDRESS]``;
``… OUT --table1 [--until HH:MM]`` (Table 1 walk, resumable); ``… OUT --table2 --analyse-only``
(tables, figures and report from the store).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, run_sweep, scene_hash
from hybridshear.sweep.table import write_csv
from hybridshear.workflow.protocol import deadline, out_folder
from hybridshear.workflow.sheared_figures import write_figures
from hybridshear.workflow.sheared_paper import (FAMILIES, ORDER_E_N, ORDER_N, TABLE2_FAMILIES,
                                                paper_top)
from hybridshear.workflow.sheared_report import cost, report
from hybridshear.workflow.sheared_table1 import run_table1, table1_scenes
from hybridshear.workflow.sheared_tables import (fit_families, judge_families, table1_rows,
                                                 table2_before, write_table1, write_table2)


def protocol(quick: bool) -> dict:
    """Run lengths and φ grids of the full (paper) or ``--quick`` protocol."""
    if quick:
        return dict(equilibrate=1000.0, produce=500.0, n_blocks=10,
                    phi=[0.40, 0.44, 0.48, 0.50] + [round(0.52 + 0.01 * k, 2) for k in range(12)],
                    phi_order=[0.40, 0.44, 0.48, 0.50, 0.52, 0.54, 0.56, 0.58, 0.60, 0.62],
                    order_e_n=(0.98, 0.90, 0.80))
    return dict(equilibrate=2e4, produce=2e4, n_blocks=20,
                phi=[round(0.40 + 0.01 * k, 2) for k in range(24)],
                phi_order=[round(0.40 + 0.02 * k, 2) for k in range(12)],
                order_e_n=ORDER_E_N)


def _run(pr: dict) -> dict:
    return dict(equilibrate=pr["equilibrate"], produce=pr["produce"], n_blocks=pr["n_blocks"])


def table2_scenes(pr: dict) -> list[Scene]:
    """The Table 2 sweep of the speed target: smooth and rough e_t = 1 at every e_n, φ = 0.40 to
    the paper's φ_max (Table 1) in steps of 0.01, N = 500; the dense points (the eq. 3.25 fit)
    first, so that an interrupted sweep already has the fit."""
    out = []
    for (a, t) in TABLE2_FAMILIES:
        top = paper_top(a, t)
        out += [Scene(phi=p, e_n=a, e_t=t, n_particles=500, **_run(pr))
                for p in pr["phi"] if p <= top + 1e-9]
    return sorted(out, key=lambda s: -s.phi)


def scenes_of(pr: dict) -> tuple[list[Scene], list[Scene]]:
    """The main sweep (N = 500, every family and φ) and the extra order-parameter points."""
    main = [Scene(phi=p, e_n=a, e_t=t, n_particles=500, **_run(pr))
            for (a, t) in FAMILIES for p in pr["phi"]]
    extra = [Scene(phi=p, e_n=a, e_t=-1.0, n_particles=n, **_run(pr))
             for n in ORDER_N if n != 500 for a in pr["order_e_n"] for p in pr["phi_order"]]
    return main, extra


def analyse(out: Path, store: Store, main: list[Scene], extra: list[Scene], pr: dict,
            quick: bool) -> str:
    """Tables 1 and 2, ``points.csv``, the figures and ``report.md`` from the store; returns the
    report."""
    fams = judge_families(store, main)
    stab = table1_rows(fams, pr)
    fits = fit_families(fams, stab)
    before = table2_before(out / "table2.csv")   # read before it is rewritten
    write_table1(out / "table1.csv", stab)
    write_table2(out / "table2.csv", fits, stab, before)
    write_csv(store.root, out / "points.csv")
    allsc = main + extra
    write_figures(out, fams, fits, store, allsc, pr["order_e_n"])
    text = report(fams, stab, fits, before, cost(store, allsc), pr, len(allsc), quick)
    (out / "report.md").write_text(text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="output folder (the store is OUT/store)")
    ap.add_argument("--quick", action="store_true", help="minutes-long version, same outputs")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    ap.add_argument("--analyse-only", action="store_true", help="no new runs: analyse the store")
    ap.add_argument("--table2", action="store_true",
                    help="only the Table 2 sweep of the speed target (smooth and rough e_t = 1, "
                         "φ = 0.40 … paper φ_max)")
    ap.add_argument("--table1", action="store_true",
                    help="walk Table 1 from the paper's φ_max up (steps of 0.005 to 0.635) "
                         "to each family's lowest failure and the step below it, the e_t = e_n "
                         "fit range too, one worker, one point at a time")
    ap.add_argument("--until", default=None,
                    help="with --table1: start no new point after this local time (HH:MM)")
    ns = ap.parse_args(argv)
    out = ns.out
    try:
        out_folder(out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    pr = protocol(ns.quick)
    if ns.table1:
        try:
            until = deadline(ns.until)
        except ValueError as exc:
            print(exc, file=sys.stderr)
            return 2
        run_table1(out / "store", pr, until=until)
        return 0
    main_sc, extra = (table2_scenes(pr), []) if ns.table2 else scenes_of(pr)
    store = Store(out / "store")
    if not ns.analyse_only:
        rep = run_sweep(main_sc + extra, store.root, scheduler=ns.scheduler, n_workers=ns.workers,
                        progress=True)
        print(rep.line(), file=sys.stderr)
    seen = {scene_hash(sc.to_dict()) for sc in main_sc}
    main_sc = main_sc + [sc for sc in table1_scenes(pr) if scene_hash(sc.to_dict()) not in seen]
    text = analyse(out, store, main_sc, extra, pr, ns.quick)
    print(text)
    print(f"wrote {out}/report.md, table1.csv, table2.csv, points.csv and the fig*.png",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
