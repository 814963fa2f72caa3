"""``hybridshear dsmc``: run the Enskog DSMC of uniform shear flow and write a result document."""
from __future__ import annotations

import csv
import sys

from hybridshear.checks import warn
from hybridshear.dsmc.scene import DSMCScene
from hybridshear.progress import add_progress_flags


def register(sub) -> None:
    p = sub.add_parser(
        "dsmc", help="Enskog DSMC of inelastic hard spheres in uniform shear flow "
                     "(Montanero & Santos 1997)",
        description="Enskog DSMC (Montanero & Santos) of uniform shear flow: driven (antidrag, bgk) "
                    "runs give the long-time eta*, undriven ones the steady theta and tau_xy, "
                    "shear-rate 0 the homogeneous cooling state.")
    DSMCScene.add_arguments(p, names=[
        "phi", "e_n", "n_particles", "shear_rate", "seed", "equilibrate", "produce", "n_blocks",
        "drive", "dt", "lambda_start", "lambda_window", "lambda_end", "n_replicas",
        "max_collisions"])
    p.add_argument("--json", dest="json_path", default=None, metavar="PATH",
                   help="write the result document here")
    p.add_argument("--series", dest="series_path", default=None, metavar="CSV",
                   help="write the full time series of replica 0 as CSV")
    add_progress_flags(p)
    p.set_defaults(func=main)


def main(ns) -> int:
    from hybridshear.dsmc.simulation import DSMCSimulation
    from hybridshear.io.result import write_result

    scene = DSMCScene.from_args(ns)
    from hybridshear.io.paths import check_paths
    check_paths({"--json": ns.json_path, "--series": ns.series_path},
                text=("--json", "--series"), stdout=("--json",))
    sim = DSMCSimulation(scene).run(progress=ns.progress)
    doc = sim.result()
    print(doc.summary())
    if ns.json_path:
        write_result(ns.json_path, doc)
        if ns.json_path != "-":  # (the document itself is on stdout)
            print(f"  wrote {ns.json_path}")
    if ns.series_path:
        ts = sim.replicas[0].time_series
        from hybridshear.io.atomic import atomic_path
        with atomic_path(ns.series_path) as tmp:
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(list(ts))
                for row in zip(*ts.values()):
                    w.writerow([f"{x:.8g}" for x in row])
        print(f"  wrote {ns.series_path}")
    sys.stdout.flush()
    warn(doc, "hybridshear dsmc")
    return 0
