"""Compare two versions of the Enskog DSMC on the reference scenes, within combined errors.

``python tools/dsmc_agreement.py run OUT.json`` runs the scenes below with whichever
``hybridshear`` is on ``PYTHONPATH`` and writes each estimate with its standard error (from the
replicas).  ``python tools/dsmc_agreement.py compare OLD.json NEW.json`` prints, per scene and
quantity, both values, the difference in combined standard errors z = (new − old)/√(σ_old² +
σ_new²), and how many |z| exceed 2 (about 5 % expected by chance alone for independent
estimates; the quantities of one scene are correlated, e.g. η* = η*_k + η*_c).

The scenes are the DSMC test cases at reduced size: driven USF (anti-drag and BGK-like, the
long-time η* and its parts), the steady undriven USF (T, the stress parts, the collision rate) and
the homogeneous cooling state (the cumulant c, the cooling rate), all at α = 0.8.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

#: name → scene keywords (seed and replicas are added by ``run``)
SCENES = {
    "antidrag": dict(phi=0.2, e_n=0.8, drive="antidrag", n_particles=20_000),
    "bgk": dict(phi=0.2, e_n=0.8, drive="bgk", n_particles=20_000),
    "none": dict(phi=0.2, e_n=0.8, drive="none", n_particles=20_000, equilibrate=50,
                 produce=200, lambda_start=0.1, lambda_window=0.1, lambda_end=0.05),
    "hcs": dict(phi=0.1, e_n=0.8, drive="antidrag", shear_rate=0.0, n_particles=50_000,
                equilibrate=20, produce=200),
}
#: time-series columns compared in every scene kind
TRANSIENT = ("eta_star", "eta_star_kinetic", "eta_star_collisional", "cumulant", "zeta_star",
             "nu_over_nuM", "Pk_xx", "Pk_yy", "Pc_xx", "Pc_yy")
STEADY = ("theta", "tau_xy", "Pk_xx", "Pk_yy", "Pk_zz", "Pk_xy", "Pc_xx", "Pc_yy", "Pc_xy",
          "cumulant", "zeta_star", "nu_over_nuM")
HCS = ("cumulant", "zeta_star", "nu_over_nuM", "Pk_xx", "Pc_xx")


def run(out: Path, replicas: int, seed: int) -> None:
    import numba

    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCSimulation
    try:
        git = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=Path(sys.modules["hybridshear"].__file__).parent
                             ).stdout.strip()
    except OSError:
        git = ""
    doc = {"package": str(Path(sys.modules["hybridshear"].__file__).parent), "git": git,
           "threads": numba.get_num_threads(), "replicas": replicas, "seed": seed, "scenes": {}}
    for name, kw in SCENES.items():
        t0 = time.perf_counter()
        sim = DSMCSimulation(DSMCScene(seed=seed, n_replicas=replicas, **kw)).run()
        keys = {"transient": TRANSIENT, "steady": STEADY, "hcs": HCS}[sim.scene.kind]
        doc["scenes"][name] = {k: list(sim.estimate(k)) for k in keys}
        print(f"{name}: {time.perf_counter() - t0:.0f} s", flush=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")


def compare(a: dict, b: dict) -> list[tuple]:
    """Rows (scene, quantity, old, σ_old, new, σ_new, z) of the scenes both documents hold."""
    rows = []
    for name, qa in a["scenes"].items():
        qb = b["scenes"].get(name, {})
        for k, (va, ea) in qa.items():
            if k not in qb:
                continue
            vb, eb = qb[k]
            comb = math.hypot(ea, eb)
            rows.append((name, k, va, ea, vb, eb, (vb - va) / comb if comb > 0 else math.nan))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("out", type=Path)
    r.add_argument("--replicas", type=int, default=4)
    r.add_argument("--seed", type=int, default=1)
    c = sub.add_parser("compare")
    c.add_argument("old", type=Path)
    c.add_argument("new", type=Path)
    ns = p.parse_args(argv)
    if ns.cmd == "run":
        run(ns.out, ns.replicas, ns.seed)
        return 0
    a, b = (json.loads(x.read_text()) for x in (ns.old, ns.new))
    rows = compare(a, b)
    print(f"old: {a['package']} {a['git']} ({a['threads']} threads, seed {a['seed']}); "
          f"new: {b['package']} {b['git']} ({b['threads']} threads, seed {b['seed']})")
    print(f"| scene | quantity | old | new | z |\n|---|---|---|---|---|")
    for name, k, va, ea, vb, eb, z in rows:
        print(f"| {name} | {k} | {va:.5g} ± {ea:.2g} | {vb:.5g} ± {eb:.2g} | {z:+.2f} |")
    big = [x for x in rows if abs(x[-1]) > 2]
    print(f"{len(big)} of {len(rows)} beyond 2 combined sigma; largest |z| = "
          f"{max(abs(x[-1]) for x in rows):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
