"""Heap against bucket queue in one process, the same code: collisions per CPU second of
alternated stretches (``python tools/edmd_queue_ab.py SCENES SIZES ROUNDS CHUNK [PER,...]``).

For every scene (``bench.SCENES`` keys) and N one simulation with the 4-ary heap and one with the
bucket queue per bucket size PER (events a bucket, default ``buckets.PER_BUCKET``) are warmed up
(5 collisions per particle), then ``ROUNDS`` stretches of ``CHUNK`` collisions alternate between
them (order reversed every round).  Printed: the medians, their ratio to the heap's and the
median of the paired ratios.  This is how ``simulation.BUCKET_MIN_N`` was chosen.
"""
from __future__ import annotations

import statistics as st
import sys
import time

import numpy as np


def build(n: int, kw: dict, per: int | None):
    """A warmed-up simulation with the heap (``per`` None) or the bucket queue."""
    from hybridshear.edmd import buckets as BQ
    from hybridshear.edmd import simulation as S
    from hybridshear.scene import Scene
    keep = S.BUCKET_MIN_N
    S.BUCKET_MIN_N = 2 ** 62 if per is None else 0
    try:
        sim = S.Simulation(Scene(n_particles=n, **kw))
    finally:
        S.BUCKET_MIN_N = keep
    if per is not None:
        sim.s["qs"][BQ.Q_PER] = per
        sim.s["bh"] = np.full(BQ.bucket_count(n, per) + 1, -1, np.int32)
        sim._predict_all()  # (the queue refilled with these buckets)
    sim.advance_collisions(5 * n // 2)
    return sim


def main(argv: list[str]) -> None:
    from hybridshear.edmd import bench as Bn
    from hybridshear.edmd import buckets as BQ
    if len(argv) < 4:
        raise SystemExit(__doc__)
    scenes, sizes = argv[0].split(","), [int(x) for x in argv[1].split(",")]
    rounds, chunk = int(argv[2]), int(argv[3])
    pers = [int(x) for x in argv[4].split(",")] if len(argv) > 4 else [BQ.PER_BUCKET]
    for n in sizes:
        for key in scenes:
            sims = {"heap": build(n, Bn.SCENES[key][1], None)}
            for p in pers:
                sims[f"buckets of {p}"] = build(n, Bn.SCENES[key][1], p)
            names = list(sims)
            r: dict = {k: [] for k in names}
            for k in range(rounds):
                for name in (names if k % 2 == 0 else names[::-1]):
                    c0 = time.process_time()
                    sims[name].advance_collisions(chunk)
                    r[name].append(chunk / max(time.process_time() - c0, 1e-9))
            h = st.median(r["heap"])
            out = f"{key:8s} N={n}: heap {h:.4g}"
            for name in names[1:]:
                b = st.median(r[name])
                paired = st.median(x / y for x, y in zip(r[name], r["heap"]))
                out += f" | {name} {b:.4g} ({b / h:.3f}, paired {paired:.3f})"
            print(out + " coll/cpu s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
