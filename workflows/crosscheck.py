#!/usr/bin/env python
"""Cross-checks between the methods on shared scenes, written as a markdown report.

The comparisons are :mod:`hybridshear.workflow.crosscheck`; the slow tests in ``tests/crosscheck/``
assert them, this script runs them all and writes ``crosscheck.md`` and ``crosscheck.csv`` with one row per compared quantity:
EDMD ± standard error, the other method ± standard error, the difference in combined standard errors
and the verdict (pass / FAIL against the stated tolerance, or ``gap`` where only the measured
difference is reported).

Comparisons
-----------
* EDMD against the Enskog DSMC in undriven uniform shear flow (USF), φ = 0.05, 0.1, 0.2 at
  e_n = 0.9, 0.8: T, p, −P_xy and ν.  Tolerance |Δ| ≤ 3 σ_comb + 3 % of the DSMC value.  The 3 %
  is the systematic allowance for the Enskog equation itself at φ ≤ 0.2 (molecular chaos with the
  Carnahan–Starling contact value; the velocity correlations it neglects change elastic hard-sphere
  transport by a few per cent at these densities, Alder, Gass & Wainwright 1970).  It is fixed
  here, before the comparison, and not tuned.
* The same at φ = 0.4, 0.5: the measured gap (the failure of molecular chaos, seed 001 §3) is
  reported, not asserted.
* The DSMC beside the Gaussian-closure USF theory (:func:`hybridshear.theory.usf_steady`, the
  closure of the same Enskog equation): reported in the same rows (the asserted DSMC-against-theory
  checks are ``tests/test_theory.py::test_usf_gaussian_closure_against_enskog_dsmc`` and
  ``tests/test_dsmc.py``).
* EDMD against the LAMMPS stiffness ladder (φ = 0.5, e_n = 0.9, N = 256) extrapolated linearly in
  t_c γ̇ to infinite stiffness (:mod:`hybridshear.lammps.ladder`): tolerance 3 σ_comb, σ of the
  intercept from the fit covariance scaled by χ²/dof.
* EDMD elastic equilibrium against Carnahan–Starling and the Enskog collision rate, with the
  tolerances of ``tests/test_edmd_physics.py`` (0.5 % and 1 %).

Finite size: each EDMD row records the box edge in mean free paths,
L/ℓ with ℓ = 1/(√2 π n χ) (Enskog), and the largest deviation of the density and temperature
y-profiles from flat in units of their standard errors; ``--finite-size`` adds N = 500 against
N = 2048 at φ = 0.05.

Usage: ``python workflows/crosscheck.py OUT [--quick] [--no-lammps] [--finite-size]``
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

from hybridshear.workflow.crosscheck import (ALPHAS, ENSKOG_PHIS, GAP_PHIS, QUANTITIES, Row,
                                             carnahan_starling_rows, compare_edmd_dsmc, edmd_usf,
                                             lammps_ladder)
from hybridshear.workflow.protocol import out_folder


def _f(v: float, e: float | None = None) -> str:
    if v is None or not math.isfinite(v):
        return "—"
    s = f"{v:.4g}"
    if e is not None and e > 0:
        s += f" ± {e:.2g}"
    return s


def markdown(rows: list[Row], notes: list[str], timings: dict[str, float]) -> str:
    out = ["# Cross-check report", "",
           "Difference in units of the combined standard error σ = √(σ_EDMD² + σ_other²); "
           "tolerance as stated per row (never widened to pass).", "",
           "| check | scene | quantity | EDMD (first) | other | rel. diff | Δ/σ | tolerance | "
           "verdict |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r.as_dict()
        out.append(f"| {r.check} | {r.scene} | {d['quantity']} | {_f(r.a, r.a_err)} | "
                   f"{r.other}: {_f(r.b, r.b_err)} | {100 * r.rel:+.2f}% | "
                   f"{r.z:+.1f} | {d['tolerance']} | {r.verdict} |")
    out += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    out += ["", "## Timings (wall s)", ""] + [f"- {k}: {v:.0f}" for k, v in timings.items()]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--quick", action="store_true", help="half-length runs")
    ap.add_argument("--no-lammps", action="store_true")
    ap.add_argument("--finite-size", action="store_true", help="N = 500 vs 2048 at phi = 0.05")
    ns = ap.parse_args(argv)
    try:
        out_folder(ns.out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    rows: list[Row] = []
    notes: list[str] = []
    timings: dict[str, float] = {}
    for phi in ENSKOG_PHIS + GAP_PHIS:
        for a in ALPHAS:
            t0 = time.perf_counter()
            r, ed, ds = compare_edmd_dsmc(phi, a, quick=ns.quick)
            timings[f"EDMD+DSMC phi={phi} e_n={a}"] = time.perf_counter() - t0
            rows += r
            nt = ed.notes
            notes.append(f"EDMD phi={phi} e_n={a}: N={nt['N']}, L/mfp = {nt['box_over_mfp']:.1f}"
                         f", strain {nt['strain']:.0f}, profile max |z| n {nt['profile_max_z_n']:.1f}"
                         f", T {nt['profile_max_z_T']:.1f}, Q6 {nt['Q6']:.3f}, overlaps "
                         f"{nt['overlaps']}; CPU s EDMD {ed.cpu_s:.1f}, DSMC {ds.cpu_s:.1f}")
            print(f"done phi={phi} e_n={a}", file=sys.stderr, flush=True)
    if ns.finite_size:
        t0 = time.perf_counter()
        for a in ALPHAS:
            small = edmd_usf(0.05, a, n=500)
            big = edmd_usf(0.05, a, n=2048, produce=1000.0)
            for k in QUANTITIES:
                rows.append(Row("finite size: EDMD N=500 vs N=2048", f"phi=0.05 e_n={a:g}", k,
                                small.values[k], small.errors[k], big.values[k], big.errors[k],
                                "edmd N=2048", None))
            notes.append(f"finite size phi=0.05 e_n={a}: L/mfp {small.notes['box_over_mfp']:.1f}"
                         f" (N=500), {big.notes['box_over_mfp']:.1f} (N=2048)")
        timings["finite size"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rows += carnahan_starling_rows()
    timings["EDMD equilibrium vs CS"] = time.perf_counter() - t0
    if not ns.no_lammps:
        t0 = time.perf_counter()
        r, rep = lammps_ladder(ns.out / "ladder")
        rows += r
        from hybridshear.lammps.ladder import format_report
        (ns.out / "ladder.txt").write_text(format_report(rep) + "\n")
        notes.append("LAMMPS ladder table: ladder.txt")
        timings["LAMMPS ladder + EDMD"] = time.perf_counter() - t0
    (ns.out / "crosscheck.md").write_text(markdown(rows, notes, timings))
    with open(ns.out / "crosscheck.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].as_dict()))
        w.writeheader()
        for r in rows:
            w.writerow(r.as_dict())
    print(f"wrote {ns.out / 'crosscheck.md'}", file=sys.stderr)
    return 1 if any(r.verdict == "FAIL" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
