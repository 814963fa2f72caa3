"""The measurement of :mod:`workflows/stability.py`: EDMD boxes of undriven uniform shear flow,
their low-k Fourier amplitudes and the critical box sizes (the workflow's docstring gives the
definitions); the script keeps the figures and the command line."""
from __future__ import annotations

import math
import time

import numpy as np

from hybridshear.edmd import modes
from hybridshear.edmd.scene import EDMDScene
from hybridshear.theory import eta0, eta_ns_star, number_density
from hybridshear.theory.stability import critical_size

ALPHAS = (0.9, 0.8, 0.7)
PHIS = (0.05, 0.1, 0.2, 0.3)
#: a box is *broken* (banded: the linear instability whose critical size the map measures) when
#: the late mean of S_1 or Θ_1 along y or z exceeds this.  Every such box also fails the per-run
#: check :func:`hybridshear.checks.homogeneity`, whose bound for a dissipative box is at most
#: HOMOGENEITY_ALLOWANCE × the Gamma quantile × a level ≤ 1 (< 10 for ≥ 10 independent late
#: samples); the check in addition fails near-critical and slowly forming inhomogeneous states
THRESHOLD = 10.0
LATE = 0.4
SIZES = (1372, 4000, 16384, 32000)


def box_length(n: int, phi: float) -> float:
    return (n * math.pi / (6.0 * phi)) ** (1.0 / 3.0)


def amplitudes(snap: dict, box: float, gdot: float) -> dict[str, float]:
    """Low-k amplitudes of one snapshot along y and z, plus T
    (:func:`hybridshear.edmd.modes.amplitudes`, the same definitions every EDMD run records)."""
    a = modes.amplitudes(snap["position"], snap["velocity"], box, gdot, directions="yz")
    return {k: a[k] for k in ["T"] + modes.amplitude_names("yz")}


def run_box(alpha: float, phi: float, n: int, strain: float, seed: int) -> dict:
    """One undriven EDMD USF box, sampled once per collision per particle up to ``strain``."""
    from hybridshear.edmd.simulation import Simulation
    sc = EDMDScene(phi=phi, e_n=alpha, n_particles=n, shear_rate=1.0, seed=seed,
                   equilibrate=0.0, produce=1e9)
    sim = Simulation(sc)
    L = float(sim.box[1])
    t0, c0 = time.process_time(), time.perf_counter()
    series: dict[str, list] = {"strain": [], "collisions_per_particle": []}
    while sim.time < strain and sim.status == "ok":
        sim.advance_collisions(max(1, n // 2))
        snap = sim.snapshot()   # with the self parts, for the homogeneity check (summary)
        a = modes.amplitudes(snap["position"], snap["velocity"], L, 1.0, directions="yz")
        series["strain"].append(float(sim.time))
        series["collisions_per_particle"].append(2.0 * sim.collisions / n)
        for k, v in a.items():
            series.setdefault(k, []).append(v)
    return {"alpha": alpha, "phi": phi, "N": n, "L": L, "seed": seed, "strain": strain,
            "status": sim.status, "reason": getattr(sim, "reason", None), "series": series,
            "cpu_s": time.process_time() - t0, "wall_s": time.perf_counter() - c0,
            "collisions": int(sim.collisions)}


def summary(doc: dict) -> dict:
    """Late-time means of the amplitudes, T ± block error, and the broken/homogeneous verdict."""
    s = {k: np.asarray(v) for k, v in doc["series"].items()}
    t = s["strain"]
    late = t >= (1.0 - LATE) * t[-1] if len(t) else np.zeros(0, bool)
    out = {"alpha": doc["alpha"], "phi": doc["phi"], "N": doc["N"], "L": doc["L"],
           "strain": float(t[-1]) if len(t) else 0.0, "status": doc["status"]}
    if late.sum() < 4:
        out["verdict"] = "too short"
        return out
    for k in s:
        if k[0] in "SVT" and k != "T" and "self" not in k:
            out[k] = float(s[k][late].mean())
    T = s["T"][late]
    blocks = np.array([b.mean() for b in np.array_split(T, 8)])
    out["T"], out["T_err"] = float(T.mean()), float(blocks.std(ddof=1) / math.sqrt(8))
    dens = max(out["S1y"], out["S1z"])
    vel = max(out[f"V1{d}{c}"] for d in "yz" for c in "xyz")
    out["max_density_amp"], out["max_velocity_amp"] = dens, vel
    band = {d: max(out[f"S1{d}"], out[f"Th1{d}"]) for d in "yz"}
    out["max_temperature_amp"] = max(out["Th1y"], out["Th1z"])
    out["broken_direction"] = max(band, key=band.get)
    out["verdict"] = "broken" if max(band.values()) > THRESHOLD else "homogeneous"
    # the per-run check's verdict on the same samples (boxes recorded with the self parts):
    # stricter than THRESHOLD, which marks the banded states of the linear instability only
    from hybridshear.checks import homogeneity_of
    h = homogeneity_of(doc["series"], doc["phi"], doc["L"], True, True, LATE)
    out["homogeneity"] = (None if h["passed"] is None else
                          "homogeneous" if h["passed"] else "inhomogeneous")
    out["homogeneity_worst"] = h.get("worst")
    out["streak_ns"] = streak_estimate(doc["alpha"], doc["phi"], out["T"], doc["L"])
    out["cpu_s"] = doc["cpu_s"]
    return out


def streak_estimate(alpha: float, phi: float, T: float, L: float) -> float:
    """NS linear-response level of V_{1,z,x}: 1 + (γ̇/ν k²)²/2, ν = η_NS(T)/(m n), k = 2π/L."""
    nu = float(eta0(T)) * eta_ns_star(alpha, phi).total / float(number_density(phi))
    r = 1.0 / (nu * (2.0 * math.pi / L) ** 2)
    return 1.0 + 0.5 * r * r


def critical_rows(boxes: list[dict]) -> list[dict]:
    rows = []
    for a in ALPHAS:
        for ph in PHIS:
            th = {d: critical_size(a, ph, d) for d in ("y", "z")}
            d_th = min(th, key=th.get)
            mine = sorted((b for b in boxes if b["alpha"] == a and b["phi"] == ph
                           and b["verdict"] in ("broken", "homogeneous")), key=lambda b: b["L"])
            hom = [b["L"] for b in mine if b["verdict"] == "homogeneous"]
            brk = [b for b in mine if b["verdict"] == "broken"]
            lo = max([x for x in hom if not brk or x < brk[0]["L"]], default=None)
            hi = brk[0]["L"] if brk else None
            if not mine:
                meas, note = None, "not measured"
            elif hi is None:
                meas, note = None, f"homogeneous up to L={max(hom):.1f} (lower bound)"
            elif lo is None:
                meas, note = None, f"broken already at L={hi:.1f} (upper bound)"
            else:
                meas, note = math.sqrt(lo * hi), f"between L={lo:.1f} and {hi:.1f}"
            rows.append({"alpha": a, "phi": ph, "critical_size_measured": meas,
                         "measured_lower": lo, "measured_upper": hi,
                         "direction_measured": brk[0]["broken_direction"] if brk else None,
                         "critical_size_theory": th[d_th] if math.isfinite(th[d_th]) else None,
                         "direction_theory": d_th if math.isfinite(th[d_th]) else "stable",
                         "critical_size_theory_y": th["y"] if math.isfinite(th["y"]) else None,
                         "critical_size_theory_z": th["z"] if math.isfinite(th["z"]) else None,
                         "boxes_measured": len(mine), "note": note})
    return rows
