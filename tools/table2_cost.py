"""CPU seconds of the Table 2 protocol sweep (``workflows/kumaran2009.py``), estimated from a few
timed points.

The sweep is :func:`kumaran2009.table2_scenes` of the full protocol: N = 500, 2×10⁴ + 2×10⁴
collisions per particle, smooth and rough (e_t = 1) families at every e_n from φ = 0.40 up to the
paper's φ_max.  ``REPS`` representative points (per contact model, φ at spread quantiles of that
model's points, the families taken in turn) are run as the sweep runs them (``Simulation.run``
with its checkpoint every produce/10, then the result written to a store: equilibration plain,
production with the accumulators, blocks, mode samples and checks on), but ``--per`` collisions
per particle in each phase (default 2000 + 2000).  Each point's CPU time (this process's: the
single-core cost on a shared machine) is split into the event loop's (the kernel calls) and the
rest.  The rest is per run, not per collision: the start, 21 checkpoints, 80 mode samples, 20
block closes, the checks and the store write do not grow with the run length (the interval of
each scales with it).  Each representative stands for every sweep point of its contact model
whose φ is nearest (ties: nearest e_n); the estimate is the sum over the sweep's points of
(its representative's kernel CPU s per collision) × (its collisions, (equilibrate + produce) N/2)
+ (its representative's per-run CPU s).  Printed: the representatives with their cost, how many
sweep points each stands for, the estimate, the same with the whole CPU scaled by the collisions
(``linear``: the estimate of earlier versions of this tool, which counts the per-run part once
per ``--per`` stretch, about ten times at the default), and the CPU seconds the sweep's store
recorded for the points it holds (``--store-csv``, the sweep's ``points.csv``), as a cross-check.
With ``--per 20000`` the points run at the protocol's full length and the two estimates are
the same; at shorter ``--per`` the per-run part misses the per-call overhead of the extra kernel
calls of a full run (about 30 µs each: 0.17-0.21 s per run at 2000, 0.20-0.30 s at 20000).

``--base DIR``: also time a second engine version (a copy of the package renamed
``hybridshear_base``, made as ``tools/edmd_ab.py`` says) in the same process, the two versions
alternated point by point (order reversed every other point), and print the ratio; the copy's
kernel containers get names of their own (:func:`distinct_containers`; its kernels compile
once for them).

Usage: ``python tools/table2_cost.py [--base DIR] [--per 2000] [--rounds 1]``.
"""
from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import statistics as st
import sys
import tempfile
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


def distinct_containers(layout, suffix: str) -> None:
    """Give a second package copy's kernel containers (``layout.CONTAINERS``, namedtuples) class
    names of their own.  With two copies loaded, Numba dispatches the kernels of the copy whose
    containers it met second 10-25 times slower (0.35-0.9 ms a call against 0.02-0.035 ms,
    measured here), which charges that copy ~4 % more CPU at the default ``--per``, identical
    code or not.  Renaming removes it for ``close_block`` and ``snapshot`` but not for
    ``run_events`` (still 0.42 ms against 0.02 ms a call for the copy imported second, "new"):
    the comparison keeps a bias of about 0.4 ms per kernel call against "new" (~2-4 %); a null
    run (``--base`` a copy of the same code) measures it."""
    from collections import namedtuple
    new = tuple(namedtuple(c.__name__ + suffix, c._fields) for c in layout.CONTAINERS)
    for old, c in zip(layout.CONTAINERS, new):
        setattr(layout, old.__name__, c)
    layout.CONTAINERS = new


def time_point(simulation_cls, scene_cls, store_cls, scene, per: float
               ) -> tuple[float, float, int]:
    """CPU seconds in all and in the event loop, and collisions, of one run of ``scene``
    shortened to ``per`` + ``per`` collisions per particle, as the sweep runs it (its blocks,
    accounting, checkpoints, mode samples and checks otherwise; the document written to a
    store)."""
    d = scene.to_dict()
    d.update(equilibrate=per, produce=per)
    c0 = time.process_time()
    sim = simulation_cls(scene_cls.from_dict(d))
    kern = [0.0]
    events = sim._events

    def timed(*a, **kw):   # the kernel calls of this run (every version calls them so)
        c = time.process_time()
        try:
            return events(*a, **kw)
        finally:
            kern[0] += time.process_time() - c

    sim._events = timed
    with tempfile.TemporaryDirectory() as tmp:
        doc = sim.run(progress=False, checkpoint=Path(tmp) / "point.ck")
        store_cls(Path(tmp) / "store").write("point", doc)
        cpu = time.process_time() - c0
    # the checks may warn on so short a run (its steadiness and decorrelation are not the
    # point here); a run that did not finish is an error
    if doc.get("status") not in ("ok", "warning"):
        raise SystemExit(f"point phi={scene.phi} e_n={scene.e_n} e_t={scene.e_t}: run ended "
                         f"{doc.get('status')} ({doc.get('reason')})")
    return cpu, kern[0], int(sim.collisions)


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
        import hybridshear_base.edmd.layout as LB
        import hybridshear_base.edmd.scene as ScB
        distinct_containers(LB, "Base")
        import hybridshear_base.edmd.simulation as SB
        import hybridshear_base.sweep.store as StB
        versions["base"] = (SB.Simulation, ScB.Scene, StB.Store)
    import hybridshear.edmd.scene as ScN
    import hybridshear.edmd.simulation as SN
    import hybridshear.sweep.store as StN
    versions["new"] = (SN.Simulation, ScN.Scene, StN.Store)

    wf = _workflow()
    sweep = wf.table2_scenes(wf.protocol(False))
    reps = representatives(sweep)
    who = assign(sweep, reps)
    print(f"Table 2 sweep: {len(sweep)} points, {sum(map(collisions, sweep)):.3g} collisions; "
          f"{len(reps)} representatives timed at {ns.per:g} + {ns.per:g} collisions per particle "
          f"(production accounting on), {ns.rounds} run(s) each")
    # warm the compiled kernels of every version outside the timing
    for v in versions.values():
        time_point(*v, reps[0], 10.0)
    kern = {v: [] for v in versions}    # kernel CPU s per collision, per representative
    fixed = {v: [] for v in versions}   # the rest of a run's CPU s, per representative
    lin = {v: [] for v in versions}     # all CPU s per collision (the linear estimate)
    order = list(versions)
    hdr = f"{'phi':>5s} {'e_n':>5s} {'e_t':>5s} {'stands for':>10s}"
    for v in order:
        hdr += f" {v + ' us/coll':>14s} {v + ' per-run s':>15s}"
    if "base" in versions:
        hdr += f" {'speed-up':>9s}"
    print(hdr)
    for k, r in enumerate(reps):
        per_v = {v: [] for v in versions}
        for q in range(ns.rounds):
            for v in (order if (k + q) % 2 == 0 else order[::-1]):
                per_v[v].append(time_point(*versions[v], r, ns.per))
        line = f"{r.phi:5.2f} {r.e_n:5.2f} {r.e_t:5.1f} {who.count(k):10d}"
        for v in order:
            kern[v].append(st.median(kc / n for _, kc, n in per_v[v]))
            fixed[v].append(st.median(c - kc for c, kc, _ in per_v[v]))
            lin[v].append(st.median(c / n for c, _, n in per_v[v]))
            line += f" {kern[v][-1] * 1e6:14.3f} {fixed[v][-1]:15.3f}"
        if "base" in versions:
            cb = kern["base"][-1] * collisions(r) + fixed["base"][-1]
            cn = kern["new"][-1] * collisions(r) + fixed["new"][-1]
            line += f" {cb / cn:9.3f}"
        print(line, flush=True)

    def total(v, points):
        return sum(kern[v][who[m]] * collisions(sweep[m]) + fixed[v][who[m]] for m in points)

    def linear(v, points):
        return sum(lin[v][who[m]] * collisions(sweep[m]) for m in points)

    every = range(len(sweep))
    tot = {v: total(v, every) for v in versions}
    print("estimate: sweep CPU s = sum over the sweep's points of (kernel CPU s per collision of "
          "its representative) x (its collisions) + (its representative's per-run CPU s)")
    for v in order:
        tk = sum(kern[v][who[m]] * collisions(sweep[m]) for m in every)
        print(f"  {v}: {tot[v]:8.0f} CPU s  ({tot[v] / 3600:.2f} CPU h; event loop {tk:.0f}, "
              f"per-run {tot[v] - tk:.0f});  linear (all CPU scaled by the collisions): "
              f"{linear(v, every):.0f}")
    if "base" in versions:
        print(f"  speed-up base/new: {tot['base'] / tot['new']:.3f} (linear "
              f"{linear('base', every) / linear('new', every):.3f})")
    rec = recorded(ns.store_csv, sweep)
    if rec:
        held = {v: total(v, rec) for v in versions}
        print(f"recorded in {ns.store_csv}: {sum(rec.values()):.0f} CPU s over the {len(rec)} "
              f"of the {len(sweep)} points it holds (the engine and machine load of the day "
              f"they ran); scaled over the same points: "
              + ", ".join(f"{v} {held[v]:.0f}" for v in order))
    return 0


if __name__ == "__main__":
    sys.exit(main())
