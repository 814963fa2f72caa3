"""Observables of the EDMD reference scenes, to compare two engines statistically.

``python tools/edmd_engine_reference.py OUT.json`` runs the scenes below with the package on
``PYTHONPATH`` and writes T, pressure, P_xy and the collision rate of each, with their block
standard errors; ``--compare A.json B.json`` prints, per observable, the difference of two such
files in units of the combined standard error (|z| < 2 is agreement).  The cell engine's numbers
(commit cf58396) are kept in ``tests/data/edmd_cell_engine_reference.json``; the test
``tests/test_edmd_kernel.py::test_agrees_with_the_cell_engine`` reruns the scenes with the
current engine and compares.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

#: the Carnahan–Starling cases of tests/test_edmd_physics.py, its sheared smooth and rough
#: steady states, and a dense sheared one
SCENES = {
    "cs030": dict(phi=0.30, e_n=1.0, shear_rate=0.0, n_particles=500, equilibrate=200,
                  produce=8000, n_blocks=20, seed=11),
    "cs045": dict(phi=0.45, e_n=1.0, shear_rate=0.0, n_particles=500, equilibrate=200,
                  produce=8000, n_blocks=20, seed=12),
    "sheared": dict(phi=0.5, e_n=0.9, e_t=-1.0, n_particles=500, equilibrate=2000,
                    produce=10000, n_blocks=20, seed=13),
    "rough": dict(phi=0.5, e_n=0.9, e_t=0.4, n_particles=500, equilibrate=1000, produce=5000,
                  n_blocks=20, seed=14),
    "dense": dict(phi=0.6, e_n=0.95, e_t=-1.0, n_particles=500, equilibrate=2000,
                  produce=5000, n_blocks=20, seed=15),
}
OBSERVABLES = ("T", "pressure", "shear_stress", "collision_rate")


def run(names=None) -> dict:
    """Run the scenes (all, or ``names``) and return {scene: {obs: [value, error]}}."""
    from hybridshear.edmd.simulation import Simulation
    from hybridshear.scene import Scene
    out = {}
    for name, kw in SCENES.items():
        if names is not None and name not in names:
            continue
        doc = Simulation(Scene(**kw)).run(progress=False)
        o, e = doc["observables"], doc["errors"]
        out[name] = {k: [float(o[k]), float(e[k])] for k in OBSERVABLES}
        out[name]["overlaps"] = doc["diagnostics"]["overlaps"]
        print(name, doc["status"], out[name], flush=True)
    return out


def z_scores(a: dict, b: dict) -> dict:
    """{scene: {obs: z}}: (a − b) / sqrt(σa² + σb²) over the scenes and observables of both.

    An observable fixed by a conservation law (the elastic T, exact up to rounding: its block
    errors are ~1e-14) is compared to a relative 1e-9 instead: σ is at least 1e-9 |b|.
    """
    z = {}
    for name in a:
        if name not in b:
            continue
        z[name] = {}
        for k in OBSERVABLES:
            (va, ea), (vb, eb) = a[name][k], b[name][k]
            s = max(math.hypot(ea, eb), 1e-9 * abs(vb))
            z[name][k] = (va - vb) / s if s > 0 else (0.0 if va == vb else math.inf)
    return z


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", nargs="?", help="write the observables here (JSON)")
    p.add_argument("--compare", nargs=2, metavar=("A", "B"), help="z-scores of A against B")
    ns = p.parse_args(argv)
    if ns.compare:
        a, b = (json.loads(Path(f).read_text()) for f in ns.compare)
        for name, row in z_scores(a["scenes"], b["scenes"]).items():
            print(f"{name:8s} " + "  ".join(f"{k} {v:+.2f}" for k, v in row.items()))
        return 0
    if not ns.out:
        p.error("give OUT.json or --compare A B")
    try:
        git = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent).stdout.strip()
    except OSError:
        git = None
    doc = {"git": git, "python": sys.version.split()[0], "scenes": run()}
    Path(ns.out).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
