"""CPU seconds of the Table 2 protocol sweep (``workflows/kumaran2009.py``), estimated from a few
timed points.

The sweep is :func:`kumaran2009.table2_scenes` of the full protocol: N = 500, 2×10⁴ + 2×10⁴
collisions per particle, smooth and rough (e_t = 1) families at every e_n from φ = 0.40 up to the
paper's φ_max.  ``REPS`` representative points (per contact model, φ at spread quantiles of that
model's points, the families taken in turn) are run as the sweep runs them (``Simulation.run``:
equilibration plain, production with the accumulators, blocks and checks on), but ``--per``
collisions per particle in each phase (default 2000 + 2000).  Each point's CPU seconds per
collision (this process's CPU time: the single-core cost on a shared machine) then stands for
every sweep point of its contact model whose φ is nearest (ties: nearest e_n), times that point's
collisions ((equilibrate + produce) N/2); the sum is the estimate.  Printed: the representatives
with their cost, how many sweep points each stands for, the scaled total, and the CPU seconds the
sweep's store recorded for the points it holds (``--store-csv``, the sweep's ``points.csv``), as
a cross-check of the scaling.

``--base DIR``: also time a second engine version (a copy of the package renamed
``hybridshear_base``, made as ``tools/edmd_ab.py`` says) in the same process, the two versions
alternated point by point (order reversed every other point), and print the ratio.

Usage: ``python tools/table2_cost.py [--base DIR] [--per 2000] [--rounds 1]``.
"""
from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import statistics as st
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: representative points per contact model (smooth, rough e_t = 1)
REPS = 4
#: where in each model's φ-sorted list of sweep points the representatives sit
QUANTILES = (0.05, 0.4, 0.7, 0.95)


def _workflow():
    spec = importlib.util.spec_from_file_location("kumaran2009", ROOT / "workflows" /
                                                  "kumaran2009.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def representatives(sweep: list) -> list:
    """``REPS`` points per contact model at the ``QUANTILES`` of its φ-sorted points, the
    families (e_n) taken in turn so that several are represented."""
    out = []
    for rough in (False, True):
        pts = sorted((s for s in sweep if (s.e_t == 1.0) == rough), key=lambda s: (s.phi, s.e_n))
        fams = sorted({s.e_n for s in pts})
        for k, q in enumerate(QUANTILES):
            phi = pts[min(int(q * len(pts)), len(pts) - 1)].phi
            want = fams[(k * 2 + (1 if rough else 0)) % len(fams)]
            # the point of that φ in the wanted family, else the nearest family having that φ
            same = [s for s in pts if abs(s.phi - phi) < 1e-9]
            out.append(min(same, key=lambda s: abs(s.e_n - want)))
    return out


def assign(sweep: list, reps: list) -> list[int]:
    """Index of the representative standing for every sweep point: same contact model, nearest
    φ, then nearest e_n."""
    idx = []
    for s in sweep:
        cand = [k for k, r in enumerate(reps) if (r.e_t == 1.0) == (s.e_t == 1.0)]
        idx.append(min(cand, key=lambda k: (round(abs(reps[k].phi - s.phi), 9),
                                            abs(reps[k].e_n - s.e_n))))
    return idx


def collisions(s) -> float:
    return (s.equilibrate + s.produce) * s.n_particles / 2.0


def time_point(simulation_cls, scene_cls, scene, per: float) -> tuple[float, int]:
    """CPU seconds and collisions of one run of ``scene`` shortened to ``per`` + ``per``
    collisions per particle (the sweep's blocks and accounting otherwise)."""
    d = scene.to_dict()
    d.update(equilibrate=per, produce=per)
    sim = simulation_cls(scene_cls.from_dict(d))
    c0 = time.process_time()
    doc = sim.run(progress=False)
    cpu = time.process_time() - c0
    # the checks may warn on so short a run (its steadiness and decorrelation are not the
    # point here); a run that did not finish is an error
    if doc.get("status") not in ("ok", "warning"):
        raise SystemExit(f"point phi={scene.phi} e_n={scene.e_n} e_t={scene.e_t}: run ended "
                         f"{doc.get('status')} ({doc.get('reason')})")
    return cpu, int(sim.collisions)


def recorded(csv_path: Path, sweep: list) -> dict[int, float]:
    """CPU seconds the store recorded, by index of the sweep points it holds (finished, edmd)."""
    if not csv_path.is_file():
        return {}
    where = {(round(s.phi, 6), s.e_n, s.e_t, s.n_particles, s.equilibrate, s.produce): m
             for m, s in enumerate(sweep)}
    out = {}
    with csv_path.open() as fh:
        for row in csv.DictReader(fh):
            try:
                key = (round(float(row["phi"]), 6), float(row["e_n"]), float(row["e_t"]),
                       int(row["n_particles"]), float(row["equilibrate"]), float(row["produce"]))
                cpu = float(row["cost_cpu_s"])
            except (KeyError, ValueError):
                continue
            if key in where and row.get("method") == "edmd":
                out[where[key]] = cpu
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--base", help="directory holding hybridshear_base (the version to compare)")
    p.add_argument("--per", type=float, default=2000.0,
                   help="collisions per particle of each phase of a timed point (default 2000)")
    p.add_argument("--rounds", type=int, default=1, help="timed runs per point and version")
    p.add_argument("--store-csv", type=Path,
                   default=ROOT / "workflows" / "results" / "kumaran2009_table2" / "points.csv",
                   help="the sweep's points.csv (recorded cost, for comparison)")
    ns = p.parse_args(argv)
    if not (math.isfinite(ns.per) and ns.per >= 10):
        p.error(f"--per {ns.per} is invalid: allowed a number >= 10")
    if ns.rounds < 1:
        p.error(f"--rounds {ns.rounds} is invalid: allowed an integer >= 1")
    versions = {}
    if ns.base is not None:
        if not (Path(ns.base) / "hybridshear_base" / "__init__.py").is_file():
            p.error(f"--base {ns.base}: holds no hybridshear_base package; allowed a folder "
                    "made as tools/edmd_ab.py says")
        sys.path.insert(0, ns.base)
        import hybridshear_base.edmd.scene as ScB
        import hybridshear_base.edmd.simulation as SB
        versions["base"] = (SB.Simulation, ScB.Scene)
    import hybridshear.edmd.scene as ScN
    import hybridshear.edmd.simulation as SN
    versions["new"] = (SN.Simulation, ScN.Scene)

    wf = _workflow()
    sweep = wf.table2_scenes(wf.protocol(False))
    reps = representatives(sweep)
    who = assign(sweep, reps)
    print(f"Table 2 sweep: {len(sweep)} points, {sum(map(collisions, sweep)):.3g} collisions; "
          f"{len(reps)} representatives timed at {ns.per:g} + {ns.per:g} collisions per particle "
          f"(production accounting on), {ns.rounds} run(s) each")
    # warm the compiled kernels of every version outside the timing
    for sim_cls, sc_cls in versions.values():
        time_point(sim_cls, sc_cls, reps[0], 10.0)
    cost = {v: [] for v in versions}
    order = list(versions)
    hdr = f"{'phi':>5s} {'e_n':>5s} {'e_t':>5s} {'stands for':>10s}"
    for v in order:
        hdr += f" {v + ' us/coll':>14s}"
    if "base" in versions:
        hdr += f" {'speed-up':>9s}"
    print(hdr)
    for k, r in enumerate(reps):
        per_v = {v: [] for v in versions}
        for q in range(ns.rounds):
            for v in (order if (k + q) % 2 == 0 else order[::-1]):
                cpu, ncoll = time_point(*versions[v], r, ns.per)
                per_v[v].append(cpu / ncoll)
        line = f"{r.phi:5.2f} {r.e_n:5.2f} {r.e_t:5.1f} {who.count(k):10d}"
        for v in order:
            c = st.median(per_v[v])
            cost[v].append(c)
            line += f" {c * 1e6:14.3f}"
        if "base" in versions:
            line += f" {cost['base'][-1] / cost['new'][-1]:9.3f}"
        print(line, flush=True)
    tot = {v: sum(cost[v][who[m]] * collisions(s) for m, s in enumerate(sweep)) for v in versions}
    print("scaled: sweep CPU s = sum over the sweep's points of (CPU s per collision of its "
          "representative) x (its collisions)")
    for v in order:
        print(f"  {v}: {tot[v]:8.0f} CPU s  ({tot[v] / 3600:.2f} CPU h)")
    if "base" in versions:
        print(f"  speed-up base/new: {tot['base'] / tot['new']:.3f}")
    rec = recorded(ns.store_csv, sweep)
    if rec:
        held = {v: sum(cost[v][who[m]] * collisions(sweep[m]) for m in rec) for v in versions}
        print(f"recorded in {ns.store_csv}: {sum(rec.values()):.0f} CPU s over the {len(rec)} "
              f"of the {len(sweep)} points it holds (the engine and machine load of the day "
              f"they ran); scaled over the same points: "
              + ", ".join(f"{v} {held[v]:.0f}" for v in order))
    return 0


if __name__ == "__main__":
    sys.exit(main())
