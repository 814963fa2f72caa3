#!/usr/bin/env python
"""Seed 001 (Kumaran 2009) Figs 3–4 by event-driven MD: shear ordering against box size and seed.

Kumaran (2009) §3.1: in a sheared box of 256 smooth spheres Q6 and q6 rise sharply (shear
ordering) for e_n ≥ 0.9 at φ ≳ 0.5 and fall again at higher φ; with 500 spheres only e_n = 0.98
orders, and with 1372 nothing does (Fig. 3, smooth; Fig. 4, rough, N = 500).  The paper ran one
box per point; here every (N, e_n, φ) is run with several seeds, because whether a small box
orders within the run is a matter of chance (Fig. 5's N = 256, φ = 0.58 box did not order with
seed 1).

Protocol: the paper's (FCC start, 2×10⁴ + 2×10⁴ collisions per particle, 20 blocks), one sweep-store
point per (N, e_n, e_t, φ, seed) in ``OUT/store`` (resumable: a rerun skips finished points; the
N = 500, seed 1 points of ``workflows/results/kumaran2009_table2/store``, the same scenes, are
copied, not rerun).  The points run in tiers, most telling first, so that an interrupted run is
already useful:

1. smooth e_n = 0.9, φ = 0.58 (Fig. 5's small box): N = 256, seeds 1–5, and N = 108, seeds 1–3
   (a smaller box, should no N = 256 seed order);
2. N = 256, smooth e_n = 0.98 and 0.9, φ = 0.54 … 0.60, seeds 1–3;
3. N = 500, the same, seeds 1–3;
4. N = 1372, smooth e_n = 0.98 and 0.9, φ = 0.56, 0.58, seeds 1–3;
5. the rest of Fig. 3 (e_n = 0.95, 0.8; φ = 0.50, 0.52, 0.62) at N = 256 and 500, seeds 1–3, and
   Fig. 4 (rough e_t = 1, N = 500, e_n = 0.98 … 0.8, φ = 0.54 … 0.58, seeds 1–3).

Outputs: ``order.csv`` (every point: N, e_n, e_t, φ, seed, Q6, q6 with errors, status, CPU),
``fig03_order_smooth.png`` (Q6, q6 against φ, one marker per seed, N by colour),
``fig04_order_rough.png`` and ``report.md`` (per N and seed: which boxes order, Q6 > 0.1).

Usage: ``python workflows/kumaran2009_ordering.py [OUT] [--tier K] [--n N …] [--until HH:MM]
[--no-run]``: ``--n`` runs only the points of these box sizes (of the tiers up to K), ``--until``
starts no new point after that time (the running point finishes; a rerun resumes).
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from hybridshear.io.rows import write_rows
from hybridshear.scene import Scene
from hybridshear.sweep.point import run_point
from hybridshear.sweep.store import Store, scene_hash
from hybridshear.workflow.protocol import deadline, out_folder
from hybridshear.workflow.sheared_states import Q6_RANDOM

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE / "results" / "kumaran2009_ordering"
#: the N = 500, seed 1 points of the Table 1/2 sweep (the same scenes)
TABLE2_STORE = HERE / "results" / "kumaran2009_table2" / "store"
RUN = dict(equilibrate=2e4, produce=2e4, n_blocks=20)
SEEDS = (1, 2, 3)


def tiers() -> list[list[tuple[int, float, float, float, int]]]:
    """(N, e_n, e_t, φ, seed) of each tier (module docstring)."""
    dense = (0.54, 0.56, 0.58, 0.60)
    t1 = ([(256, 0.9, -1.0, 0.58, s) for s in (1, 2, 3, 4, 5)]
          + [(108, 0.9, -1.0, 0.58, s) for s in SEEDS])
    t2 = [(256, a, -1.0, p, s) for s in SEEDS for a in (0.98, 0.9) for p in dense]
    t3 = [(500, a, -1.0, p, s) for s in SEEDS for a in (0.98, 0.9) for p in dense]
    t4 = [(1372, a, -1.0, p, s) for s in SEEDS for a in (0.98, 0.9) for p in (0.56, 0.58)]
    t5 = ([(n, a, -1.0, p, s) for s in SEEDS for n in (256, 500) for a in (0.95, 0.8)
           for p in (0.50, 0.52) + dense + (0.62,) if not (a == 0.8 and p > 0.60)]
          + [(n, a, -1.0, p, s) for s in SEEDS for n in (256, 500) for a in (0.98, 0.9)
             for p in (0.50, 0.52, 0.62)]
          + [(500, a, 1.0, p, s) for s in SEEDS for a in (0.98, 0.95, 0.9, 0.8)
             for p in (0.54, 0.56, 0.58)])
    seen: set = set()
    out = []
    for t in (t1, t2, t3, t4, t5):
        out.append([k for k in t if not (k in seen or seen.add(k))])
    return out


def scene(n: int, e_n: float, e_t: float, phi: float, seed: int) -> Scene:
    return Scene(phi=phi, e_n=e_n, e_t=e_t, n_particles=n, seed=seed, **RUN)


def adopt(store: Store, key: str) -> None:
    """Copy the point's document from the Table 2 store (the same scene) if this store lacks it."""
    src = TABLE2_STORE / f"{key}.json"
    if store.status(key) == "new" and src.exists():
        store.root.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, store.result_path(key))


def run(store: Store, sc: Scene) -> dict | None:
    """The point's document: from the store, copied from the Table 2 store, or computed."""
    d = sc.to_dict()
    key = scene_hash(d)
    adopt(store, key)
    s = run_point("edmd", d, str(store.root))
    doc = store.read(key)
    if doc is not None and s["outcome"] not in ("done", "done-warning", "done-failed"):
        o = doc["observables"]
        print(f"  N={sc.n_particles} e_n={sc.e_n:g} e_t={sc.e_t:g} phi={sc.phi:g} "
              f"seed={sc.seed}: {s['outcome']} Q6 = {o.get('Q6', float('nan')):.3f} "
              f"q6 = {o.get('q6', float('nan')):.3f} [{doc['cost']['cpu_s']:.0f} cpu s]",
              flush=True)
    return doc


def rows_of(store: Store, keys) -> list[dict]:
    rows = []
    for k in keys:
        doc = store.read(scene_hash(scene(*k).to_dict()))
        if doc is None:
            continue
        o, e = doc["observables"], doc["errors"]
        rows.append({"N": k[0], "e_n": k[1], "e_t": k[2], "phi": k[3], "seed": k[4],
                     "status": doc["status"], "Q6": o.get("Q6"), "Q6_err": e.get("Q6"),
                     "q6": o.get("q6"), "q6_err": e.get("q6"),
                     "ordered": bool((o.get("Q6") or 0) > Q6_RANDOM),
                     "cpu_s": doc["cost"].get("cpu_s")})
    return sorted(rows, key=lambda r: (r["e_t"], r["N"], -r["e_n"], r["phi"], r["seed"]))


def figure(path: Path, rows: list[dict], rough: bool) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    marks = {0.98: "D", 0.95: "<", 0.9: ">", 0.8: "v"}
    colours = {108: "C1", 256: "C0", 500: "C3", 1372: "C2"}
    sel = [r for r in rows if (r["e_t"] == 1.0) == rough and r["status"] != "failed"]
    for ax, key in zip(axes, ("Q6", "q6")):
        for (n, a) in sorted({(r["N"], r["e_n"]) for r in sel}):
            rr = [r for r in sel if r["N"] == n and r["e_n"] == a and r[key] is not None]
            if not rr:
                continue
            jitter = np.array([(r["seed"] - 2) * 0.0015 for r in rr])
            ax.plot(np.array([r["phi"] for r in rr]) + jitter, [r[key] for r in rr], marks[a],
                    color=colours[n], mfc="none" if n == 256 else colours[n], ms=5,
                    label=f"N={n} e_n={a:g}")
        ax.axhline(Q6_RANDOM, color="0.6", ls=":", lw=0.8)
        ax.set(xlabel="φ", ylabel=key + (" (eq. 3.3)" if key == "Q6" else " (eq. 3.2)"))
    axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle(("Fig. 4: rough e_t = 1" if rough else "Fig. 3: smooth") +
                 " — one marker per seed (seeds 1–5 offset in φ); dotted: Q6 = 0.1")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(path: Path, rows: list[dict], planned: int) -> None:
    L = ["# Seed 001 Figs 3–4: shear ordering against box size and seed (EDMD)", "",
         f"Command: `python workflows/kumaran2009_ordering.py` (tiers in the script's docstring); "
         f"{len(rows)} of {planned} planned points in the store; a point 'orders' when "
         f"Q6 > {Q6_RANDOM:g}.", "",
         "Paper (§3.1, Figs 3–4): N = 256 orders for e_n ≥ 0.9 at φ ≳ 0.5 (then disorders at "
         "higher φ); N = 500 only for e_n = 0.98; N = 1372 not at all.", "",
         "| N | e_n | e_t | φ | seed | Q6 | q6 | orders |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['N']} | {r['e_n']:g} | {r['e_t']:g} | {r['phi']:g} | {r['seed']} | "
                 + (f"{r['Q6']:.3f} ± {r['Q6_err']:.3f} | {r['q6']:.3f} | "
                    f"{'**yes**' if r['ordered'] else 'no'} |" if r["Q6"] is not None
                    else f"– | – | {r['status']} |"))
    L += ["", "Per N: boxes that order / boxes run:", ""]
    for n in sorted({r["N"] for r in rows}):
        rr = [r for r in rows if r["N"] == n and r["Q6"] is not None]
        L.append(f"* N = {n}: {sum(r['ordered'] for r in rr)} of {len(rr)}"
                 + (" — " + ", ".join(f"e_n={r['e_n']:g} e_t={r['e_t']:g} φ={r['phi']:g} "
                                      f"seed {r['seed']} (Q6 {r['Q6']:.2f})"
                                      for r in rr if r["ordered"]) if any(
                     r["ordered"] for r in rr) else ""))
    path.write_text("\n".join(L) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--tier", type=int, default=5, choices=range(1, 6),
                    help="run the tiers up to this one (default all five)")
    ap.add_argument("--n", type=int, nargs="+", default=None, choices=(108, 256, 500, 1372),
                    help="run only the points of these box sizes (default every N)")
    ap.add_argument("--until", default=None,
                    help="start no new point after this local time (HH:MM)")
    ap.add_argument("--no-run", action="store_true", help="only tabulate and draw the store")
    ns = ap.parse_args(argv)
    try:
        until = deadline(ns.until)
        out_folder(ns.out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    store = Store(ns.out / "store")
    keys = [k for t in tiers()[: ns.tier] for k in t if ns.n is None or k[0] in ns.n]
    if not ns.no_run:
        for k in keys:
            if until is not None and time.time() > until:
                print("ordering: stopped at the deadline", file=sys.stderr)
                break
            run(store, scene(*k))
    allkeys = [k for t in tiers() for k in t]
    for k in allkeys:
        adopt(store, scene_hash(scene(*k).to_dict()))
    rows = rows_of(store, allkeys)
    write_rows(ns.out / "order.csv", rows, float_format="{:.6g}")
    figure(ns.out / "fig03_order_smooth.png", rows, rough=False)
    figure(ns.out / "fig04_order_rough.png", rows, rough=True)
    report(ns.out / "report.md", rows, len(allkeys))
    print(json.dumps({"points": len(rows), "planned": len(allkeys),
                      "ordered": sum(r["ordered"] for r in rows)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
