#!/usr/bin/env python
"""Time-step (and particle-number) bias of the Enskog DSMC steady undriven USF.

For α ∈ {0.9, 0.8} × φ ∈ {0.1, 0.3} the steady USF (γ̇ = 1) is run at δt ∈ {0.01, 0.02, 0.05, 0.1,
0.2} mean free times (N = 20 000), and at the default δt = 0.1 also with N = 2000, all
through the sweep store ``OUT/store`` (resumable).  The observables T, p, −P_xy (γ̇ = d = m = 1 units,
:func:`crosscheck.dsmc_usf_measured`'s definitions from the result document) are fitted as
X(δt) = X0 (1 + b1 δt) and X0 (1 + b2 δt²) (weighted least squares); the better fit (χ²) gives X0
and the bias at the default δt = 0.1.

The DSMC here is homogeneous: it stores velocities only and samples collision pairs from the whole
system with the Enskog χ and the Lees–Edwards shift σ a σ̂_y at contact, so there is no cell size
and no cell-size bias (spatial resolution enters only through N, the particle-number check).

Outputs: ``bias.csv`` (every run), ``fits.csv`` (X0, slopes, χ² of both fits), ``bias.png``,
``bias.json`` (the bias at the default settings in units of the statistical error, for the atlas's
error budget).

Usage: ``python workflows/dsmc_bias.py OUT [--quick]``
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from hybridshear.dsmc.scene import DSMCScene
from hybridshear.io.atomic import write_text_atomic
from hybridshear.io.rows import write_rows
from hybridshear.workflow.protocol import run_in_store, workflow_arguments

ALPHAS = (0.9, 0.8)
PHIS = (0.1, 0.3)
DTS = (0.01, 0.02, 0.05, 0.1, 0.2)
DT_DEFAULT = 0.1
N_MAIN = 20_000
N_CHECK = (2000,)
OBS = ("T", "pressure", "shear_stress")


def scene(alpha, phi, dt, n, quick) -> DSMCScene:
    prod = 30.0 if quick else 600.0
    return DSMCScene(phi=phi, e_n=alpha, drive="none", shear_rate=1.0, n_particles=n, dt=dt,
                     equilibrate=50.0, produce=prod, seed=15, n_blocks=20)


def measured(doc: dict) -> dict:
    """T, p, −P_xy and their errors from a steady DSMC result document."""
    o, e = doc["observables"], doc["errors"]
    n = doc["scene"]["phi"] * 6.0 / math.pi
    st = np.array(o["stress_over_nT"]["total"])
    th, dth = o["theta"], e["theta"]
    # errors of p and −P_xy: the relative error of θ and of the stress ratio added in quadrature
    # is not available per component, so the block errors of τ_xy (= −φ P_xy) carry −P_xy and
    # θ carries T; p = n θ tr(P/nT)/3 takes the θ error (its ratio part is much smaller)
    # τ_xy = −φ P_xy/(m n σ² a²), so −P_xy = n τ_xy/φ at σ = m = a = 1
    pxy = n * o["tau_xy"] / doc["scene"]["phi"]
    dpxy = n * e["tau_xy"] / doc["scene"]["phi"]
    p = n * th * np.trace(st) / 3.0
    return {"T": th, "T_err": dth, "pressure": p, "pressure_err": p * dth / th,
            "shear_stress": pxy, "shear_stress_err": dpxy}


def fit(dt: np.ndarray, y: np.ndarray, e: np.ndarray, power: int) -> tuple[float, ...]:
    """Weighted fit y = y0 + b dt^power: (y0, σ_y0, b, χ²/dof, σ_b)."""
    A = np.stack([np.ones_like(dt), dt ** power], axis=1) / e[:, None]
    coef, *_ = np.linalg.lstsq(A, y / e, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    chi2 = float(np.sum(((A @ coef) - y / e) ** 2)) / max(1, len(y) - 2)
    return (float(coef[0]), float(math.sqrt(cov[0, 0])), float(coef[1]), chi2,
            float(math.sqrt(cov[1, 1])))


def figure(path: Path, rows: list[dict], fits: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, ob in zip(axes, OBS):
        for j, (a, ph) in enumerate([(a, p) for a in ALPHAS for p in PHIS]):
            rr = [r for r in rows if r["alpha"] == a and r["phi"] == ph and r["N"] == N_MAIN]
            f = next(f for f in fits if f["alpha"] == a and f["phi"] == ph and f["obs"] == ob)
            x0 = f["X0"]
            dt = np.array([r["dt"] for r in rr])
            y = np.array([r[ob] for r in rr]) / x0 - 1.0
            ey = np.array([r[ob + "_err"] for r in rr]) / x0
            ax.errorbar(dt, 100 * y, 100 * ey, fmt="o", color=f"C{j}", capsize=2, ms=4,
                        label=f"α={a}, φ={ph} ({f['best']})")
            xs = np.linspace(0, 0.21, 50)
            b = f["b1"] if f["best"] == "dt" else f["b2"]
            pw = 1 if f["best"] == "dt" else 2
            ax.plot(xs, 100 * b * xs ** pw / x0, color=f"C{j}", lw=0.8)
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(DT_DEFAULT, color="0.7", ls=":")
        ax.set(xlabel="δt (mean free times)", ylabel=f"{ob}/{ob}(δt→0) − 1  [%]", title=ob)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args, store = workflow_arguments(__doc__, argv, "short runs (smoke test)")
    rows = []
    cpu = 0.0
    for a in ALPHAS:
        for ph in PHIS:
            runs = [(dt, N_MAIN) for dt in DTS] + [(DT_DEFAULT, n) for n in N_CHECK]
            for dt, n in runs:
                sc = scene(a, ph, dt, n if not args.quick else min(n, 5000), args.quick)
                s, doc = run_in_store(store, sc)
                m = measured(doc)
                cpu += doc["cost"]["cpu_s"]
                rows.append({"alpha": a, "phi": ph, "dt": dt, "N": n, **m,
                             "cpu_s": doc["cost"]["cpu_s"], "status": doc["status"]})
                print(f"  alpha={a} phi={ph} dt={dt:g} N={n}: {s['outcome']} T={m['T']:.5f}"
                      f" ± {m['T_err']:.5f}  -Pxy={m['shear_stress']:.5f} ± "
                      f"{m['shear_stress_err']:.5f}", flush=True)
    write_rows(args.out / "bias.csv", rows, float_format="{:.7g}")
    fits, budget = [], {}
    for a in ALPHAS:
        for ph in PHIS:
            rr = [r for r in rows if r["alpha"] == a and r["phi"] == ph and r["N"] == N_MAIN]
            dt = np.array([r["dt"] for r in rr])
            key = f"alpha={a},phi={ph}"
            budget[key] = {}
            for ob in OBS:
                y = np.array([r[ob] for r in rr])
                e = np.array([r[ob + "_err"] for r in rr])
                f1, f2 = fit(dt, y, e, 1), fit(dt, y, e, 2)
                best = "dt" if f1[3] <= f2[3] else "dt2"
                x0, ex0, b, eb, pw = ((f1[0], f1[1], f1[2], f1[4], 1) if best == "dt"
                                      else (f2[0], f2[1], f2[2], f2[4], 2))
                fits.append({"alpha": a, "phi": ph, "obs": ob, "X0": x0, "X0_err": ex0,
                             "b1": f1[2], "b1_err": f1[4], "chi2_dt": f1[3], "X0_dt": f1[0],
                             "b2": f2[2], "b2_err": f2[4], "chi2_dt2": f2[3], "X0_dt2": f2[0],
                             "best": best})
                bias = b * DT_DEFAULT ** pw
                # statistical error of the default run itself (N_MAIN at δt = 0.1, the N of
                # crosscheck's DSMC runs)
                d0 = next(r for r in rr if r["dt"] == DT_DEFAULT)
                dn = {r["N"]: r for r in rows if r["alpha"] == a and r["phi"] == ph
                      and r["dt"] == DT_DEFAULT}
                budget[key][ob] = {
                    "X0": x0, "X0_err": ex0, "fit": best,
                    "dt_bias_rel_at_0.1": bias / x0,
                    "dt_bias_rel_at_0.1_err": eb * DT_DEFAULT ** pw / x0,
                    "dt_bias_over_stat_err_N20000": bias / d0[ob + "_err"],
                    "stat_err_rel_N20000_600coll": d0[ob + "_err"] / x0,
                    "N_bias_rel": {str(n): (dn[n][ob] - d0[ob]) / x0 for n in N_CHECK},
                    "N_bias_over_err": {str(n): (dn[n][ob] - d0[ob]) / math.hypot(
                        dn[n][ob + "_err"], d0[ob + "_err"]) for n in N_CHECK}}
    write_rows(args.out / "fits.csv", fits, float_format="{:.7g}")
    figure(args.out / "bias.png", rows, fits)
    meta = {"definition": "bias = X(dt=0.1) - X(dt->0) from the better of the fits X0 + b dt and "
                          "X0 + b dt^2 (N = 20000, 600 collisions/particle); N_bias = X(N) - "
                          "X(N=20000) at dt = 0.1; no cells (homogeneous DSMC)",
            "default_dt": DT_DEFAULT, "points": budget, "cpu_s": cpu}
    write_text_atomic(args.out / "bias.json", json.dumps(meta, indent=1))
    for f in fits:
        print(f"{f['alpha']} {f['phi']} {f['obs']:12s} X0={f['X0']:.5f}±{f['X0_err']:.5f} "
              f"chi2(dt)={f['chi2_dt']:.2f} chi2(dt2)={f['chi2_dt2']:.2f} best={f['best']}")
    print(f"DSMC CPU: {cpu:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
