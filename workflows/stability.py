#!/usr/bin/env python
"""Stability map of the undriven uniform shear flow: EDMD boxes of growing N against linear theory.

For each (α, φ) measured, undriven EDMD USF runs (γ̇ = 1, Lees–Edwards, cubic box, N = 4k³) are
sampled about once per collision per particle; each sample gives the low-k Fourier amplitudes along
y (gradient) and z (vorticity), k = 2π m/L, m = 1, 2, of

* the density, S_m = N |⟨e^{ik r}⟩|² (≈ S(k) ≲ 1 in a homogeneous fluid, ∝ N once bands form),
* the peculiar velocity components, V_{m,i} = N |⟨c_i e^{ik r}⟩|²/T (≈ 1 homogeneous),
* the temperature, Θ_m = N |⟨(c²/3 − T) e^{ik r}⟩|²/T² (≈ 2/3 homogeneous),

and the bulk T.  A box counts as *broken* (bands of density and temperature: the clustering mode of
the linear instability) when the late-time mean (last 40 % of the strain) of the density or the
temperature amplitude, S_1 or Θ_1 along y or z, exceeds ``THRESHOLD`` (10 × its homogeneous value).  The measured critical size is the geometric mean of the largest
homogeneous and the smallest broken box (with both given), in particle diameters.

The streamwise-velocity streaks V_{1,z,x} (u_x varying along z) are reported apart: in a *stable*
sheared fluid they are the non-normal (lift-up) response δu_x ← −γ̇ δu_y, whose stationary level for
equal thermal forcing of both components is 1 + (γ̇/ν k²)²/2 (ν = η/(m n), Navier–Stokes), growing as
L⁴ — large, but not an instability; ``streak_ns`` gives that estimate at the measured T.  Theory: :mod:`hybridshear.theory.stability`
(Navier–Stokes Enskog hydrodynamics around the NS steady USF), critical box sizes along y and z.

Every box is one JSON document in ``OUT/runs/`` (written atomically; a rerun skips finished boxes).
Outputs: ``critical.csv``, ``boxes.csv`` (every box), ``stability_map.png``, ``amplitudes.png``,
``streaks.png``.

Usage: ``python workflows/stability.py OUT [--points a:phi,…] [--sizes N,…] [--strain S] [--quick]``
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from hybridshear.io.atomic import write_text_atomic
from hybridshear.io.rows import write_rows
from hybridshear.theory.stability import critical_size
from hybridshear.workflow.protocol import out_folder

from hybridshear.workflow.stability import (ALPHAS, LATE, PHIS, SIZES, THRESHOLD,  # noqa: F401
                                         amplitudes, box_length, critical_rows, run_box,
                                         streak_estimate, summary)


def figures(out: Path, crit: list[dict], boxes: list[dict], docs: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), sharey=True)
    for ax, a in zip(axes, ALPHAS):
        phs = np.linspace(0.03, 0.35, 60)
        for d, st in (("z", "C0-"), ("y", "C1--")):
            lc = [critical_size(a, p, d) for p in phs]
            ax.plot(phs, [x if math.isfinite(x) else np.nan for x in lc], st,
                    label=f"NS-Enskog theory, k ∥ {d}")
        for b in boxes:
            if b["alpha"] != a or b["verdict"] not in ("broken", "homogeneous"):
                continue
            br = b["verdict"] == "broken"
            ax.plot(b["phi"], b["L"], "x" if br else "o", color="C3" if br else "C2",
                    mfc="none", ms=7)
        for r in crit:
            if r["alpha"] == a and r["critical_size_measured"]:
                ax.plot(r["phi"], r["critical_size_measured"], "k*", ms=11)
        ax.plot([], [], "o", color="C2", mfc="none", label="EDMD box homogeneous")
        ax.plot([], [], "x", color="C3", label="EDMD box broken")
        ax.plot([], [], "k*", label="measured critical L")
        ax.set(xlabel="φ", title=f"α = {a}", yscale="log", ylim=(5, 300))
    axes[0].set_ylabel("box side L (particle diameters)")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("Undriven USF: homogeneous state breaks down above the line")
    fig.tight_layout()
    fig.savefig(out / "stability_map.png", dpi=130)
    plt.close(fig)
    ok = [b for b in boxes if b["verdict"] in ("broken", "homogeneous")]
    if ok:
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for j, (a, ph) in enumerate(sorted({(b["alpha"], b["phi"]) for b in ok})):
            bb = sorted((b for b in ok if (b["alpha"], b["phi"]) == (a, ph)), key=lambda b: b["L"])
            L = [b["L"] for b in bb]
            ax.loglog(L, [b["V1zx"] for b in bb], "o", color=f"C{j}", label=f"α={a}, φ={ph}")
            ax.loglog(L, [b["streak_ns"] for b in bb], "--", color=f"C{j}", lw=0.8)
        ax.set(xlabel="box side L", ylabel="N|⟨c_x e^{ikz}⟩|²/T  (m = 1)",
               title="streamwise streaks along z: EDMD (o), NS lift-up estimate (--)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "streaks.png", dpi=130)
        plt.close(fig)
    if not docs:
        return
    pts = sorted({(d["alpha"], d["phi"]) for d in docs})
    fig, axes = plt.subplots(len(pts), 2, figsize=(11, 2.6 * len(pts)), squeeze=False)
    for row, (a, ph) in zip(axes, pts):
        for d in sorted((d for d in docs if (d["alpha"], d["phi"]) == (a, ph)),
                        key=lambda d: d["N"]):
            s = d["series"]
            for ax, key in zip(row, ("S1z", "S1y")):
                ax.semilogy(s["strain"], s[key], lw=0.8, label=f"N={d['N']} (L={d['L']:.0f})")
        for ax, key in zip(row, ("S1z", "S1y")):
            ax.axhline(THRESHOLD, color="k", ls=":", lw=0.8)
            ax.set(title=f"α={a}, φ={ph}: density mode m=1 along {key[-1]}",
                   xlabel="strain γ̇t", ylabel="N|ρ_k|²")
        row[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "amplitudes.png", dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--points", default="", help="a:phi,… to measure (default: none, report only)")
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--strain", type=float, default=150.0)
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--quick", action="store_true", help="tiny boxes, short strain (smoke test)")
    args = ap.parse_args(argv)
    rdir = args.out / "runs"
    try:
        out_folder(args.out)
        out_folder(rdir)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    sizes = [int(x) for x in args.sizes.split(",")] if not args.quick else [108, 256]
    strain = args.strain if not args.quick else 10.0
    todo = [tuple(float(v) for v in p.split(":")) for p in args.points.split(",") if p]
    for a, ph in todo:
        for n in sizes:
            path = rdir / f"a{a:.2f}_phi{ph:.2f}_N{n}_s{args.seed}_g{strain:g}.json"
            if path.exists():
                continue
            doc = run_box(a, ph, n, strain, args.seed)
            write_text_atomic(path, json.dumps(doc))
            sm = summary(doc)
            print(f"  alpha={a} phi={ph} N={n} L={doc['L']:.1f}: {sm['verdict']} "
                  f"S1y={sm.get('S1y', math.nan):.1f} S1z={sm.get('S1z', math.nan):.1f} "
                  f"Vmax={sm.get('max_velocity_amp', math.nan):.1f} T={sm.get('T', math.nan):.4f}"
                  f" [{doc['cpu_s']:.0f} cpu s, {doc['collisions']:.3g} coll]", flush=True)
    docs = [json.loads(p.read_text()) for p in sorted(rdir.glob("*.json"))]
    boxes = [summary(d) for d in docs]
    if boxes:
        keys = list(dict.fromkeys(k for b in boxes for k in b))
        write_rows(args.out / "boxes.csv", [{k: b.get(k) for k in keys} for b in boxes])
    crit = critical_rows(boxes)
    write_rows(args.out / "critical.csv", crit, float_format="{:.4g}")
    figures(args.out, crit, boxes, docs)
    print(f"EDMD CPU: {sum(d['cpu_s'] for d in docs):.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
