"""Run a fixed set of EDMD scenes and write their result documents and H5MD frames, to compare
two versions of the package bit for bit (``python tools/edmd_identity.py OUT``, then
``python tools/edmd_identity.py --compare A B``).

Scenes: smooth and rough sheared, elastic equilibrium, driven (anti-drag), each plain, and a
smooth and a rough sheared one of N = 4000 (the prefetching paths of the kernel); the sheared
ones also with H5MD frames and with a checkpoint, stopped and resumed.  ``--resume-from
DIR`` resumes the checkpoints another version wrote (cross-version resume).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

SCENES = {
    "smooth": dict(phi=0.5, e_n=0.9, n_particles=108, equilibrate=30, produce=120, n_blocks=4,
                   seed=3),
    "rough": dict(phi=0.45, e_n=0.8, e_t=0.4, n_particles=108, equilibrate=30, produce=120,
                  n_blocks=4, seed=4),
    "equilibrium": dict(phi=0.4, e_n=1.0, shear_rate=0.0, n_particles=256, equilibrate=20,
                        produce=60, n_blocks=4, seed=5),
    "driven": dict(phi=0.3, e_n=0.8, n_particles=108, drive="antidrag", drive_interval=0.3,
                   equilibrate=20, seed=5, lambda_start=0.045, lambda_window=0.03,
                   lambda_end=0.025),
    # N >= PREFETCH_MIN_N: the kernel's prefetching paths
    "large": dict(phi=0.5, e_n=0.9, n_particles=4000, equilibrate=10, produce=20, n_blocks=4,
                  seed=6),
    "large_rough": dict(phi=0.5, e_n=0.9, e_t=0.5, n_particles=4000, equilibrate=10, produce=20,
                        n_blocks=4, seed=7),
}
WITH_OUTPUTS = ("smooth", "rough", "equilibrium", "large")


def _keep(doc: dict) -> dict:
    return {k: doc.get(k) for k in ("status", "reason", "observables", "errors")} | {
        "time": doc["diagnostics"]["time"], "collisions": doc["cost"]["collisions"]}


def run_all(out: Path, resume_from: Path | None) -> None:
    from hybridshear.edmd.scene import EDMDScene
    from hybridshear.edmd.simulation import Simulation
    out.mkdir(parents=True, exist_ok=True)
    docs = {}
    for name, kw in SCENES.items():
        docs[name] = _keep(Simulation(EDMDScene(**kw)).run(progress=False))
        print(name, docs[name]["status"], flush=True)
        if name not in WITH_OUTPUTS:
            continue
        sim = Simulation(EDMDScene(**kw))
        docs[name + "+h5md"] = _keep(sim.run(h5md=out / f"{name}.h5", frame_every=0.7,
                                             progress=False))
        ck = out / f"{name}.ck"
        sim = Simulation(EDMDScene(**kw))
        stop = sim.plan.blocks[1] + 77
        sim.run(checkpoint=ck, checkpoint_every=7, h5md=out / f"{name}_ck.h5", frame_every=0.7,
                progress=False, stop_after=stop)
        (out / f"{name}_stopped.ck").write_bytes(ck.read_bytes())
        res = Simulation.from_checkpoint(ck)
        docs[name + "+resumed"] = _keep(res.run(checkpoint=ck, h5md=out / f"{name}_ck.h5",
                                                frame_every=0.7, progress=False))
        if resume_from is not None:
            other = resume_from / f"{name}_stopped.ck"
            res = Simulation.from_checkpoint(other)
            docs[name + "+cross"] = _keep(res.run(progress=False))
    (out / "docs.json").write_text(json.dumps(docs, indent=1, sort_keys=True))


def compare(a: Path, b: Path) -> int:
    import h5py
    import numpy as np
    da = json.loads((a / "docs.json").read_text())
    db = json.loads((b / "docs.json").read_text())
    bad = 0
    for k in sorted(set(da) | set(db)):
        if k not in da or k not in db:
            print(f"{k:24s} only in {'A' if k in da else 'B'}")
            continue
        same = da[k] == db[k]
        bad += not same
        print(f"{k:24s} {'identical' if same else 'DIFFERENT'}")
    # resumed = uninterrupted, within each version
    for d, tag in ((da, "A"), (db, "B")):
        for name in WITH_OUTPUTS:
            for suffix in ("+resumed", "+cross"):
                if name + suffix in d:
                    same = d[name + suffix] == d[name]
                    bad += not same
                    print(f"{tag}: {name}{suffix} vs uninterrupted "
                          f"{'identical' if same else 'DIFFERENT'}")
    def datasets(path):
        # the particles group is particles/all in files before 7521fb6, particles/trajectory after
        out = {}
        with h5py.File(path, "r") as f:
            def visit(name, obj):
                if isinstance(obj, h5py.Dataset):
                    out[name.replace("particles/all/", "particles/trajectory/")] = obj[()]
            f.visititems(visit)
        return out

    for h5 in sorted(p.name for p in a.glob("*.h5")):
        xa, xb = datasets(a / h5), datasets(b / h5)
        diff = sorted(k for k in set(xa) | set(xb)
                      if k not in xa or k not in xb or not np.array_equal(xa[k], xb[k]))
        n = xa["particles/trajectory/position/value"].shape[0]
        bad += bool(diff)
        print(f"{h5:24s} {n} frames, {len(xa)} datasets: "
              f"{'all identical' if not diff else 'DIFFERENT: ' + ', '.join(diff)}")
    print("ALL IDENTICAL" if not bad else f"{bad} DIFFERENCES")
    return 1 if bad else 0


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("out", nargs="?")
    p.add_argument("--compare", nargs=2, type=Path)
    p.add_argument("--resume-from", type=Path)
    p.add_argument("--event-step", type=int, help="force kernel calls of this many events "
                   "(versions with an event bound) to check that splitting is neutral")
    ns = p.parse_args()
    if ns.event_step:
        import hybridshear.edmd.simulation as S
        S.EVENT_STEP = (ns.event_step,) * 3
    if ns.compare:
        sys.exit(compare(*ns.compare))
    run_all(Path(ns.out), ns.resume_from)
