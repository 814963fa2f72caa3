#!/usr/bin/env python
"""Seed 001 (Kumaran 2009, sheared dense inelastic spheres) by event-driven MD: PNG + CSV + report.

All state points run through the sweep machinery (:func:`hybridshear.sweep.run_sweep`: Dask, one
result document per point in ``OUT/store``; a rerun skips finished points and resumes interrupted
ones).  Outputs in ``OUT``:

* ``table1.csv`` — seed 001 Table 1 from the checks: per family the largest φ before the first
  point whose verdict (every check of :mod:`hybridshear.checks`, judged now) is not ok, the name
  of that point's first failing check (``first_failure``), its φ and whether the family's walk
  reached it (``complete``), beside the paper's φ_max.  ``--table1`` walks the grid past the
  paper's φ_max (steps of 0.005 up to 0.635) through the store, one point at a time.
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

The stability map, the fit and the theory values are :mod:`hybridshear.workflow.sheared_states`.

Usage: ``python workflows/kumaran2009.py OUT [--quick] [--workers N | --scheduler ADDRESS]``;
``… OUT --table1 [--until HH:MM]`` (Table 1 walk, resumable); ``… OUT --table2 --analyse-only``
(tables, figures and report from the store).
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from hybridshear.analysis.collision_fit import nu_star_elastic
from hybridshear.scene import Scene
from hybridshear.sweep import Store, run_sweep, scene_hash
from hybridshear.sweep.table import write_csv
from hybridshear.workflow.sheared_states import (PHI_FIT_MIN, chapman_enskog,
                                                 family_docs, fit_family)
from hybridshear.workflow.sheared_states import value as _get

#: seed 001 Table 1: φ_max without overlaps (the transcription's smooth "0.90, 0.63" and
#: "0.50, 0.56" rows are e_n = 0.98 and 0.60: the table lists the same e_n for both kinds)
PAPER_T1 = {(0.98, 1.0): 0.60, (0.95, 1.0): 0.594, (0.90, 1.0): 0.586, (0.80, 1.0): 0.574,
            (0.70, 1.0): 0.572, (0.60, 1.0): 0.564, (0.90, 0.90): 0.572, (0.80, 0.80): 0.572,
            (0.98, -1.0): 0.63, (0.95, -1.0): 0.62, (0.90, -1.0): 0.60, (0.80, -1.0): 0.60,
            (0.70, -1.0): 0.57, (0.60, -1.0): 0.56}
#: seed 001 Table 2: (φ_ad, a, ν0*, average error)
PAPER_T2 = {(0.98, 1.0): (0.612, 0.98, 11.69, 4.17e-6), (0.95, 1.0): (0.604, 1.11, 8.510, 1.22e-4),
            (0.90, 1.0): (0.593, 1.09, 10.14, 9.97e-5), (0.80, 1.0): (0.585, 1.32, 6.590, 1.88e-4),
            (0.70, 1.0): (0.583, 1.59, 4.699, 2.83e-5), (0.60, 1.0): (0.581, 1.46, 9.790, 4.92e-4),
            (0.90, 0.90): (0.589, 1.23, 7.185, 4.75e-4), (0.80, 0.80): (0.585, 2.36, 0.778, 1.42e-3),
            (0.98, -1.0): (0.629, 1.00, 10.78, 2.24e-4), (0.95, -1.0): (0.622, 1.01, 10.91, 1.94e-5),
            (0.90, -1.0): (0.620, 1.15, 8.475, 3.81e-5), (0.80, -1.0): (0.614, 1.30, 6.411, 4.20e-5),
            (0.70, -1.0): (0.601, 1.25, 7.101, 1.59e-5), (0.60, -1.0): (0.595, 1.39, 5.575, 2.88e-5)}
E_N = (0.98, 0.95, 0.90, 0.80, 0.70, 0.60)
#: (e_n, e_t) of every family: smooth, rough e_t = 1, rough e_t = e_n
FAMILIES = ([(a, -1.0) for a in E_N] + [(a, 1.0) for a in E_N] + [(0.90, 0.90), (0.80, 0.80)])
#: the Table 2 sweep of the speed target: smooth and rough e_t = 1
TABLE2_FAMILIES = [(a, -1.0) for a in E_N] + [(a, 1.0) for a in E_N]
ORDER_E_N = (0.98, 0.95, 0.90, 0.80)
ORDER_N = (256, 500, 1372)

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


def table2_scenes(pr: dict) -> list[Scene]:
    """The Table 2 sweep of the speed target: smooth and rough e_t = 1 at every e_n, φ = 0.40 to
    the paper's φ_max (Table 1) in steps of 0.01, N = 500; the dense points (the eq. 3.25 fit)
    first, so that an interrupted sweep already has the fit."""
    run = dict(equilibrate=pr["equilibrate"], produce=pr["produce"], n_blocks=pr["n_blocks"])
    out = []
    for (a, t) in TABLE2_FAMILIES:
        top = math.floor(PAPER_T1[(a, t)] * 100 + 1e-6) / 100
        out += [Scene(phi=p, e_n=a, e_t=t, n_particles=500, **run)
                for p in pr["phi"] if p <= top + 1e-9]
    return sorted(out, key=lambda s: -s.phi)


#: Table 1 past the paper: steps in φ beyond the paper's φ_max, up to this φ
PHI_T1_STEP = 0.005
PHI_T1_TOP = 0.635   # φ < 0.64 (random close packing) is the scene's own bound
#: e_t = e_n families (absent from the Table 2 sweep): φ run first (the eq. 3.25 fit range)
PHI_FIT_FIRST = [0.57, 0.56, 0.55, 0.54, 0.53, 0.52]


def table1_grid(e_n: float, e_t: float, pr: dict) -> list[float]:
    """φ of one family for Table 1: the protocol grid (steps of 0.01) up to the paper's φ_max, then
    steps of :data:`PHI_T1_STEP` up to :data:`PHI_T1_TOP`."""
    top = math.floor(PAPER_T1[(e_n, e_t)] * 100 + 1e-6) / 100
    low = [p for p in pr["phi"] if p <= top + 1e-9]
    k = 1
    up = []
    while round(top + k * PHI_T1_STEP, 3) <= PHI_T1_TOP + 1e-9:
        up.append(round(top + k * PHI_T1_STEP, 3))
        k += 1
    return low + up


def _scene(phi: float, e_n: float, e_t: float, pr: dict, n: int = 500) -> Scene:
    return Scene(phi=phi, e_n=e_n, e_t=e_t, n_particles=n, equilibrate=pr["equilibrate"],
                 produce=pr["produce"], n_blocks=pr["n_blocks"])


def table1_scenes(pr: dict) -> list[Scene]:
    """Every Table 1 grid point of every family (N = 500)."""
    return [_scene(p, a, t, pr) for (a, t) in FAMILIES for p in table1_grid(a, t, pr)]


def _stops(doc: dict) -> str | None:
    """Why a family's walk up in φ stops at this document (None: go on): the first check of the
    current catalogue it fails, or ``failed`` for a broken run."""
    from hybridshear.sweep.verdict import verdict_of
    return verdict_of(doc, rejudge=True)["first_failure"]


def table1_next(store: Store, pr: dict) -> list[Scene]:
    """The Table 1 points still to run, most informative first.

    A family's walk up in φ ends at its lowest stored point that fails (:func:`_stops`): only
    points below it are still to run.  Order: the families take turns (one point each per round,
    in :data:`FAMILIES` order); within a family the e_t = e_n fit range (:data:`PHI_FIT_FIRST`)
    first, then upwards from the paper's φ_max, the e_t = e_n points below the fit range (figures
    only) after every other point.
    """
    ranked: list[tuple[int, int, Scene]] = []
    for fi, (a, t) in enumerate(FAMILIES):
        grid = table1_grid(a, t, pr)
        docs = {p: store.read(scene_hash(_scene(p, a, t, pr).to_dict())) for p in grid}
        stop = min((p for p, d in docs.items() if d is not None and _stops(d)), default=math.inf)
        if t in (-1.0, 1.0):
            first, tail = [], []
        else:
            first = [p for p in PHI_FIT_FIRST if p in grid]
            tail = [p for p in grid if p < min(first) - 1e-9]
        walk = [p for p in grid if p not in first and p not in tail]
        if t in (-1.0, 1.0):   # the Table 2 sweep ran the grid up to the paper's φ_max
            walk = [p for p in walk if p > math.floor(PAPER_T1[(a, t)] * 100 + 1e-6) / 100
                    + 1e-9]
        queue = [p for p in first + walk if docs[p] is None and p < stop - 1e-9]
        done = sum(1 for p in first + walk if docs[p] is not None)  # turns the family has had
        ranked += [(done + k, fi, _scene(p, a, t, pr)) for k, p in enumerate(queue)]
        ranked += [(1000 + k, fi, _scene(p, a, t, pr)) for k, p in enumerate(tail)
                   if docs[p] is None and p < stop - 1e-9]
    ranked.sort(key=lambda r: (r[0], r[1]))
    return [r[2] for r in ranked]


def run_table1(store_dir: Path, pr: dict, *, until: float | None = None,
               per_call: int = 1) -> None:
    """Walk Table 1 past the paper's φ_max through the sweep store, one worker, point by point
    (:func:`table1_next` again after each point), until nothing is left or the clock passes
    ``until`` (seconds since the epoch; the point running then finishes).  Resumable: a rerun
    skips stored points and resumes an interrupted one from its checkpoint."""
    from distributed import Client
    from hybridshear.sweep.runner import start_local_cluster
    store = Store(store_dir)
    cluster = start_local_cluster(1)
    client = Client(cluster)
    try:
        while True:
            if until is not None and time.time() > until:
                print("table1: stopped at the deadline", file=sys.stderr)
                break
            todo = table1_next(store, pr)
            if not todo:
                print("table1: every family walked to its first failure (or φ = 0.635)",
                      file=sys.stderr)
                break
            batch = todo[:per_call]
            t0 = time.time()
            rep = run_sweep(batch, store.root, client=client, progress=False)
            for sc in batch:
                d = store.read(scene_hash(sc.to_dict())) or {}
                why = _stops(d) if d else "missing"
                print(f"table1: φ={sc.phi:g} e_n={sc.e_n:g} e_t={sc.e_t:g}: {d.get('status')} "
                      f"cpu {d.get('cost', {}).get('cpu_s', 0):.0f} s, wall "
                      f"{time.time() - t0:.0f} s, Q6 {d.get('observables', {}).get('Q6', 0):.3f}"
                      f"{'; stops: ' + why if why else ''}; {len(todo) - len(batch)} left",
                      file=sys.stderr, flush=True)
            del rep
    finally:
        client.close()
        cluster.close()


def scenes_of(pr: dict) -> tuple[list[Scene], list[Scene]]:
    """The main sweep (N = 500, every family and φ) and the extra order-parameter points."""
    run = dict(equilibrate=pr["equilibrate"], produce=pr["produce"], n_blocks=pr["n_blocks"])
    main = [Scene(phi=p, e_n=a, e_t=t, n_particles=500, **run)
            for (a, t) in FAMILIES for p in pr["phi"]]
    extra = [Scene(phi=p, e_n=a, e_t=-1.0, n_particles=n, **run)
             for n in ORDER_N if n != 500 for a in pr["order_e_n"] for p in pr["phi_order"]]
    return main, extra


# ------------------------------------------------------------------------------ the figures
def _label(e_n: float, e_t: float) -> str:
    return f"e_n={e_n:g}, e_t={e_t:g}"


def _families_plot(path: Path, fams: dict, key, ylabel: str, title: str, *, theory=None,
                   logy: bool = False, fits: dict | None = None) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, kind in zip(axes, ("smooth", "rough")):
        for i, ((e_n, e_t), docs) in enumerate(fams.items()):
            if (e_t == -1.0) != (kind == "smooth"):
                continue
            ok = [(phi, d) for phi, d in docs if d["status"] == "ok"]
            if not ok:
                continue
            color = f"C{i % 10}"
            x = np.array([phi for phi, _ in ok])
            ys = np.array([key(d) for _, d in ok])
            y, e = ys[:, 0], ys[:, 1]
            ax.errorbar(x, y, yerr=e, fmt="o", ms=4, color=color, label=_label(e_n, e_t))
            if theory is not None:
                th = np.array([theory(d) for _, d in ok])
                if np.isfinite(th).any():
                    ax.plot(x, th, "s", mfc="none", color=color, ms=5)
            if fits and fits.get((e_n, e_t)):
                f = fits[(e_n, e_t)]
                xx = np.linspace(PHI_FIT_MIN, min(f["phi_ad"] - 1e-3, 0.64), 100)
                ax.plot(xx, (f["phi_ad"] - xx) ** f["a"] / f["nu0"], "-", color=color, lw=1)
        if fits is not None:
            xx = np.linspace(0.49, 0.635, 100)
            ax.plot(xx, 1.0 / nu_star_elastic(xx), "k--", lw=1, label="elastic (Torquato)")
        ax.set_title(f"{kind} spheres")
        ax.set_xlabel("φ")
        if logy:
            ax.set_yscale("log")
        ax.legend(fontsize=7)
    axes[0].set_ylabel(ylabel)
    fig.suptitle(title + ("   (open squares: kinetic theory)" if theory else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _order_plot(path: Path, store: Store, scenes: list[Scene], fams, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    markers = {256: "o", 500: "s", 1372: "^"}
    for i, (e_n, e_t, n) in enumerate(fams):
        docs = [(phi, d) for phi, d in family_docs(store, scenes, e_n, e_t, n)
                if d["status"] == "ok"]
        if not docs:
            continue
        x = [phi for phi, _ in docs]
        for ax, key in zip(axes, ("Q6", "q6")):
            ys = np.array([_get(d, key) for _, d in docs])
            ax.errorbar(x, ys[:, 0], yerr=ys[:, 1], fmt=markers.get(n, "o") + "-", ms=4, lw=0.8,
                        color=f"C{ORDER_E_N.index(e_n) if e_n in ORDER_E_N else i}",
                        mfc="none" if n == 256 else None,
                        label=f"{_label(e_n, e_t)}, N={n}")
    for ax, key in zip(axes, ("Q6 (eq. 3.3)", "q6 (eq. 3.2)")):
        ax.set_xlabel("φ")
        ax.set_ylabel(key)
        ax.legend(fontsize=6, ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------ main
def _f(v, fmt="{:.3f}") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def judged(doc: dict) -> dict:
    """A copy of a stored document with the verdict of the current checks (status, checks,
    reason): stored documents were judged by the catalogue of their day."""
    from hybridshear.sweep.verdict import verdict_of
    v = verdict_of(doc, rejudge=True)
    d = dict(doc)
    d.update(status=v["status"], checks=v["checks"], reason=v["reason"],
             first_failure=v["first_failure"], failed_checks=v["failed_checks"])
    return d


def table1_row(key: tuple[float, float], docs: list, grid: list[float] | None = None) -> dict:
    """Seed 001 Table 1 from the checks: walking up in φ, φ_max is the last φ before the first
    point whose verdict is not ok, ``first_failure`` the first check that point fails.
    ``complete`` says whether the walk reached that failure (or the grid's top, 0.635); an
    incomplete family has φ_max only as a lower bound.  ``excluded`` lists the φ (≥ 0.52) the
    checks reject, with their failing checks."""
    best, first, at, bad = math.nan, None, None, []
    excluded = [f"{phi:g}:{'+'.join(d['failed_checks']) or d['status']}" for phi, d in docs
                if d["status"] != "ok" and phi >= PHI_FIT_MIN - 1e-9]
    for phi, d in docs:
        if d["status"] != "ok":
            first, at, bad = d["first_failure"], phi, d["failed_checks"]
            break
        best = phi
    top = max((phi for phi, _ in docs), default=math.nan)
    have = {round(phi, 3) for phi, _ in docs}
    below = at if at is not None else top
    missing = [p for p in (grid or []) if p < below - 1e-9 and round(p, 3) not in have]
    complete = (first is not None or top >= PHI_T1_TOP - 1e-9) and not missing
    if missing and first is not None:
        best = math.nan
        first = f"{first} (at φ = {at:g}; {len(missing)} grid points below not run yet)"
    if first is None:
        first = (f"none up to {PHI_T1_TOP:g}" if complete else "not run yet" if not docs else
                 f"not reached: all ok up to {top:g} (walk unfinished)")
    return {"phi_max": best, "first_failure": first, "phi_first_failure": at,
            "failed_checks": " ".join(bad), "grid_top": top, "complete": complete,
            "excluded": excluded}


def _committed_table2(path: Path) -> dict:
    """The Table 2 fit as it was before the checks excluded points (for before/after): the
    ``*_before`` columns of an already refitted ``path``, else its fit columns."""
    out: dict = {}
    if not path.is_file():
        return out
    with path.open() as fh:
        for r in csv.DictReader(fh):
            sfx = "_before" if "phi_ad_before" in r else ""
            vals = [r.get(c + sfx) for c in ("phi_ad", "a", "nu0", "n_points")]
            out[(float(r["e_n"]), float(r["e_t"]))] = {
                n: (float(v) if v not in (None, "") else None)
                for n, v in zip(("phi_ad", "a", "nu0", "n_points"), vals)}
    return out


def analyse(out: Path, store: Store, main: list[Scene], extra: list[Scene], pr: dict,
            sweep_wall: float, workers: int, quick: bool) -> str:
    fams = {(a, t): [(phi, judged(d)) for phi, d in family_docs(store, main, a, t)]
            for (a, t) in FAMILIES}
    stab = {k: table1_row(k, v, table1_grid(*k, pr)) for k, v in fams.items()}
    fits = {k: fit_family(fams[k], stab[k]["phi_max"]) if math.isfinite(stab[k]["phi_max"])
            else None for k in FAMILIES}
    before = _committed_table2(out / "table2.csv")

    with open(out / "table1.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        cols = ["phi_max", "first_failure", "phi_first_failure", "failed_checks", "grid_top",
                "complete"]
        w.writerow(["e_n", "e_t", "phi_max_paper", *cols])
        for k in FAMILIES:
            w.writerow([k[0], k[1], PAPER_T1[k], *(stab[k][c] for c in cols)])
    with open(out / "table2.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["e_n", "e_t", "phi_ad_paper", "a_paper", "nu0_paper", "avg_error_paper",
                    "phi_ad", "a", "nu0", "avg_error", "n_points", "phi_fit_max", "excluded",
                    "phi_ad_before", "a_before", "nu0_before", "n_points_before"])
        for k in FAMILIES:
            f = fits[k] or {}
            b = before.get(k, {})
            w.writerow([k[0], k[1], *PAPER_T2[k], f.get("phi_ad"), f.get("a"), f.get("nu0"),
                        f.get("average_error"), f.get("n_points", 0), stab[k]["phi_max"],
                        " ".join(stab[k]["excluded"]), b.get("phi_ad"), b.get("a"),
                        b.get("nu0"), b.get("n_points")])
    write_csv(store.root, out / "points.csv")

    _families_plot(out / "fig15_temperature.png", fams, lambda d: _get(d, "T"), "T/(γ̇d)²",
                   "Fig. 15: translational temperature")
    _families_plot(out / "fig17_nu.png", fams, lambda d: _get(d, "nu"), "ν/γ̇ (per d³)",
                   "Fig. 17: collision frequency per unit volume", logy=True)
    _families_plot(out / "fig18_nu_star.png", fams, lambda d: _get(d, "nu_star"), "ν*",
                   "Fig. 18: scaled collision frequency ν* = ν/(φ²√T)", logy=True)

    def inv(d):
        v, e = _get(d, "nu_star")
        return 1.0 / v, e / v ** 2
    _families_plot(out / "fig19_inv_nu_star.png", fams, inv, "1/ν*",
                   "Fig. 19: 1/ν* with the eq. 3.25 fits (lines)", fits=fits)

    def ratio(key):
        def f(d):
            v, e = _get(d, key)
            nu, enu = _get(d, "nu")
            r = v / nu
            return r, abs(r) * math.hypot(e / v if v else 0.0, enu / nu)
        return f
    _families_plot(out / "fig20_p_over_nu.png", fams, ratio("pressure"), "p/ν",
                   "Fig. 20: pressure / collision frequency",
                   theory=lambda d: chapman_enskog(d)["p_over_nu"])
    _families_plot(out / "fig21_shear_over_nu.png", fams, ratio("shear_stress"), "−σ_xy/ν",
                   "Fig. 21: shear stress / collision frequency",
                   theory=lambda d: chapman_enskog(d)["shear_over_nu"])

    def diss(d):
        v, e = _get(d, "dissipation")
        nu, _ = _get(d, "nu")
        T, _ = _get(d, "T")
        return v / (nu * T), e / (nu * T)
    _families_plot(out / "fig22_dissipation.png", fams, diss, "D/(νT)",
                   "Fig. 22: dissipation / (ν T)",
                   theory=lambda d: chapman_enskog(d)["dissipation_over_nuT"])
    allsc = main + extra
    _order_plot(out / "fig03_order_smooth.png", store, allsc,
                [(a, -1.0, n) for n in ORDER_N for a in pr["order_e_n"]],
                "Fig. 3: order parameters, smooth spheres (open: N=256, squares: 500, "
                "triangles: 1372)")
    _order_plot(out / "fig04_order_rough.png", store, allsc,
                [(a, 1.0, 500) for a in ORDER_E_N] + [(0.9, 0.9, 500), (0.8, 0.8, 500)],
                "Fig. 4: order parameters, rough spheres, N = 500")

    # cost: measured collisions per CPU second (the machine is shared, so wall time per point
    # overstates the cost) → the full-protocol Table 2 sweep on `workers` otherwise idle cores
    rates, wall_sum, cpu = [], 0.0, 0.0
    for sc in allsc:
        d = store.read(scene_hash(sc.to_dict()))
        if d is None or not d["cost"].get("cpu_s"):
            continue
        if sc.n_particles == 500:
            rates.append(d["cost"]["collisions"] / d["cost"]["cpu_s"])
        cpu += d["cost"]["cpu_s"]
        wall_sum += d["cost"].get("wall_s", 0.0)
    rate = float(np.median(rates)) if rates else math.nan
    lines = [f"# Kumaran (2009) by hybridshear EDMD — {'quick' if quick else 'paper'} protocol", "",
             f"N = 500 (order parameters also 256, 1372), FCC start, {pr['equilibrate']:g} + "
             f"{pr['produce']:g} collisions per particle, {pr['n_blocks']} blocks; errors are "
             "block standard errors.", "",
             f"Store: {len(allsc)} scenes analysed (engine wall time summed over points "
             f"{wall_sum:.0f} s, CPU time {cpu:.0f} s; the machine was shared); median "
             f"{rate:.3g} collisions per CPU second at N = 500.", "",
             "Every document is judged with the current checks (hybridshear.checks; stored "
             "documents carry the verdict of their day).", "",
             "## Table 1: largest φ before the first point the checks reject", "",
             f"Grid: steps of 0.01 up to the paper's φ_max, then {PHI_T1_STEP:g} up to "
             f"{PHI_T1_TOP:g}; the walk of a family stops at its first failing point "
             "(`python workflows/kumaran2009.py OUT --table1`, resumable).  An incomplete family "
             "(walk unfinished) has φ_max only as a lower bound.", "",
             "| e_n | e_t | paper φ_max | ours φ_max | first failure | at φ | failing checks | "
             "complete |", "|---|---|---|---|---|---|---|---|"]
    for k in FAMILIES:
        s = stab[k]
        at = s["phi_first_failure"]
        lines.append(f"| {k[0]:g} | {k[1]:g} | {PAPER_T1[k]:g} | {_f(s['phi_max'], '{:g}')} | "
                     f"{s['first_failure']} | {'' if at is None else f'{at:g}'} | "
                     f"{s['failed_checks']} | {'yes' if s['complete'] else 'no'} |")
    lines += ["", "## Table 2: eq. 3.25 fit of ν*(φ) over the points the checks pass, "
              "0.52 ≤ φ ≤ our φ_max", "",
              "before: the fit of the committed table2.csv (stored status, φ ≤ φ_max,rand of "
              "Q6 < 0.1).", "",
              "| e_n | e_t | paper φ_ad | before φ_ad | ours φ_ad | paper a | before a | ours a | "
              "paper ν0* | before ν0* | ours ν0* | ours avg. error | points | excluded (φ:checks) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for k in FAMILIES:
        p = PAPER_T2[k]
        f = fits[k] or {}
        b = before.get(k, {})
        lines.append(f"| {k[0]:g} | {k[1]:g} | {p[0]:.3f} | {_f(b.get('phi_ad'))} | "
                     f"{_f(f.get('phi_ad'))} | {p[1]:.2f} | {_f(b.get('a'), '{:.2f}')} | "
                     f"{_f(f.get('a'), '{:.2f}')} | {p[2]:.3g} | {_f(b.get('nu0'), '{:.3g}')} | "
                     f"{_f(f.get('nu0'), '{:.3g}')} | {_f(f.get('average_error'), '{:.2e}')} | "
                     f"{f.get('n_points', 0)} | {' '.join(stab[k]['excluded']) or '—'} |")
    lines += ["", "The ordering check's random-state level of Q6 (hybridshear.checks.random_level) "
              "is measured on sheared states certified disordered: q6_null.md "
              "(`python tools/q6_null.py --summary --out OUT/q6_null.csv --store OUT/store`)."]
    lines += ["", "## Figures", "",
              "fig15_temperature.png, fig17_nu.png, fig18_nu_star.png, fig19_inv_nu_star.png, "
              "fig20_p_over_nu.png, fig21_shear_over_nu.png, fig22_dissipation.png, "
              "fig03_order_smooth.png, fig04_order_rough.png.", "",
              "Theory in Figs 20–22: χ from the measured ν (eq. 3.21); Enskog p = nT[1 + 2(1+e_n)φχ]; "
              "elastic Enskog viscosity (first Sonine) for −σ_xy; D = ν(1 − e_n²)T for Gaussian "
              "colliding pairs.", ""]
    # a few state points in numbers
    lines += ["## Selected points (N = 500)", "",
              "| e_n | e_t | φ | T | ν* | p/ν | theory p/ν | −σ_xy/ν | theory | D/(νT) | theory | Q6 |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for k in ((0.9, -1.0), (0.9, 1.0), (0.7, -1.0)):
        for phi, d in fams[k]:
            if d["status"] != "ok" or phi not in (0.4, 0.5, 0.55, 0.57):
                continue
            ce = chapman_enskog(d)
            T = _get(d, "T")
            nu = _get(d, "nu")[0]
            lines.append(
                f"| {k[0]:g} | {k[1]:g} | {phi:.2f} | {T[0]:.4f} ± {T[1]:.4f} | "
                f"{_get(d, 'nu_star')[0]:.1f} | {_get(d, 'pressure')[0] / nu:.4f} | "
                f"{ce['p_over_nu']:.4f} | {_get(d, 'shear_stress')[0] / nu:.4f} | "
                f"{ce['shear_over_nu']:.4f} | {_get(d, 'dissipation')[0] / (nu * T[0]):.4f} | "
                f"{_f(ce['dissipation_over_nuT'], '{:.4f}')} | {_get(d, 'Q6')[0]:.3f} |")
    text = "\n".join(lines) + "\n"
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
                    help="walk Table 1 past the paper's φ_max (steps of 0.005 to 0.64), the "
                         "e_t = e_n families too, one worker, most informative point first")
    ap.add_argument("--until", default=None,
                    help="with --table1: start no new point after this local time (HH:MM)")
    ns = ap.parse_args(argv)
    out = ns.out
    out.mkdir(parents=True, exist_ok=True)
    pr = protocol(ns.quick)
    if ns.table1:
        until = None
        if ns.until:
            hh, mm = (int(x) for x in ns.until.split(":"))
            now = time.localtime()
            until = time.mktime((now.tm_year, now.tm_mon, now.tm_mday, hh, mm, 0, 0, 0, -1))
        run_table1(out / "store", pr, until=until)
        return 0
    main_sc, extra = scenes_of(pr)
    if ns.table2:
        main_sc, extra = table2_scenes(pr), []
    store = Store(out / "store")
    t0 = time.perf_counter()
    workers = ns.workers or 0
    if not ns.analyse_only:
        rep = run_sweep(main_sc + extra, store.root, scheduler=ns.scheduler, n_workers=ns.workers,
                        progress=True)
        print(rep.line(), file=sys.stderr)
        workers = rep.workers or workers
    from hybridshear.sweep.runner import default_workers
    workers = workers or default_workers()
    wall = time.perf_counter() - t0
    seen = {scene_hash(sc.to_dict()) for sc in main_sc}
    main_sc = main_sc + [sc for sc in table1_scenes(pr) if scene_hash(sc.to_dict()) not in seen]
    text = analyse(out, store, main_sc, extra, pr, wall, workers, ns.quick)
    print(text)
    print(f"wrote {out}/report.md, table1.csv, table2.csv, points.csv and the fig*.png",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
