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
* ``points/`` — every run's result document (time series removed); a rerun skips finished runs.

``--quick``: N = 108, two replicas, φ = 0.1 and 0.3 at α = 0.9, DSMC with N = 5000: a minutes-long
smoke test of the whole chain, not a measurement.

Usage: ``python workflows/md_viscosity.py [OUT] [--quick] [--replicas R] [--only-delta]``
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from hybridshear.dsmc.scene import DSMCScene
from hybridshear.dsmc.simulation import DSMCSimulation
from hybridshear.edmd.scene import EDMDScene
from hybridshear.edmd.simulation import Simulation
from hybridshear.io.result import read_result, write_result
from hybridshear.theory import eta_star

ALPHAS = (0.9, 0.8)
PHIS = (0.1, 0.2, 0.3, 0.4, 0.5)
#: packing fractions where Enskog should hold (asserted); above, the gap is reported
PHI_ENSKOG = 0.2
#: Enskog's own expected relative error for the viscosity at φ ≤ PHI_ENSKOG, fixed before the MD
#: was measured: elastic hard-sphere MD lies within a few per cent of Enskog below φ ≈ 0.25 (Alder,
#: Gass & Wainwright, J. Chem. Phys. 53, 3813 (1970); Sigurgeirsson & Heyes, Mol. Phys. 101, 469
#: (2003)), and inelastic velocity correlations at α ≥ 0.8 add at most about as much again
ENSKOG_REL_ERROR = 0.03
#: the tolerance in combined standard errors
N_SIGMA = 3.0
#: the drive-interval study: state point and Δ values (collisions per particle)
DELTA_POINT = (0.8, 0.1)
DELTAS = (1.0, 0.3, 0.1)
#: the box-size study at the drive-interval state point: N and replicas
SIZES = ((108, 24), (256, 24), (500, 24), (1372, 8))
#: MD replicas per state point: where the comparison is asserted (φ ≤ PHI_ENSKOG), elsewhere
REPLICAS_ENSKOG = 24
REPLICAS_GAP = 12
#: elastic control (the drive is idle at α = 1: the Naitoh–Ono transient of a molecular fluid)
CONTROL = (1.0, 0.1)
#: the drive interval of the main table
DELTA_MAIN = 0.3
#: undriven melting phase before the T reset, collisions per particle
MELT = 100.0
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "md_viscosity"
PARTS = ("total", "kinetic", "collisional")
KEYS = {"total": "eta_star", "kinetic": "eta_star_kinetic", "collisional": "eta_star_collisional"}


# ----------------------------------------------------------------------------- runs --
def _lean(doc: dict) -> dict:
    """The result document without its time series and marginals (small enough to commit)."""
    doc = dict(doc)
    doc["observables"] = {k: v for k, v in doc["observables"].items()
                          if k not in ("time_series", "marginal")}
    return doc


def md_path(out: Path, alpha: float, phi: float, delta: float, seed: int, n: int) -> Path:
    return out / "points" / "md" / f"a{alpha:.2f}_phi{phi:.3f}_N{n}_d{delta:g}_s{seed}.json"


def md_run(out: Path, alpha: float, phi: float, delta: float, seed: int, n: int = 500) -> dict:
    """One driven EDMD run (or its cached result document)."""
    path = md_path(out, alpha, phi, delta, seed, n)
    if path.exists():
        return read_result(path)
    scene = EDMDScene(phi=phi, e_n=alpha, n_particles=n, drive="antidrag", drive_interval=delta,
                      equilibrate=MELT, seed=seed)
    doc = _lean(Simulation(scene).run(progress=False))
    write_result(path, doc)
    return doc


def md_point(out: Path, alpha: float, phi: float, delta: float, replicas: int, n: int = 500,
             log=print) -> dict:
    """Replica mean of the MD η* (total, kinetic, collisional) with its standard error."""
    docs = []
    t0 = time.process_time()
    for seed in range(1, replicas + 1):
        docs.append(md_run(out, alpha, phi, delta, seed, n))
    ok = [d for d in docs if d["status"] == "ok"]
    res = {"alpha": alpha, "phi": phi, "delta": delta, "n": n, "replicas": len(ok),
           "failed": len(docs) - len(ok),
           "cpu_s": sum(d["cost"]["cpu_s"] for d in docs)}
    for part in PARTS:
        vals = np.array([d["observables"][KEYS[part]] for d in ok])
        res[part] = float(vals.mean()) if len(vals) else math.nan
        res[part + "_err"] = (float(vals.std(ddof=1) / math.sqrt(len(vals))) if len(vals) > 1
                              else math.nan)
        blk = np.array([d["errors"][KEYS[part]] for d in ok])
        res[part + "_blockerr"] = (float(np.sqrt(np.sum(blk ** 2)) / len(blk)) if len(blk)
                                   else math.nan)
    for k in ("a_star", "zeta_star", "nu_over_nuM"):
        res[k] = float(np.mean([d["observables"][k] for d in ok])) if ok else math.nan
    res["overlaps"] = sum(d["diagnostics"]["overlaps"] for d in docs)
    dt = time.process_time() - t0
    log(f"  MD   alpha={alpha:.2f} phi={phi:.2f} delta={delta:g}: eta* = {res['total']:.4f} ± "
        f"{res['total_err']:.4f} ({res['replicas']} replicas, {res['cpu_s']:.0f} CPU s"
        f"{'' if dt > 1 else ', cached'})")
    return res


def dsmc_point(out: Path, alpha: float, phi: float, n: int = 100_000, log=print) -> dict:
    """The package's anti-drag DSMC at (α, φ) on its default window (cached)."""
    path = out / "points" / "dsmc" / f"a{alpha:.2f}_phi{phi:.3f}_N{n}.json"
    if path.exists():
        doc = read_result(path)
    else:
        scene = DSMCScene(phi=phi, e_n=alpha, drive="antidrag", n_particles=n, seed=1)
        doc = _lean(DSMCSimulation(scene).run(progress=sys.stderr.isatty()).result())
        write_result(path, doc)
    o, e = doc["observables"], doc["errors"]
    res = {"n": n, "cpu_s": doc["cost"]["cpu_s"], "a_star": o["a_star"],
           "zeta_star": o["zeta_star"], "nu_over_nuM": o["nu_over_nuM"]}
    for part in PARTS:
        res[part], res[part + "_err"] = o[KEYS[part]], e[KEYS[part]]
    log(f"  DSMC alpha={alpha:.2f} phi={phi:.2f}: eta* = {res['total']:.4f} ± "
        f"{res['total_err']:.4f}")
    return res


# -------------------------------------------------------------------------- verdict --
def tolerance(phi: float, dsmc_value: float, sigma: float) -> float:
    """Allowed |MD − DSMC|: N_SIGMA combined σ plus Enskog's own expected error (φ ≤ PHI_ENSKOG)."""
    return N_SIGMA * sigma + ENSKOG_REL_ERROR * abs(dsmc_value)


def verdict(md: dict, ds: dict, part: str = "total") -> dict:
    """MD against DSMC: deviation, combined σ, deviation in σ, and (φ ≤ PHI_ENSKOG) pass/fail."""
    dev = md[part] - ds[part]
    sig = math.hypot(md[part + "_err"], ds[part + "_err"])
    out = {"dev": dev, "rel": dev / ds[part], "sigma": sig, "n_sigma": dev / sig,
           "asserted": md["phi"] <= PHI_ENSKOG + 1e-12}
    out["tolerance"] = tolerance(md["phi"], ds[part], sig)
    out["pass"] = abs(dev) <= out["tolerance"] if out["asserted"] else None
    return out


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
    """η* against N at the drive-interval state point (the inelastic excess over Enskog, if it
    comes from long-wavelength velocity correlations, grows with the box)."""
    alpha, phi = DELTA_POINT
    rows = [md_point(out, alpha, phi, delta, reps, n, log) for n, reps in SIZES]
    with open(out / "box_size.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["alpha", "phi", "delta", "n_particles", "replicas", "eta_total", "err_total",
                    "eta_kinetic", "err_kinetic", "eta_collisional", "err_collisional", "cpu_s"])
        for r in rows:
            w.writerow([alpha, phi, delta, r["n"], r["replicas"], f"{r['total']:.5f}",
                        f"{r['total_err']:.5f}", f"{r['kinetic']:.5f}", f"{r['kinetic_err']:.5f}",
                        f"{r['collisional']:.5f}", f"{r['collisional_err']:.5f}",
                        f"{r['cpu_s']:.1f}"])
    return rows


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ph = np.linspace(0.0, 0.52, 200)
    for alpha, col in zip(ALPHAS, ("C0", "C3")):
        rs = [r for r in rows if r["alpha"] == alpha]
        if not rs:
            continue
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
    ax[1].axhline(1.0, color="k", lw=0.8)
    ax[1].axhspan(1 - ENSKOG_REL_ERROR, 1 + ENSKOG_REL_ERROR, color="0.9",
                  label=f"±{ENSKOG_REL_ERROR:.0%} (Enskog's expected error)")
    ax[1].axvline(PHI_ENSKOG + 0.05, color="0.5", ls=":", lw=1)
    ax[1].set_xlabel("φ")
    ax[1].set_ylabel("η*_MD / η*_DSMC")
    ax[1].legend(fontsize=7)
    fig.suptitle("driven USF (anti-drag): shear viscosity by EDMD, Enskog DSMC and Sonine theory",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, nargs="?", default=DEFAULT_OUT, help="output folder")
    ap.add_argument("--quick", action="store_true", help="N=108, 2 replicas, 2 points (smoke)")
    ap.add_argument("--replicas", type=int, default=None, help="MD replicas per state point")
    ap.add_argument("--delta-replicas", type=int, default=None, help="replicas of the Δ study")
    ap.add_argument("--only-delta", action="store_true", help="only the drive-interval study")
    ap.add_argument("--phi", type=str, default=None, help="comma-separated φ subset")
    ap.add_argument("--alpha", type=str, default=None, help="comma-separated α subset")
    ns = ap.parse_args(argv)
    out = ns.out
    out.mkdir(parents=True, exist_ok=True)
    n_md, n_dsmc = (108, 5000) if ns.quick else (500, 100_000)
    reps_lo = ns.replicas or (2 if ns.quick else REPLICAS_ENSKOG)
    reps_hi = ns.replicas or (2 if ns.quick else REPLICAS_GAP)
    dreps = ns.delta_replicas or (2 if ns.quick else 24)
    alphas = (0.9,) if ns.quick else ALPHAS
    phis = (0.1, 0.3) if ns.quick else PHIS
    if ns.alpha:
        alphas = tuple(float(a) for a in ns.alpha.split(","))
    if ns.phi:
        phis = tuple(float(p) for p in ns.phi.split(","))
    t_start = time.process_time()
    print("drive-interval study:", flush=True)
    drows = delta_study(out, dreps, n_md)
    if ns.only_delta:
        return 0
    points = [(a, p) for a in alphas for p in phis]
    if not (ns.quick or ns.alpha or ns.phi):
        points.append(CONTROL)
    rows = []
    for alpha, phi in points:
        reps = reps_lo if phi <= PHI_ENSKOG + 1e-12 else reps_hi
        md = md_point(out, alpha, phi, DELTA_MAIN, reps, n_md)
        ds = dsmc_point(out, alpha, phi, n_dsmc)
        th = eta_star(alpha, phi, "antidrag")
        row = {"alpha": alpha, "phi": phi, "n_md": n_md, "replicas": md["replicas"],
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
        rows.append(row)
    srows = [] if (ns.quick or ns.alpha or ns.phi) else size_study(out, DELTA_MAIN)
    with open(out / "eta_md.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    plot(rows, out / "eta_md.png")
    write_report(out / "report.md", rows, drows, srows, dreps, n_md, n_dsmc, ns.quick)
    print(f"done ({time.process_time() - t_start:.0f} CPU s in this process); wrote "
          f"{out}/eta_md.csv, eta_md.png, report.md, drive_interval.csv")
    return 0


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
             "| α | φ | replicas | η* MD | η* DSMC | η* theory | MD−DSMC | in σ | verdict | η*_k MD | η*_k DSMC "
             "| η*_c MD | η*_c DSMC | ζ* MD | ζ* DSMC |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ver = ("reported" if not r["asserted"] else ("pass" if r["pass"] else "**FAIL**")
               + f" (tol {r['tolerance']:.3g})")
        lines.append(
            f"| {r['alpha']} | {r['phi']} | {r['replicas']} | {r['md']:.4f} ± {r['md_err']:.4f} | "
            f"{r['dsmc']:.4f} ± {r['dsmc_err']:.4f} | {r['theory']:.4f} | {r['dev_rel']:+.2%} | "
            f"{r['dev_sigma']:+.1f} | {ver} | {r['k_md']:.3f} ± {r['k_md_err']:.3f} | "
            f"{r['k_dsmc']:.3f} ± {r['k_dsmc_err']:.3f} | {r['c_md']:.3f} ± {r['c_md_err']:.3f} | "
            f"{r['c_dsmc']:.3f} ± {r['c_dsmc_err']:.3f} | {r['zeta_md']:.4f} | "
            f"{r['zeta_dsmc']:.4f} |")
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
        dsr = [r for r in rows if (r["alpha"], r["phi"]) == DELTA_POINT]
        lines += ["", f"## Box size (α = {a}, φ = {p}, Δ = {DELTA_MAIN:g})", "",
                  "| N | replicas | η* | η*_k | η*_c |" + (" η*/η*_DSMC |" if dsr else ""),
                  "|---|---|---|---|---|" + ("---|" if dsr else "")]
        for r in srows:
            extra = f" {r['total'] / dsr[0]['dsmc']:.4f} |" if dsr else ""
            lines.append(f"| {r['n']} | {r['replicas']} | {r['total']:.4f} ± {r['total_err']:.4f} | "
                         f"{r['kinetic']:.4f} ± {r['kinetic_err']:.4f} | "
                         f"{r['collisional']:.4f} ± {r['collisional_err']:.4f} |{extra}")
    lines += ["", "Files: `eta_md.csv` (all columns), `eta_md.png`, `drive_interval.csv`, "
              "`box_size.csv`, `points/` (every run's result document).", ""]
    path.write_text("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
