#!/usr/bin/env python
"""η*(α, φ) of the driven uniform shear flow (seed 000) by event-driven MD, beside Enskog DSMC and
the Sonine theory: CSV + PNG + a markdown report.

MD: :class:`hybridshear.edmd.scene.EDMDScene` with ``drive = "antidrag"`` (the energy lost to
inelastic collisions is given back by a global rescaling of the peculiar velocities every
``drive_interval`` collisions per particle), N = 500, on the same λ/l0 (a*) window as the DSMC
(:func:`hybridshear.dsmc.scene.default_window`) and with the same normalisation (ν0 without χ,
η* = −ν0 P_xy/(a n T)).  Each state point is ``--replicas`` independent runs (seeds 1, 2, …); its
error is the standard error of the replica means (the block errors of single runs are reported
beside it).  DSMC: the package's ``antidrag`` run at the same point (N = 10⁵, one replica, block
error).  Theory: :func:`hybridshear.theory.eta_star`.

Outputs in OUT (default ``workflows/results/md_viscosity``):

* ``eta_md.csv``, ``report.md``, ``eta_md.png`` — the table, MD − DSMC in combined σ, and the
  verdict of :func:`verdict` where Enskog should hold (φ ≤ :data:`PHI_ENSKOG`);
* ``drive_interval.csv`` — η* at Δ = 1, 0.3, 0.1 collisions per particle at one state point;
* ``store/`` — every run's result document: the points (:func:`scenes_of`: every MD replica and
  DSMC point of the studies) run through the sweep store (:func:`hybridshear.sweep.run_sweep`,
  ``--workers``), so a rerun skips finished runs.

``--quick``: N = 108, two replicas, φ = 0.1 and 0.3 at α = 0.9, DSMC with N = 5000: a minutes-long
smoke test of the whole chain, not a measurement.

The runs, the replica means and the verdict are :mod:`hybridshear.workflow.viscosity` (the slow
tests in ``tests/crosscheck/`` use them too).

Usage: ``python workflows/md_viscosity.py [OUT] [--quick] [--replicas R] [--only-delta]
[--workers N]``
"""
from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from hybridshear.io.rows import write_rows
from hybridshear.sweep import run_sweep, scene_hash
from hybridshear.theory import eta_star
from hybridshear.workflow.protocol import workflow_arguments
from hybridshear.workflow.viscosity import (ALPHAS, CONTROL, DELTA_MAIN, DELTA_POINT, DELTAS,
                                            ENSKOG_REL_ERROR, MELT, N_SIGMA, PHI_ENSKOG, PHIS,
                                            REPLICAS_ENSKOG, REPLICAS_GAP, SIZE_POINTS, SIZES,
                                            dsmc_point, dsmc_scene, md_point, md_scenes,
                                            mode_study, stability_margin, store_of, verdict)

DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "md_viscosity"


# --------------------------------------------------------------------------- points --
def plan(ns) -> dict:
    """Sizes, replicas and state points of the run the flags ask for."""
    quick = ns.quick
    subset = bool(ns.quick or ns.alpha or ns.phi)
    alphas = tuple(float(a) for a in ns.alpha.split(",")) if ns.alpha else (
        (0.9,) if quick else ALPHAS)
    phis = tuple(float(p) for p in ns.phi.split(",")) if ns.phi else (
        (0.1, 0.3) if quick else PHIS)
    points = [(a, p) for a in alphas for p in phis] + ([] if subset else [CONTROL])
    n_md, n_dsmc = (108, 5000) if quick else (500, 100_000)
    reps_lo = ns.replicas or (2 if quick else REPLICAS_ENSKOG)
    reps_hi = ns.replicas or (2 if quick else REPLICAS_GAP)
    return {"n_md": n_md, "n_dsmc": n_dsmc, "dreps": ns.delta_replicas or (2 if quick else 24),
            "points": points, "sizes": not subset, "only_delta": ns.only_delta,
            "replicas": {(a, p): reps_lo if p <= PHI_ENSKOG + 1e-12 else reps_hi
                         for a, p in points}}


def scenes_of(cfg: dict) -> list:
    """Every run of the studies: the Δ study, the table's MD replicas and DSMC points, the
    box-size study."""
    a, p = DELTA_POINT
    out = [sc for d in DELTAS for sc in md_scenes(a, p, d, cfg["dreps"], cfg["n_md"])]
    if cfg["only_delta"]:
        return out
    for a, p in cfg["points"]:
        out += md_scenes(a, p, DELTA_MAIN, cfg["replicas"][(a, p)], cfg["n_md"])
        out.append(dsmc_scene(a, p, cfg["n_dsmc"]))
    if cfg["sizes"]:
        out += [sc for a, p in SIZE_POINTS for n, reps in SIZES
                for sc in md_scenes(a, p, DELTA_MAIN, reps, n)]
    # the studies share runs (Δ = 0.3 and N = 500 are the table's): each point once
    return list({scene_hash(sc.to_dict()): sc for sc in out}.values())


# ----------------------------------------------------------------------------- main --
def delta_study(out: Path, replicas: int, n: int, log=print) -> list[dict]:
    alpha, phi = DELTA_POINT
    rows = [md_point(out, alpha, phi, d, replicas, n, log) for d in DELTAS]
    with open(out / "drive_interval.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["alpha", "phi", "delta", "replicas", "eta_total", "err_total", "eta_kinetic",
                    "err_kinetic", "eta_collisional", "err_collisional", "zeta_star", "cpu_s"])
        for r in rows:
            w.writerow([alpha, phi, r["delta"], r["replicas"], f"{r['total']:.5f}",
                        f"{r['total_err']:.5f}", f"{r['kinetic']:.5f}", f"{r['kinetic_err']:.5f}",
                        f"{r['collisional']:.5f}", f"{r['collisional_err']:.5f}",
                        f"{r['zeta_star']:.5f}", f"{r['cpu_s']:.1f}"])
    return rows


def size_study(out: Path, delta: float, log=print) -> list[dict]:
    """η* against N at :data:`SIZE_POINTS`: the stability margin R of the box's slowest transverse
    mode falls as N^(−2/3); if the excess over Enskog comes from those collective modes, it grows
    with the box and vanishes in boxes with R well above 1."""
    rows = []
    for alpha, phi in SIZE_POINTS:
        for n, reps in SIZES:
            r = md_point(out, alpha, phi, delta, reps, n, log)
            r["stability_R"] = stability_margin(alpha, phi, n)
            rows.append(r)
    with open(out / "box_size.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["alpha", "phi", "delta", "n_particles", "stability_R", "replicas", "eta_total",
                    "err_total", "eta_kinetic", "err_kinetic", "eta_collisional",
                    "err_collisional", "cpu_s"])
        for r in rows:
            w.writerow([r["alpha"], r["phi"], delta, r["n"], f"{r['stability_R']:.3f}",
                        r["replicas"], f"{r['total']:.5f}", f"{r['total_err']:.5f}",
                        f"{r['kinetic']:.5f}", f"{r['kinetic_err']:.5f}",
                        f"{r['collisional']:.5f}", f"{r['collisional_err']:.5f}",
                        f"{r['cpu_s']:.1f}"])
    return rows



def plot(rows: list[dict], srows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    ph = np.linspace(0.0, 0.52, 200)
    colours = {0.9: "C0", 0.8: "C3", 1.0: "k"}
    for alpha in sorted({r["alpha"] for r in rows}, reverse=True):
        col = colours.get(alpha, "C2")
        rs = [r for r in rows if r["alpha"] == alpha]
        ax[0].plot(ph, eta_star(alpha, ph, "antidrag").total, color=col, lw=1,
                   label=f"Sonine theory α={alpha}")
        x = np.array([r["phi"] for r in rs])
        ax[0].errorbar(x - 0.004, [r["dsmc"] for r in rs], [r["dsmc_err"] for r in rs], fmt="s",
                       mfc="none", color=col, ms=5, label=f"DSMC α={alpha}")
        ax[0].errorbar(x + 0.004, [r["md"] for r in rs], [r["md_err"] for r in rs], fmt="o",
                       color=col, ms=4, label=f"EDMD α={alpha}")
        ax[1].errorbar(x + (0.004 if alpha == 0.8 else -0.004),
                       [r["md"] / r["dsmc"] for r in rs],
                       [math.hypot(r["md_err"] / r["dsmc"], r["md"] * r["dsmc_err"] / r["dsmc"] ** 2)
                        for r in rs], fmt="o-", color=col, ms=4, label=f"α={alpha}")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("φ")
    ax[0].set_ylabel("η*  (ν0 without χ)")
    ax[0].legend(fontsize=7)
    for a in ax[1:]:
        a.axhline(1.0, color="k", lw=0.8)
        a.axhspan(1 - ENSKOG_REL_ERROR, 1 + ENSKOG_REL_ERROR, color="0.9",
                  label=f"±{ENSKOG_REL_ERROR:.0%} (Enskog's expected error)")
        a.set_ylabel("η*_MD / η*_DSMC")
    ax[1].axvline(PHI_ENSKOG + 0.05, color="0.5", ls=":", lw=1)
    ax[1].set_xlabel("φ  (N = 500)")
    ax[1].legend(fontsize=7)
    dsmc_of = {(r["alpha"], r["phi"]): r["dsmc"] for r in rows}
    for (alpha, phi), mk in zip(SIZE_POINTS, ("o", "s")):
        ss = [r for r in srows if (r["alpha"], r["phi"]) == (alpha, phi)]
        ds = dsmc_of.get((alpha, phi))
        if not ss or not ds:
            continue
        ax[2].errorbar([r["stability_R"] for r in ss], [r["total"] / ds for r in ss],
                       [r["total_err"] / ds for r in ss], fmt=mk + "-", ms=4,
                       label=f"α={alpha}, φ={phi}: N = " + ", ".join(str(r["n"]) for r in ss))
    ax[2].axvline(1.0, color="C3", ls="--", lw=0.8)
    ax[2].set_xscale("log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    ax[2].set_xticks([0.5, 1, 2, 3, 4, 6])
    ax[2].xaxis.set_major_formatter(ScalarFormatter())
    ax[2].xaxis.set_minor_formatter(NullFormatter())
    ax[2].set_xlabel("R = ν k²/(ζ/2) of the box's slowest transverse mode")
    ax[2].legend(fontsize=7)
    fig.suptitle("driven USF (anti-drag): shear viscosity by EDMD, Enskog DSMC and Sonine theory",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _flags(ap) -> None:
    ap.add_argument("--replicas", type=int, default=None, help="MD replicas per state point")
    ap.add_argument("--delta-replicas", type=int, default=None, help="replicas of the Δ study")
    ap.add_argument("--only-delta", action="store_true", help="only the drive-interval study")
    ap.add_argument("--phi", type=str, default=None, help="comma-separated φ subset")
    ap.add_argument("--alpha", type=str, default=None, help="comma-separated α subset")
    ap.add_argument("--modes", action="store_true",
                    help="also the transverse-mode diagnostic (one run per point, modes.csv)")
    ap.add_argument("--workers", type=int, default=None,
                    help="Dask workers of the sweep (default: one per core)")


def main(argv=None) -> int:
    ns, _ = workflow_arguments(__doc__, argv, "N=108, 2 replicas, 2 points (smoke)",
                               configure=_flags, out_default=DEFAULT_OUT)
    out = ns.out
    cfg = plan(ns)
    n_md = cfg["n_md"]
    t_start = time.process_time()
    # overlaps are counted by md_point and reported, not judged by the sweep
    rep = run_sweep(scenes_of(cfg), store_of(out).root, n_workers=ns.workers,
                    overlap_tolerance=None)
    print(rep.line(), file=sys.stderr)
    print("drive-interval study:", flush=True)
    drows = delta_study(out, cfg["dreps"], n_md)
    if ns.only_delta:
        return 0
    rows = [table_row(out, alpha, phi, cfg) for alpha, phi in cfg["points"]]
    srows = size_study(out, DELTA_MAIN) if cfg["sizes"] else []
    if ns.modes:
        mode_study(out, n_md)
    write_rows(out / "eta_md.csv", rows)
    plot(rows, srows, out / "eta_md.png")
    write_report(out / "report.md", rows, drows, srows, cfg["dreps"], n_md, cfg["n_dsmc"],
                 ns.quick)
    print(f"done ({time.process_time() - t_start:.0f} CPU s in this process); wrote "
          f"{out}/eta_md.csv, eta_md.png, report.md, drive_interval.csv")
    return 0


def table_row(out: Path, alpha: float, phi: float, cfg: dict) -> dict:
    """One row of ``eta_md.csv``: MD replica mean, DSMC, theory and the verdict."""
    n_md = cfg["n_md"]
    md = md_point(out, alpha, phi, DELTA_MAIN, cfg["replicas"][(alpha, phi)], n_md)
    ds = dsmc_point(out, alpha, phi, cfg["n_dsmc"])
    th = eta_star(alpha, phi, "antidrag")
    row = {"alpha": alpha, "phi": phi, "n_md": n_md, "replicas": md["replicas"],
           "stability_R": stability_margin(alpha, phi, n_md),
           "delta": DELTA_MAIN, "md_cpu_s": md["cpu_s"], "a_star_md": md["a_star"],
           "a_star_dsmc": ds["a_star"], "zeta_md": md["zeta_star"],
           "zeta_dsmc": ds["zeta_star"], "nu_md": md["nu_over_nuM"],
           "nu_dsmc": ds["nu_over_nuM"]}
    for part, pre in (("total", ""), ("kinetic", "k_"), ("collisional", "c_")):
        v = verdict(md, ds, part)
        row.update({f"{pre}md": md[part], f"{pre}md_err": md[part + "_err"],
                    f"{pre}md_blockerr": md[part + "_blockerr"],
                    f"{pre}dsmc": ds[part], f"{pre}dsmc_err": ds[part + "_err"],
                    f"{pre}theory": float(getattr(th, part)),
                    f"{pre}dev_rel": v["rel"], f"{pre}dev_sigma": v["n_sigma"]})
        if part == "total":
            row.update({"tolerance": v["tolerance"], "asserted": v["asserted"],
                        "pass": v["pass"]})
    return row


#: the interpretation paragraph of the full run's report
READING = (
    "How to read it (full run): the MD drive rescales every peculiar velocity V = v − γ̇ y x̂ by "
    "one factor, so it amplifies collective flow (the box's transverse modes) at the rate ζ/2 "
    "exactly as it amplifies the thermal motion, while the Enskog DSMC is homogeneous by "
    "construction.  Where the viscous damping ν k² of the slowest mode of the box is not well above "
    "ζ/2 (R not ≫ 1) the MD state carries collective velocity correlations (mode energy above "
    "equipartition) that add kinetic stress; at R ≲ 1 it is the shear instability of the cooling "
    "state and the run-to-run scatter of η*_k becomes large.  The box-size table tests this: at "
    "fixed (α, φ) the excess over DSMC grows as the box grows (R falls as N^(−2/3)).  The elastic "
    "control (α = 1, no drive at work) and α = 0.9 at φ ≤ 0.4 agree with the DSMC to a few per "
    "cent; at φ = 0.5 MD exceeds Enskog by ~50 % at α = 0.9 (in the collisional part), the known "
    "failure of molecular chaos in the dense fluid.  At α = 0.8, φ ≥ 0.3 (R < 1) the MD numbers are "
    "not the viscosity of a uniform state: the mode energy is 20–36 times equipartition, T then "
    "includes collective flow and ζ* falls 20–40 % below Enskog's; their agreement or not with the "
    "DSMC there (e.g. +1.6 % at φ = 0.5) is incidental.  Even in small boxes (R ≈ 3–6) MD stays "
    "4–7 % above Enskog at α = 0.8 (box-size table), the velocity correlations that molecular "
    "chaos neglects.")


def write_report(path: Path, rows, drows, srows, dreps, n_md, n_dsmc, quick) -> None:
    a, p = DELTA_POINT
    lines = ["# η*(α, φ) of the driven USF: event-driven MD beside Enskog DSMC and Sonine theory",
             "",
             ("**Quick mode: a smoke test, not a measurement.**\n" if quick else "") +
             f"MD: EDMD, N = {n_md}, anti-drag drive as a global rescaling of the peculiar "
             f"velocities every Δ = {DELTA_MAIN:g} collisions per particle, replicas per point as "
             "in the table (error: standard error of the replica means), undriven melt of "
             f"{MELT:g} "
             "collisions per particle, then the λ/l0 clock of the DSMC "
             "(`default_window(φ)`: start 2.5× the window, average for λ/l0 ≤ window, stop at "
             f"half).  DSMC: `hybridshear dsmc` drive antidrag, N = {n_dsmc}, same window, "
             "block error.  Theory: first Sonine approximation (`hybridshear theory eta`).  "
             "η* = −ν0 P_xy/(a n T), ν0 = (16/5)√π n σ² √T (no χ), for all three.",
             "",
             f"Verdict (fixed before measuring): where Enskog should hold (φ ≤ {PHI_ENSKOG}), "
             f"|MD − DSMC| ≤ {N_SIGMA:g} σ_comb + {ENSKOG_REL_ERROR:.0%} × DSMC (Enskog's own "
             "expected error); above, the gap is reported, not asserted.",
             "",
             "R = ν k²/(ζ/2) of the box's slowest transverse mode (theory values, "
             "`stability_margin`): the global rescaling amplifies collective flow at ζ/2, "
             "viscosity damps it at ν k²; R < 1 is the shear instability of the cooling state in "
             "this box.  modes: energy of those six modes over equipartition in the window "
             "(one run, `--modes`; 1 for uncorrelated velocities).",
             "",
             "| α | φ | replicas | η* MD | η* DSMC | η* theory | MD−DSMC | in σ | verdict | η*_k MD | η*_k DSMC "
             "| η*_c MD | η*_c DSMC | ζ* MD | ζ* DSMC | R | modes |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    modes = {}
    q6max = math.nan
    if (path.parent / "modes.csv").exists():
        with open(path.parent / "modes.csv") as fh:
            for m in csv.DictReader(fh):
                modes[(float(m["alpha"]), float(m["phi"]))] = (f"{float(m['mode_ratio']):.2f} ± "
                                                               f"{float(m['mode_ratio_err']):.2f}")
                q6max = max(float(m["Q6"]), q6max) if math.isfinite(q6max) else float(m["Q6"])
    for r in rows:
        ver = ("reported" if not r["asserted"] else ("pass" if r["pass"] else "**FAIL**")
               + f" (tol {r['tolerance']:.3g})")
        lines.append(
            f"| {r['alpha']} | {r['phi']} | {r['replicas']} | {r['md']:.4f} ± {r['md_err']:.4f} | "
            f"{r['dsmc']:.4f} ± {r['dsmc_err']:.4f} | {r['theory']:.4f} | {r['dev_rel']:+.2%} | "
            f"{r['dev_sigma']:+.1f} | {ver} | {r['k_md']:.3f} ± {r['k_md_err']:.3f} | "
            f"{r['k_dsmc']:.3f} ± {r['k_dsmc_err']:.3f} | {r['c_md']:.3f} ± {r['c_md_err']:.3f} | "
            f"{r['c_dsmc']:.3f} ± {r['c_dsmc_err']:.3f} | {r['zeta_md']:.4f} | "
            f"{r['zeta_dsmc']:.4f} | {r['stability_R']:.2f} | "
            f"{modes.get((r['alpha'], r['phi']), '')} |")
    lines += ["", f"## Drive interval (α = {a}, φ = {p}, N = {n_md}, {dreps} replicas each)", "",
              "| Δ (collisions/particle) | η* | η*_k | η*_c | ζ* | CPU s (all replicas) |",
              "|---|---|---|---|---|---|"]
    for r in drows:
        lines.append(f"| {r['delta']:g} | {r['total']:.4f} ± {r['total_err']:.4f} | "
                     f"{r['kinetic']:.4f} ± {r['kinetic_err']:.4f} | "
                     f"{r['collisional']:.4f} ± {r['collisional_err']:.4f} | "
                     f"{r['zeta_star']:.4f} | {r['cpu_s']:.0f} |")
    ref = drows[-1]
    for r in drows[:-1]:
        s = math.hypot(r["total_err"], ref["total_err"])
        lines.append(f"\nΔ = {r['delta']:g} − Δ = {ref['delta']:g}: "
                     f"{r['total'] - ref['total']:+.4f} ± {s:.4f} "
                     f"({(r['total'] - ref['total']) / s:+.1f} σ)")
    if srows:
        dsmc_of = {(r["alpha"], r["phi"]): r["dsmc"] for r in rows}
        lines += ["", f"## Box size (Δ = {DELTA_MAIN:g})", "",
                  "| α | φ | N | R | replicas | η* | η*_k | η*_c | η*/η*_DSMC |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for r in srows:
            ds = dsmc_of.get((r["alpha"], r["phi"]))
            ratio = f"{r['total'] / ds:.4f} ± {r['total_err'] / ds:.4f}" if ds else ""
            lines.append(f"| {r['alpha']} | {r['phi']} | {r['n']} | {r['stability_R']:.2f} | "
                         f"{r['replicas']} | {r['total']:.4f} ± {r['total_err']:.4f} | "
                         f"{r['kinetic']:.4f} ± {r['kinetic_err']:.4f} | "
                         f"{r['collisional']:.4f} ± {r['collisional_err']:.4f} | {ratio} |")
    asserted = [r for r in rows if r["asserted"]]
    fails = [r for r in asserted if not r["pass"]]
    lines += ["", "## Summary", "",
              f"Asserted points (φ ≤ {PHI_ENSKOG}): {len(asserted) - len(fails)} of {len(asserted)} "
              "within tolerance" + (": failing " + ", ".join(
                  f"α = {r['alpha']}, φ = {r['phi']} ({r['dev_rel']:+.1%}, R = "
                  f"{r['stability_R']:.2f})" for r in fails) if fails else "") + ".",
              ""]
    if math.isfinite(q6max):
        lines += [f"Bond order over the window's collisions (`modes.csv`): Q6 ≤ {q6max:.3f} at every "
                  "point (random fluid ≈ 0, FCC 0.57): no ordering.", ""]
    if not quick:
        lines += [READING, ""]
    lines += ["", "Files: `eta_md.csv` (all columns), `eta_md.png`, `drive_interval.csv`, "
              "`box_size.csv`, `store/` (every run's result document).", ""]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
