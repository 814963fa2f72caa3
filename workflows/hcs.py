#!/usr/bin/env python
"""The HCS fourth cumulant c(α) = a2: DSMC against the first and second Sonine approximations.

c = (3/5)⟨V⁴⟩/⟨V²⟩² − 1 (3D), the definition of the DSMC kernel (``ACC_CUMULANT``) and of
:func:`hybridshear.theory.sonine_c`.  For α ∈ {0.95, 0.9, 0.8, 0.7, 0.6} the workflow runs the
Enskog DSMC in the homogeneous cooling state (velocities renormalised, so the scaled state is
stationary) through the sweep store ``OUT/store`` (resumable: a rerun skips finished points), plus a
time-step check (δt = 0.1 and 0.02 mean free times) at α = 0.8 and 0.7, and writes

* ``cumulant.csv`` — ``alpha,c_edmd,c_edmd_err,c_dsmc,c_dsmc_err,c_sonine1,c_sonine2,a3_sonine2``
  (EDMD blank: the EDMD homogeneous-cooling mode is not in this branch);
* ``dt_check.csv`` — c at the two time steps;
* ``cumulant.png`` — c(α): DSMC ± error, first and second Sonine (inset: DSMC − theory).

The Enskog HCS cumulant does not depend on φ (χ only rescales time), so one φ is run.

Usage: ``python workflows/hcs.py OUT [--quick]``
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from hybridshear.dsmc.scene import DSMCScene
from hybridshear.io.rows import write_rows
from hybridshear.sweep.point import run_point
from hybridshear.sweep.store import Store, scene_hash
from hybridshear.theory import sonine_c
from hybridshear.theory.sonine import second_sonine
from hybridshear.workflow.protocol import workflow_arguments

ALPHAS = (0.95, 0.9, 0.8, 0.7, 0.6)
DT_CHECK = {0.8: (0.1, 0.02), 0.7: (0.1, 0.02)}
PHI = 0.1


def scenes(quick: bool) -> list[DSMCScene]:
    """The DSMC HCS points: every α at δt = 0.1, plus the δt = 0.02 check."""
    n, prod = (20_000, 40.0) if quick else (100_000, 1200.0)
    out = []
    for a in ALPHAS:
        for dt in DT_CHECK.get(a, (0.1,)):
            out.append(DSMCScene(phi=PHI, e_n=a, shear_rate=0.0, n_particles=n, dt=dt,
                                 equilibrate=30.0, produce=prod if dt == 0.1 else prod / 2,
                                 seed=14, n_blocks=20))
    return out


def run(store: Store, sc: DSMCScene) -> dict:
    d = sc.to_dict()
    s = run_point("dsmc", d, str(store.root))
    doc = store.read(scene_hash(d))
    print(f"  alpha={sc.e_n:.2f} dt={sc.dt:g}: {s['outcome']} c = "
          f"{doc['observables']['cumulant']:+.5f} ± {doc['errors']['cumulant']:.5f} "
          f"[{doc['cost']['cpu_s']:.0f} cpu s]", flush=True)
    return doc


def figure(path: Path, rows: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    al = np.linspace(0.55, 1.0, 200)
    s1 = sonine_c(al)
    s2 = np.array([second_sonine(a)[0] for a in al])
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    ax.plot(al, s1, "C0-", label="first Sonine (van Noije & Ernst 1998)")
    ax.plot(al, s2, "C1--", label="second Sonine (linear in a2, a3)")
    a = np.array([r["alpha"] for r in rows])
    c = np.array([r["c_dsmc"] for r in rows])
    e = np.array([r["c_dsmc_err"] for r in rows])
    ax.errorbar(a, c, 2 * e, fmt="ks", ms=4, capsize=3, label="Enskog DSMC (±2σ)")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.set(xlabel="α", ylabel="c = a₂", title="HCS fourth cumulant")
    ax.legend(fontsize=8)
    for k, (col, lab) in enumerate((("c_sonine1", "first Sonine"),
                                    ("c_sonine2", "second Sonine"))):
        th = np.array([r[col] for r in rows])
        bx.errorbar(a + 0.004 * (k - 0.5), (c - th) / e, yerr=1.0, fmt="os"[k],
                    color=f"C{k}", capsize=3, label=f"DSMC − {lab}")
    bx.axhline(0, color="k", lw=0.5)
    for y in (-3, 3):
        bx.axhline(y, color="0.7", ls=":", lw=0.8)
    bx.set(xlabel="α", ylabel="(DSMC − theory) / σ_DSMC", title="gap in units of the error")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    args, store = workflow_arguments(__doc__, argv, "small N, short runs (smoke test)")
    docs = {(sc.e_n, sc.dt): run(store, sc) for sc in scenes(args.quick)}
    rows, checks = [], []
    for a in ALPHAS:
        d = docs[(a, 0.1)]
        c2, a3 = second_sonine(a)
        rows.append({"alpha": a, "c_edmd": None, "c_edmd_err": None,
                     "c_dsmc": d["observables"]["cumulant"], "c_dsmc_err": d["errors"]["cumulant"],
                     "c_sonine1": float(sonine_c(a)), "c_sonine2": c2, "a3_sonine2": a3})
        if a in DT_CHECK:
            for dt in DT_CHECK[a]:
                dd = docs[(a, dt)]
                checks.append({"alpha": a, "dt": dt, "c_dsmc": dd["observables"]["cumulant"],
                               "c_dsmc_err": dd["errors"]["cumulant"],
                               "collisions_per_particle":
                                   dd["diagnostics"]["collisions_per_particle"][0],
                               "cpu_s": dd["cost"]["cpu_s"]})
    write_rows(args.out / "cumulant.csv", rows, float_format="{:.6g}")
    write_rows(args.out / "dt_check.csv", checks, float_format="{:.6g}")
    figure(args.out / "cumulant.png", rows)
    print(f"{'alpha':>6} {'DSMC':>18} {'Sonine1':>9} {'Sonine2':>9} {'(D-S1)/s':>9} {'(D-S2)/s':>9}")
    for r in rows:
        e = r["c_dsmc_err"]
        print(f"{r['alpha']:6.2f} {r['c_dsmc']:+.5f} ± {e:.5f} {r['c_sonine1']:+.5f} "
              f"{r['c_sonine2']:+.5f} {(r['c_dsmc'] - r['c_sonine1']) / e:+9.1f} "
              f"{(r['c_dsmc'] - r['c_sonine2']) / e:+9.1f}")
    cpu = sum(d["cost"]["cpu_s"] for d in docs.values())
    print(f"DSMC CPU: {cpu:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
