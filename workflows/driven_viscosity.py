#!/usr/bin/env python
"""Seed 000 results from the Enskog DSMC and the Sonine theory: PNG + CSV into an output folder.

* ``eta_star.csv``, ``eta_phi.png``: η*(φ) at α = 0.9, 0.8 (and 0.7 in the CSV) for the ``antidrag``
  (driven USF) and ``bgk`` (retouched, η_NS) problems: theory lines, DSMC points ± standard error.
* ``eta_ratio.png``: η*/η*(1) for the total, kinetic and collisional parts, with the thresholds φ0.
* ``thresholds.csv``: φ0 of the theory and from the DSMC points (root of a local quadratic fit of
  η*_DSMC(α, φ)/η*_DSMC(1, φ) − 1, its error from resampling the points within their errors).
* ``eta_k_lambda.png``, ``series_*.csv``: η*^k (and η*) against λ/l0 for φ = 0.2, α = 0.8.
* ``r_x.png``, ``marginal_*.csv``: R_x^even, R_x^odd against the Maxwellian (1 and ξ_x) and Sonine.

The DSMC points (:func:`points_of`) run through the sweep store ``OUT/store``
(:func:`hybridshear.sweep.run_sweep`, ``--workers``; a rerun skips finished points).  The two
time-series runs keep every row (a result document keeps about 200), so they are cached apart, in
``OUT/series_<drive>.json``.  ``--quick`` uses small N and few points (a smoke test of the whole
chain, not a measurement).

Usage: ``python workflows/driven_viscosity.py OUT [--quick] [--n-particles N] [--workers N]``
"""
from __future__ import annotations

import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from hybridshear.dsmc.scene import DSMCScene, default_window
from hybridshear.dsmc.simulation import DSMCSimulation
from hybridshear.dsmc.thresholds import ratio_with_error, threshold_from_ratios
from hybridshear.io.rows import write_rows
from hybridshear.sweep import run_sweep
from hybridshear.workflow.protocol import stored, workflow_arguments
from hybridshear.theory import eta0_star, eta_star, thresholds
from hybridshear.theory.distribution import r_even as sonine_r_even

DRIVES = ("antidrag", "bgk")
PARTS = ("total", "kinetic", "collisional")
PHI_ZERO = 1e-4  # φ = 0 (Boltzmann limit) is run at φ = 10⁻⁴


def window(phi: float) -> dict:
    """The φ-dependent λ/l0 window of :func:`hybridshear.dsmc.scene.default_window`."""
    return default_window(phi)


def scene_of(drive: str, alpha: float, phi: float, n: int, seed: int) -> DSMCScene:
    """One DSMC point (φ = 0 is run at :data:`PHI_ZERO`); α = 1 is the undriven elastic
    Naitoh–Ono transient."""
    p = max(phi, PHI_ZERO)
    return DSMCScene(phi=p, e_n=alpha, drive=("none" if alpha == 1.0 else drive), n_particles=n,
                     seed=seed, **window(p))


def grids(quick: bool) -> tuple[tuple, tuple, tuple]:
    """(α values, the check φ grid, the dense φ grid of the thresholds at α = 0.9, 0.8)."""
    if quick:
        return (0.9, 0.8), (0.0, 0.1, 0.2, 0.3), (0.0, 0.1, 0.2, 0.3)
    return ((0.9, 0.8, 0.7), (0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
            (0.0, 0.025, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5))


def points_of(quick: bool, n: int, seed: int) -> dict[tuple, DSMCScene]:
    """(drive, α, φ) → scene of every DSMC point, seeds ``seed + 1``, ``seed + 2``, … in order:
    the elastic reference on the dense grid, then each drive and α (the dense grid at α = 0.9,
    0.8, which the threshold analysis needs; α = 0.7 the check grid)."""
    alphas, phis, phis_full = grids(quick)
    keys = [("elastic", 1.0, phi) for phi in phis_full]
    keys += [(drive, alpha, phi) for drive in DRIVES for alpha in alphas
             for phi in (phis_full if alpha in (0.9, 0.8) else phis)]
    return {k: scene_of(*k, n, seed + i) for i, k in enumerate(keys, start=1)}


def _say(key: tuple, doc: dict) -> None:
    drive, alpha, phi = key
    o, e = doc["observables"], doc["errors"]
    th = eta_star(alpha, max(phi, PHI_ZERO), drive if alpha < 1 else "antidrag").total
    print(f"  {drive:8s} alpha={alpha:.2f} phi={phi:.3f}: eta* = {o['eta_star']:.4f} ± "
          f"{e['eta_star']:.4f} (theory {th:.4f}, {o['eta_star'] / th - 1:+.2%})  "
          f"[{doc['cost']['cpu_s']:.0f} CPU s]", flush=True)


def eta_of(doc: dict) -> dict:
    o, e = doc["observables"], doc["errors"]
    return {"total": (o["eta_star"], e["eta_star"]),
            "kinetic": (o["eta_star_kinetic"], e["eta_star_kinetic"]),
            "collisional": (o["eta_star_collisional"], e["eta_star_collisional"])}


def _flags(ap) -> None:
    ap.add_argument("--n-particles", type=int, default=None)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--workers", type=int, default=None,
                    help="Dask workers of the sweep (default: one per core)")


def main(argv=None) -> int:
    ns, store = workflow_arguments(__doc__, argv, "small N, few points (smoke test)",
                                   configure=_flags)
    out: Path = ns.out
    n = ns.n_particles or (4000 if ns.quick else 50_000)
    alphas, phis, phis_full = grids(ns.quick)
    t_start = time.time()

    # --- the points -----------------------------------------------------------------------
    print(f"DSMC points, N = {n}", flush=True)
    pts = points_of(ns.quick, n, ns.seed)
    print(run_sweep(list(pts.values()), store.root, n_workers=ns.workers).line(),
          file=sys.stderr)
    docs: dict[tuple, dict] = {k: stored(store, sc) for k, sc in pts.items()}
    for k, doc in docs.items():
        _say(k, doc)

    # --- η* table ---------------------------------------------------------------------------
    rows = []
    for (drive, alpha, phi), doc in sorted(docs.items(), key=lambda kv: (kv[0][0], -kv[0][1],
                                                                          kv[0][2])):
        p = max(phi, PHI_ZERO)
        th = eta_star(alpha, p, drive if drive in DRIVES else "antidrag")
        ed = eta_of(doc)
        row = {"drive": drive, "alpha": alpha, "phi": phi, "phi_run": p,
               "collisions_per_particle": doc["diagnostics"]["collisions_per_particle"][0],
               "a_star_window": doc["observables"]["a_star"]}
        for part in PARTS:
            v, e = ed[part]
            t = getattr(th, part)
            row[f"dsmc_{part}"], row[f"err_{part}"], row[f"theory_{part}"] = v, e, t
            row[f"dev_{part}"] = v / t - 1.0 if t else math.nan
            row[f"sigmas_{part}"] = (v - t) / e if e else math.nan
        rows.append(row)
    write_rows(out / "eta_star.csv", rows)

    # --- thresholds -------------------------------------------------------------------------
    rng = np.random.default_rng(ns.seed)
    trows = []
    for drive in DRIVES:
        for alpha in alphas:
            grid = [phi for phi in (phis_full if alpha in (0.9, 0.8) else phis)
                    if (drive, alpha, phi) in docs and ("elastic", 1.0, phi) in docs]
            th = thresholds(alpha, drive)
            for part in PARTS:
                use = [phi for phi in grid if not (part == "collisional" and phi == 0.0)]
                rr = [ratio_with_error(eta_of(docs[(drive, alpha, phi)])[part],
                                       eta_of(docs[("elastic", 1.0, phi)])[part]) for phi in use]
                r0, e0 = threshold_from_ratios([max(p, PHI_ZERO) for p in use], [r[0] for r in rr],
                                        [r[1] for r in rr], rng)
                trows.append({"drive": drive, "alpha": alpha, "part": part,
                              "theory_phi0": th[part], "dsmc_phi0": r0, "dsmc_err": e0,
                              "ratios": ";".join(f"{p}:{r[0]:.4f}±{r[1]:.4f}"
                                                 for p, r in zip(use, rr))})
    write_rows(out / "thresholds.csv", trows, "{:.4f}", none="none")

    # --- time series and marginals at φ = 0.2, α = 0.8 ----------------------------------------
    series = {}
    marg = {}
    for drive in DRIVES:
        path = out / f"series_{drive}.json"
        if path.exists():
            d = json.loads(path.read_text())
            series[drive], marg[drive] = d["series"], d["marginal"]
            continue
        scene = DSMCScene(phi=0.2, e_n=0.8, drive=drive, n_particles=(n if ns.quick else 100_000),
                          lambda_start=0.4, lambda_window=0.04, lambda_end=0.02, seed=ns.seed + 7)
        sim = DSMCSimulation(scene).run(progress=sys.stderr.isatty())
        ts = {k: v.tolist() for k, v in sim.replicas[0].time_series.items()}
        mg = {k: np.asarray(v).tolist() for k, v in sim.marginal.items()}
        series[drive], marg[drive] = ts, mg
        path.write_text(json.dumps({"series": ts, "marginal": mg}))
        with open(out / f"series_{drive}.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(ts))
            w.writerows(zip(*ts.values()))
        with open(out / f"marginal_{drive}.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            keys = ["xi", "phi_x", "even", "odd", "mb", "R_even", "R_odd"]
            w.writerow(keys + ["sonine_R_even"])
            for row in zip(*(mg[k] for k in keys), sonine_r_even(mg["xi"], 0.8)):
                w.writerow(row)

    plot(out, docs, alphas, phis_full, trows, series, marg)
    print(f"done in {time.time() - t_start:.0f} s; wrote {out}/eta_star.csv, thresholds.csv, *.png")
    return 0


def plot(out, docs, alphas, phis_full, trows, series, marg) -> None:
    """The four figures (module docstring)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _eta_phi(plt, out, docs, alphas)
    _eta_ratio(plt, out, docs, alphas, phis_full, trows)
    _eta_k_lambda(plt, out, series)
    _r_x(plt, out, marg)


#: the φ grid of the theory lines and the colour of each α
GRID = np.linspace(1e-4, 0.5, 200)
COLORS = {0.9: "C0", 0.8: "C1", 0.7: "C2"}


def _eta_phi(plt, out, docs, alphas) -> None:
    """η*(φ) of both drives: theory lines, DSMC points."""
    grid, colors = GRID, COLORS
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, drive in zip(axes, DRIVES):
        ax.plot(grid, eta0_star(grid).total, "k-", lw=1, label="α = 1 (Enskog)")
        for alpha in (0.9, 0.8):
            if alpha not in alphas:
                continue
            ax.plot(grid, eta_star(alpha, grid, drive).total, "-", color=colors[alpha],
                    label=f"α = {alpha} theory")
            pts = sorted((phi, eta_of(d)["total"]) for (dr, a, phi), d in docs.items()
                         if dr == drive and a == alpha)
            ax.errorbar([p for p, _ in pts], [v[0] for _, v in pts], yerr=[v[1] for _, v in pts],
                        fmt="o", color=colors[alpha], ms=4, label=f"α = {alpha} DSMC")
        pts = sorted((phi, eta_of(d)["total"]) for (dr, a, phi), d in docs.items()
                     if dr == "elastic")
        ax.errorbar([p for p, _ in pts], [v[0] for _, v in pts], yerr=[v[1] for _, v in pts],
                    fmt="s", color="k", ms=3, mfc="none", label="α = 1 DSMC")
        ax.set_yscale("log")
        ax.set_xlabel("φ")
        ax.set_title({"antidrag": "driven USF (anti-drag): η*",
                      "bgk": "retouched (BGK-like): η_NS*"}[drive])
        ax.legend(fontsize=7)
    axes[0].set_ylabel("η* = ν0 η/(nT)")
    fig.tight_layout()
    fig.savefig(out / "eta_phi.png", dpi=130)
    plt.close(fig)


def _eta_ratio(plt, out, docs, alphas, phis_full, trows) -> None:
    """η*/η*(1) of every part with the thresholds φ0 (theory: dotted; DSMC: band)."""
    grid, colors = GRID, COLORS
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), sharex=True)
    for i, drive in enumerate(DRIVES):
        for j, part in enumerate(PARTS):
            ax = axes[i, j]
            ax.axhline(1.0, color="k", lw=0.7)
            for alpha in (0.9, 0.8):
                if alpha not in alphas:
                    continue
                ax.plot(grid, getattr(eta_star(alpha, grid, drive), part)
                        / getattr(eta0_star(grid), part), "-", color=colors[alpha],
                        label=f"α = {alpha} theory")
                pts = []
                for phi in phis_full:
                    if (drive, alpha, phi) in docs and ("elastic", 1.0, phi) in docs:
                        if part == "collisional" and phi == 0.0:
                            continue
                        pts.append((phi, ratio_with_error(eta_of(docs[(drive, alpha, phi)])[part],
                                                          eta_of(docs[("elastic", 1.0, phi)])[
                                                              part])))
                ax.errorbar([p for p, _ in pts], [r[0] for _, r in pts],
                            yerr=[r[1] for _, r in pts], fmt="o", color=colors[alpha], ms=4,
                            label=f"α = {alpha} DSMC")
                for t in trows:
                    if t["drive"] == drive and t["alpha"] == alpha and t["part"] == part:
                        if t["theory_phi0"]:
                            ax.axvline(t["theory_phi0"], color=colors[alpha], ls=":", lw=1)
                        if t["dsmc_phi0"]:
                            ax.axvspan(t["dsmc_phi0"] - (t["dsmc_err"] or 0),
                                       t["dsmc_phi0"] + (t["dsmc_err"] or 0),
                                       color=colors[alpha], alpha=0.15)
            ax.set_title(f"{drive}: {part}")
            ax.set_xlim(0, 0.5)
            if i == 1:
                ax.set_xlabel("φ")
            if j == 0:
                ax.set_ylabel("η*(α, φ)/η*(1, φ)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "eta_ratio.png", dpi=130)
    plt.close(fig)


def _eta_k_lambda(plt, out, series) -> None:
    """η*^k and η* against λ/l0 at φ = 0.2, α = 0.8 (bin means of the rows)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for drive, ls in zip(DRIVES, ("-", "--")):
        ts = series[drive]
        lam = np.asarray(ts["lambda_l0"])
        # bin means (80 bins in λ/l0): single rows are noisy, their signal P_xy/(nT) ∝ a*
        edges = np.linspace(lam.min(), lam.max(), 81)
        idx = np.clip(np.digitize(lam, edges) - 1, 0, 79)
        ok = np.bincount(idx, minlength=80) > 0
        cnt = np.bincount(idx, minlength=80)[ok]
        mid = (np.bincount(idx, lam, 80)[ok]) / cnt
        for key, col, lab in (("eta_star_kinetic", "C1", "η*^k"), ("eta_star", "C3", "η*")):
            y = np.bincount(idx, np.asarray(ts[key]), 80)[ok] / cnt
            ax.plot(mid, y, ls, color=col, lw=1, marker=".", ms=3, label=f"{drive}: {lab} DSMC")
        th = eta_star(0.8, 0.2, drive)
        ax.axhline(th.kinetic, color="C1", ls=ls, lw=1.5, alpha=0.5)
        ax.axhline(th.total, color="C3", ls=ls, lw=1.5, alpha=0.5)
    ax.set_xlabel("λ/l0")
    ax.set_ylabel("η*")
    ax.set_title("φ = 0.2, α = 0.8 (thick: theory)")
    ax.invert_xaxis()
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "eta_k_lambda.png", dpi=130)
    plt.close(fig)


def _r_x(plt, out, marg) -> None:
    """R_x^even, R_x^odd against the Maxwellian and the Sonine f0."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for drive, mk in zip(DRIVES, ("o", "s")):
        m = marg[drive]
        xi = np.asarray(m["xi"])
        pos = xi > 0
        axes[0].plot(xi[pos], np.asarray(m["R_even"])[pos], mk, ms=3, mfc="none",
                     label=f"{drive} DSMC")
        axes[1].plot(xi[pos], np.asarray(m["R_odd"])[pos], mk, ms=3, mfc="none",
                     label=f"{drive} DSMC")
    xs = np.linspace(0, 3, 100)
    axes[0].axhline(1.0, color="k", lw=0.8, label="Maxwellian")
    axes[0].plot(xs, sonine_r_even(xs, 0.8), "k--", lw=0.8, label="Sonine f0")
    axes[1].plot(xs, xs, "k-", lw=0.8, label="Maxwellian/Sonine: ξ_x")
    axes[0].set_ylabel("R_x^even")
    axes[1].set_ylabel("R_x^odd")
    for ax in axes:
        ax.set_xlabel("ξ_x = V_x/√(2T/m)")
        ax.legend(fontsize=7)
        ax.set_title("φ = 0.2, α = 0.8, λ/l0 ≤ 0.04")
    fig.tight_layout()
    fig.savefig(out / "r_x.png", dpi=130)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
