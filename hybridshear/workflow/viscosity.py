"""η* of the driven uniform shear flow (seed 000) by event-driven MD beside the Enskog DSMC.

The library side of ``workflows/md_viscosity.py`` and of ``tests/crosscheck/
test_crosscheck_md_viscosity.py``: the points (:func:`md_scene`, :func:`dsmc_scene`; every MD
replica and every DSMC point is one point of the sweep store ``OUT/store``, :func:`md_run`,
:func:`dsmc_point`), the replica means, the verdict with its tolerance fixed before
the MD was measured (:func:`verdict`), the stability margin of the box's slowest transverse mode
(:func:`stability_margin`) and the transverse-mode diagnostic (:func:`mode_study`).

Runs of before the store (one lean document per run under ``OUT/points/md`` and
``OUT/points/dsmc``) are moved into it on first use (:func:`migrate_points`), not recomputed.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from hybridshear.dsmc.scene import DSMCScene
from hybridshear.edmd.scene import EDMDScene
from hybridshear.edmd.simulation import Simulation
from hybridshear.io.rows import write_rows
from hybridshear.sweep.store import Store
from hybridshear.theory import eta_star
from hybridshear.workflow.protocol import adopt, run_in_store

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
SIZES = ((108, 48), (256, 24), (500, 24), (1372, 8))
#: the state points of the box-size study
SIZE_POINTS = ((0.8, 0.1), (0.8, 0.2))
#: MD replicas per state point: where the comparison is asserted (φ ≤ PHI_ENSKOG), elsewhere
REPLICAS_ENSKOG = 24
REPLICAS_GAP = 12
#: elastic control (the drive is idle at α = 1: the Naitoh–Ono transient of a molecular fluid)
CONTROL = (1.0, 0.1)
#: the drive interval of the main table
DELTA_MAIN = 0.3
#: undriven melting phase before the T reset, collisions per particle
MELT = 100.0
PARTS = ("total", "kinetic", "collisional")
KEYS = {"total": "eta_star", "kinetic": "eta_star_kinetic", "collisional": "eta_star_collisional"}


# --------------------------------------------------------------------------- points --
#: DSMC particles of the full run's points
N_DSMC = 100_000


def md_scene(alpha: float, phi: float, delta: float, seed: int, n: int = 500) -> EDMDScene:
    """One MD replica: driven (anti-drag) EDMD after an undriven melt of :data:`MELT`."""
    # n_blocks 20: the protocol of the committed store (its keys); the replica mean's error
    # comes from the scatter between replicas, not from each replica's blocks
    return EDMDScene(phi=phi, e_n=alpha, n_particles=n, drive="antidrag", drive_interval=delta,
                     equilibrate=MELT, seed=seed, n_blocks=20)


def md_scenes(alpha: float, phi: float, delta: float, replicas: int,
              n: int = 500) -> list[EDMDScene]:
    """The replicas of one MD state point (seeds 1 … ``replicas``)."""
    return [md_scene(alpha, phi, delta, seed, n) for seed in range(1, replicas + 1)]


def dsmc_scene(alpha: float, phi: float, n: int = N_DSMC) -> DSMCScene:
    """The package's anti-drag DSMC at (α, φ) on its default window."""
    return DSMCScene(phi=phi, e_n=alpha, drive="antidrag", n_particles=n, seed=1)


def store_of(out: Path) -> Store:
    """The sweep store ``OUT/store`` of the workflow (runs of before it moved in first)."""
    migrate_points(out)
    return Store(Path(out) / "store")


def migrate_points(out: Path) -> int:
    """Move the cached documents of before the store (``OUT/points/{md,dsmc}/*.json``) into
    ``OUT/store`` (:func:`hybridshear.workflow.protocol.adopt`: each document's scene must be
    the one the workflow declares for it); return how many moved."""
    def md(sc: dict) -> EDMDScene:
        o = EDMDScene.from_dict(sc)
        return md_scene(o.e_n, o.phi, o.drive_interval, o.seed, o.n_particles)

    def dsmc(sc: dict) -> DSMCScene:
        return dsmc_scene(sc["e_n"], sc["phi"], sc["n_particles"])

    old = Path(out) / "points"
    store = Store(Path(out) / "store")
    moved = 0
    for folder, declared in (("md", md), ("dsmc", dsmc)):  # the old cache's two folders
        for f in sorted(old.glob(f"{folder}/*.json")):
            adopt(store, declared(json.loads(f.read_text())["scene"]), f)
            moved += 1
    return moved


def md_run(out: Path, alpha: float, phi: float, delta: float, seed: int, n: int = 500) -> dict:
    """One driven EDMD replica through the store (a finished point is read back, not rerun)."""
    # overlaps are counted by md_point, not judged here (overlap_tolerance=None)
    return run_in_store(store_of(out), md_scene(alpha, phi, delta, seed, n),
                        overlap_tolerance=None)[1]


def usable(doc: dict) -> bool:
    """A replica enters the replica mean unless it failed or a check doubts its value.

    A replica whose only failed checks are ``decorrelation_*`` has an untrusted block error
    but a valid mean; the replica mean's error comes from the scatter between replicas, so
    it is used (and counted in ``error_warnings``)."""
    if doc.get("status") == "ok":
        return True
    if doc.get("status") != "warning":
        return False
    bad = [c.get("name", "") for c in doc.get("checks") or () if c.get("passed") is False]
    return bool(bad) and all(b.startswith("decorrelation_") for b in bad)


def md_point(out: Path, alpha: float, phi: float, delta: float, replicas: int, n: int = 500,
             log=print) -> dict:
    """Replica mean of the MD η* (total, kinetic, collisional) with its standard error."""
    docs = []
    t0 = time.process_time()
    for seed in range(1, replicas + 1):
        docs.append(md_run(out, alpha, phi, delta, seed, n))
    ok = [d for d in docs if usable(d)]
    res = {"alpha": alpha, "phi": phi, "delta": delta, "n": n, "replicas": len(ok),
           "failed": len(docs) - len(ok),
           "error_warnings": sum(d["status"] != "ok" for d in ok),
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


def dsmc_point(out: Path, alpha: float, phi: float, n: int = N_DSMC, log=print) -> dict:
    """The anti-drag DSMC at (α, φ) (:func:`dsmc_scene`) through the store."""
    doc = run_in_store(store_of(out), dsmc_scene(alpha, phi, n))[1]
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



def stability_margin(alpha: float, phi: float, n_particles: int) -> float:
    """R = ν k²/(ζ/2) of the slowest transverse mode of the box (k = 2π/L, ν = η_NS/(n m), theory
    values): under the global rescaling a shear mode grows at ζ/2 and is damped at ν k², so R < 1
    means the uniform driven state is linearly unstable in this box (the shear instability of the
    homogeneous cooling state; the imposed a* ≪ ζ* of the window barely changes it).
    R = 2 η_NS* k² / (ζ0* (16/5)² π n²) in the units of ν0."""
    from hybridshear.theory import zeta0_star
    if alpha >= 1.0:
        return math.inf
    nd = 6.0 * phi / math.pi
    k = 2.0 * math.pi / (n_particles / nd) ** (1.0 / 3.0)
    eta_ns = float(eta_star(alpha, phi, "bgk").total)
    return 2.0 * eta_ns * k * k / (float(zeta0_star(alpha, phi)) * 3.2 ** 2 * math.pi * nd * nd)


def transverse_modes(sim) -> float:
    """Mean energy of the six slowest transverse modes of the box over its equipartition value:
    |Σ_j V_a,j exp(i k·r_j)|²/(N T) with k = 2π/L along one axis and a ⊥ k (1 for uncorrelated
    velocities).  The global rescaling amplifies these collective modes at the rate ζ/2 while
    viscosity damps them at ν k²: above 1 they carry velocity correlations that Enskog neglects."""
    snap = sim.snapshot()
    r, v = snap["position"], snap["velocity"].copy()
    v[:, 0] -= sim.scene.shear_rate * r[:, 1]
    n = len(v)
    t = float(np.sum(v * v)) / (3 * n)
    box = sim.box
    vals = []
    for k_axis in range(3):
        ph = np.exp(2j * math.pi * r[:, k_axis] / box[k_axis])
        for a in range(3):
            if a != k_axis:
                vals.append(abs(np.sum(v[:, a] * ph)) ** 2 / (n * t))
    return float(np.mean(vals))


def mode_study(out: Path, n: int = 500, seed: int = 1, every: int = 20, log=print) -> list[dict]:
    """One driven run per (α, φ) of the table that records :func:`transverse_modes` every
    ``every`` rows; the window mean goes to ``modes.csv`` with the window's bond order Q6, q6
    (random fluid: ≈ 0; FCC: Q6 ≈ 0.57) (a diagnostic, not cached)."""
    from hybridshear.edmd.drive import DrivenRun
    rows = []
    for alpha, phi in [(a, p) for a in ALPHAS for p in PHIS] + [CONTROL]:
        scene = md_scene(alpha, phi, DELTA_MAIN, seed, n)
        sim = Simulation(scene)
        run = DrivenRun(sim)
        run.melt_and_reset()
        modes = []
        while sim.status == "ok":
            row = run.step_row()
            if row[4] <= scene.lambda_window and len(run.rows) % every == 0:
                modes.append(transverse_modes(sim))
            if row[4] <= scene.lambda_end:
                break
        m = np.array(modes)
        res = {"alpha": alpha, "phi": phi, "n": n, "samples": len(m),
               "mode_ratio": float(m.mean()),
               "mode_ratio_err": float(m.std(ddof=1) / math.sqrt(len(m))),
               "eta_star": run.estimate("eta_star")[0]}
        res["Q6"], res["q6"] = run.window_order()
        log(f"  modes alpha={alpha} phi={phi}: transverse-mode energy / equipartition = "
            f"{res['mode_ratio']:.2f} ± {res['mode_ratio_err']:.2f}, Q6 = {res['Q6']:.3f}, "
            f"q6 = {res['q6']:.3f}")
        rows.append(res)
    write_rows(out / "modes.csv", rows, "{:.5g}")
    return rows
