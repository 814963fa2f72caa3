#!/usr/bin/env python
"""Speed against accuracy: every method at several settings on the reference scenes, PNG + CSV.

Scenes: sheared smooth spheres at φ = 0.1, 0.3, 0.5, 0.58, e_n = 0.9, γ̇ = d = m = 1.  Settings:

* EDMD — N and production length (collisions per particle);
* Enskog DSMC (undriven steady USF) — N and time step δt (in mean free times 1/ν_M), from 0.01 to
  0.3;
* LAMMPS soft spheres — stiffness k_n at dt = t_c/50, and dt = t_c/4 … t_c/100 at k_n = 10⁵,
  run for a fixed number of collisions per particle (strain from the reference's collision rate);

each against the reference, the longest EDMD run of the scene (its own relative standard error is
drawn as the grey band: errors below it are not resolved).  For T, p, −P_xy and ν the relative error
|O/O_ref − 1| is drawn against the CPU seconds of the whole run (equilibration included), one chart
per scene (``speed_accuracy_phi<φ>.png``, one panel per observable) with the Pareto front (the
cheapest point at each accuracy, over all methods).  ``speed_accuracy.csv`` holds every point.

Failures are drawn and labelled, not dropped:

* a run that failed (inelastic collapse, overlaps, lost atoms, unstable time step …) is drawn as ✕
  at the top of the panel with its reason;
* a run that finished but whose value differs from the reference by more than 4 combined standard
  errors and 1 % is labelled as biased with the method's reason — "Enskog (molecular chaos)" for
  DSMC, "soft contact / dt" for LAMMPS, "finite N" for EDMD; an EDMD run that ordered
  (Q6 > 0.1, seed 001 figs 3–4) is labelled "ordered".

Every run is a point of the sweep store ``OUT/store`` (:func:`points_of` declares them: the
reference, then the settings, whose LAMMPS run lengths follow from the reference), run one at a
time in this process (:func:`hybridshear.workflow.protocol.run_in_store`: the CPU seconds are the
measurement, so no point shares the machine with another of this workflow); a rerun skips
finished points.  Documents of before the store (``OUT/points/``) move into it unchanged.

The comparison with the reference, the labels and the front are :mod:`hybridshear.workflow.speed`.

Usage: ``python workflows/speed_accuracy.py OUT [--full] [--phi 0.1,0.5] [--no-lammps]``
(``--quick``, the default, is a small version: minutes, not hours).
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
from hybridshear.lammps.scene import LammpsScene
from hybridshear.scene import Scene
from hybridshear.sweep.store import Store
from hybridshear.workflow.protocol import adopt, out_folder, run_in_store
from hybridshear.workflow.speed import (BIAS_REASON, LABELS, QUANTITIES, pareto, point_row,
                                       short_reason)

SCENES = (0.1, 0.3, 0.5, 0.58)
E_N = 0.9
QUICK = {
    "ref": dict(n=500, equilibrate=500, produce=4000),
    "edmd": [dict(n=n, equilibrate=200, produce=p) for n in (108, 256, 500) for p in (200, 1000)],
    "dsmc": [dict(n=n, dt=dt, equilibrate=50, produce=200)
             for n, dt in ((2000, 0.3), (2000, 0.1), (2000, 0.03), (2000, 0.01), (20000, 0.1))],
    "lammps": ([dict(k=k, dtf=50.0) for k in (1e4, 1e5, 1e6)]
               + [dict(k=1e5, dtf=f) for f in (4.0, 10.0, 20.0, 100.0)]),
    "lammps_n": 500,  # the reference's N: no finite-size difference in the comparison
    # LAMMPS run lengths in collisions per particle (converted to strain with the reference's
    # collision rate, so dilute scenes, which relax over many strains, reach their steady state),
    # clipped to these strain ranges
    "lammps_coll": (100.0, 300.0), "lammps_eq_strain": (1.0, 20.0),
    "lammps_prod_strain": (4.0, 40.0),
}
FULL = {
    "ref": dict(n=2048, equilibrate=2000, produce=20000),
    "edmd": [dict(n=n, equilibrate=1000, produce=p) for n in (108, 256, 500, 2048)
             for p in (500, 2000, 10000)],
    "dsmc": [dict(n=n, dt=dt, equilibrate=100, produce=1000)
             for n, dt in ((2000, 0.3), (2000, 0.1), (2000, 0.03), (2000, 0.01), (20000, 0.3),
                           (20000, 0.1), (20000, 0.03), (100000, 0.1))],
    "lammps": ([dict(k=k, dtf=50.0) for k in (1e4, 1e5, 1e6, 1e7)]
               + [dict(k=1e5, dtf=f) for f in (4.0, 10.0, 20.0, 100.0)]),
    "lammps_n": 2048,
    "lammps_coll": (400.0, 2000.0), "lammps_eq_strain": (2.0, 100.0),
    "lammps_prod_strain": (20.0, 400.0),
}


# --------------------------------------------------------------------------- the points --
def edmd_scene(phi: float, n: int, equilibrate: float, produce: float, seed: int = 1) -> Scene:
    return Scene(phi=phi, e_n=E_N, n_particles=n, equilibrate=equilibrate, produce=produce,
                 n_blocks=20, seed=seed)


def dsmc_scene(phi: float, n: int, dt: float, equilibrate: float, produce: float) -> DSMCScene:
    """The steady undriven DSMC USF (T, p, −P_xy, ν with block errors; γ̇ = 1)."""
    return DSMCScene(phi=phi, e_n=E_N, drive="none", shear_rate=1.0, n_particles=n, dt=dt,
                     equilibrate=equilibrate, produce=produce, n_blocks=10, seed=5)


def lammps_scene(phi: float, n: int, k: float, dtf: float,
                 strains: tuple[float, float]) -> LammpsScene:
    return LammpsScene(phi=phi, e_n=E_N, n_particles=n, stiffness=k, dt_fraction=dtf,
                       equilibrate_strain=strains[0], produce_strain=strains[1], n_blocks=10,
                       seed=3)


def ref_point(phi: float, cfg: dict) -> tuple[str, Scene, str]:
    """(label, scene, name of its cache file of before the store) of the reference run."""
    r = cfg["ref"]
    return (f"reference N={r['n']} c={r['produce']:g}",
            edmd_scene(phi, r["n"], r["equilibrate"], r["produce"], seed=101),
            f"ref_edmd_N{r['n']}_c{r['produce']:g}.json")


def lammps_strains(ref: dict, cfg: dict) -> tuple[float, float]:
    """Equilibration and production strains of the LAMMPS runs of a scene (see ``QUICK``)."""
    rate = float(ref["observables"]["collision_rate"])  # per particle per unit strain (γ̇ = 1)
    (ce, cp), (e0, e1), (p0, p1) = (cfg["lammps_coll"], cfg["lammps_eq_strain"],
                                    cfg["lammps_prod_strain"])
    return (float(np.clip(ce / rate, e0, e1)), float(np.clip(cp / rate, p0, p1)))


def warm_up(lammps: bool) -> None:
    """Load the Numba caches (and LAMMPS) so that no point pays for them (nothing is stored)."""
    from hybridshear import methods
    methods.get("edmd").run(edmd_scene(0.3, 32, 10, 40))
    methods.get("dsmc").run(dsmc_scene(0.3, 200, 0.1, 2, 4))
    if lammps:
        methods.get("lammps").run(lammps_scene(0.5, 32, 1e4, 50.0, (0.05, 0.1)))


def points_of(phi: float, cfg: dict, ref: dict, lammps: bool) -> list[tuple[str, str, object, str]]:
    """The settings of a scene: (method, label, scene, name of its cache file of before the
    store); the LAMMPS run lengths follow from the reference's collision rate."""
    pts: list[tuple[str, str, object, str]] = []
    for s in cfg["edmd"]:
        pts.append(("edmd", f"N={s['n']} c={s['produce']:g}",
                    edmd_scene(phi, s["n"], s["equilibrate"], s["produce"]),
                    f"edmd_N{s['n']}_c{s['produce']:g}.json"))
    for s in cfg["dsmc"]:
        pts.append(("dsmc", f"N={s['n']} δt={s['dt']:g}",
                    dsmc_scene(phi, s["n"], s["dt"], s["equilibrate"], s["produce"]),
                    f"dsmc_N{s['n']}_dt{s['dt']:g}.json"))
    if lammps:
        strains = lammps_strains(ref, cfg)
        n = cfg["lammps_n"]
        for s in cfg["lammps"]:
            pts.append(("lammps", f"k={s['k']:.0e} t_c/{s['dtf']:g}",
                        lammps_scene(phi, n, s["k"], s["dtf"], strains),
                        f"lammps_N{n}_k{s['k']:.0e}_dt{s['dtf']:g}"
                        f"_s{strains[0]:.3g}+{strains[1]:.3g}.json"))
    return pts


def _run(store: Store, scene, old: Path) -> dict:
    """A point through the store (its cached document of before the store moved in first)."""
    adopt(store, scene, old)
    return run_in_store(store, scene)[1]


def points_for_scene(phi: float, cfg: dict, out: Path, lammps: bool, bar) -> list[dict]:
    store = Store(out / "store")
    old = out / "points" / f"phi{phi:g}"
    label, sc, name = ref_point(phi, cfg)
    ref = _run(store, sc, old / name)
    bar.update()
    rows = [point_row(phi, "edmd", label, ref, ref)]
    for method, label, sc, name in points_of(phi, cfg, ref, lammps):
        rows.append(point_row(phi, method, label, _run(store, sc, old / name), ref))
        bar.update()
    return rows


def chart(phi: float, rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    style = {"edmd": ("o", "C0"), "dsmc": ("s", "C1"), "lammps": ("^", "C2")}
    fig, axes = plt.subplots(2, 2, figsize=(13, 9.5))
    pts = [r for r in rows if not r["setting"].startswith("reference")]
    ref = next(r for r in rows if r["setting"].startswith("reference"))
    cpus = np.array([r["cpu_s"] if r["cpu_s"] else math.nan for r in pts], float)
    xmin = np.nanmin(cpus) if np.any(np.isfinite(cpus)) else 0.1
    for ax, key in zip(axes.flat, QUANTITIES):
        err = np.array([max(r[key + "_relerr"], 1e-5) if math.isfinite(r[key + "_relerr"])
                        else math.nan for r in pts])
        se = np.array([r[key + "_err"] / abs(r[key + "_ref"]) if r["status"] == "ok" and
                       r[key + "_ref"] else math.nan for r in pts])
        ok_err = err[np.isfinite(err)]
        ytop = max(1.0, float(np.nanmax(ok_err)) * 3) if ok_err.size else 1.0
        for m, (mk, col) in style.items():
            sel = [i for i, r in enumerate(pts) if r["method"] == m and r["status"] == "ok"]
            if sel:
                ax.errorbar(cpus[sel], err[sel], yerr=se[sel], fmt=mk, color=col, ms=7,
                            capsize=2, label=m, alpha=0.9)
        n_failed = 0
        flagged_methods = set()
        for i, r in enumerate(pts):
            if r["status"] != "ok":
                x = cpus[i] if math.isfinite(cpus[i]) and cpus[i] > 0 else xmin
                ax.plot([x], [ytop], "X", color="red", ms=10)
                ax.annotate(f"{r['method']} {r['setting']} FAILED: {short_reason(r['reason'])}",
                            (x, ytop), fontsize=6.5, color="red",
                            xytext=(6, -4 - 9 * n_failed), textcoords="offset points", va="top")
                n_failed += 1
                continue
            bad = (LABELS[key] + " biased") in r["flags"] or "ordered" in r["flags"]
            if bad:
                ax.plot([cpus[i]], [err[i]], "o", mfc="none", mec="red", ms=13, mew=1.2)
                flagged_methods.add(r["method"] if "biased" in r["flags"] else "ordered")
            ax.annotate(r["setting"], (cpus[i], err[i]), fontsize=5.5,
                        color="darkred" if bad else "0.3", xytext=(5, -3),
                        textcoords="offset points")
        for m in sorted(flagged_methods):
            why = "ordered (Q6 > 0.1)" if m == "ordered" else f"{m} biased: {BIAS_REASON[m]}"
            ax.plot([], [], "o", mfc="none", mec="red", ms=9, label=why)
        fr = pareto(cpus, np.where([r["status"] == "ok" for r in pts], err, math.nan))
        if fr.size:
            ax.step(cpus[fr], err[fr], where="post", color="k", lw=1.2, label="Pareto front")
        rse = ref[key + "_err"] / abs(ref[key]) if ref[key] else math.nan
        if math.isfinite(rse):
            ax.axhspan(1e-5, rse, color="0.85", lw=0, label="reference SE")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(1e-4, ytop * 2)
        ax.set_xlabel("CPU seconds (whole run)")
        ax.set_ylabel(f"|{LABELS[key]} / {LABELS[key]}_ref − 1|")
        ax.set_title(f"{LABELS[key]}: ref {ref[key]:.4g} ± {ref[key + '_err']:.2g}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"speed against accuracy, φ = {phi:g}, e_n = {E_N:g} "
                 f"(reference: EDMD {ref['setting'][10:]}, CPU {ref['cpu_s']:.0f} s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_csv(rows: list[dict], path: Path) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="output folder (the store is OUT/store)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", default=True, help="small version (default)")
    g.add_argument("--full", action="store_true", help="long runs (hours)")
    ap.add_argument("--phi", default=",".join(map(str, SCENES)),
                    help="comma-separated subset of the scenes")
    ap.add_argument("--no-lammps", action="store_true")
    ns = ap.parse_args(argv)
    try:
        phis = [float(p) for p in ns.phi.split(",")]
    except ValueError:
        print(f"--phi {ns.phi!r} is invalid: allowed comma-separated numbers in (0, 0.64)",
              file=sys.stderr)
        return 2
    if any(not 0.0 < p < 0.64 for p in phis):
        print(f"--phi {ns.phi!r} is invalid: allowed values in (0, 0.64)", file=sys.stderr)
        return 2
    cfg = FULL if ns.full else QUICK
    lammps = not ns.no_lammps
    out = ns.out
    try:
        out_folder(out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    warm_up(lammps)
    per = 1 + len(cfg["edmd"]) + len(cfg["dsmc"]) + (len(cfg["lammps"]) if lammps else 0)
    rows: list[dict] = []
    t0 = time.perf_counter()
    with tqdm(total=per * len(phis), unit="run", desc="speed-accuracy", file=sys.stderr) as bar:
        for phi in phis:
            r = points_for_scene(phi, cfg, out, lammps, bar)
            rows += r
            chart(phi, r, out / f"speed_accuracy_phi{phi:g}.png")
            write_csv(rows, out / "speed_accuracy.csv")
    print(f"wrote {len(rows)} points, {len(phis)} charts to {out} in "
          f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
