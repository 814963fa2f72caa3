"""Seed 001 Table 1 past the paper's φ_max: the grid of each family and the walk in φ.

A family's stability limit φ_max is the last φ of its grid before its lowest point that the
checks reject (:func:`stops`).  The grid (:func:`table1_grid`) is the protocol's 0.01 grid up to
the paper's φ_max, refined to steps of :data:`PHI_T1_STEP` from :data:`PHI_T1_FINE_FROM` on and
continued in those steps up to :data:`PHI_T1_TOP`.  The walk (:func:`walk_next`) starts at the
paper's φ_max and finishes each family with the fewest runs: up one grid step at a time while the
points pass, and once a point fails, down to the grid point just below the lowest failure if that
is not run yet (a failure at or below the paper's φ_max).  Nothing above a family's lowest failure
is run, and nothing below the start except that neighbour and, for the e_t = e_n families (which
the Table 2 sweep did not run), their eq. 3.25 fit range :data:`PHI_FIT_FIRST`.  The points below
the start are taken from the Table 2 sweep (smooth, e_t = 1: every 0.01 from 0.40); a failure among
them would be the family's lowest one.  :func:`table1_next` orders the points still to run (the
families take turns) and :func:`run_table1` runs them one at a time through the sweep store, so an
interrupted walk resumes where it stopped.

``pr`` is the workflow's protocol: a mapping with the run lengths ``equilibrate``, ``produce``
(collisions per particle), ``n_blocks`` and the φ grid ``phi`` (steps of 0.01).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, run_sweep, scene_hash
from hybridshear.workflow.sheared_paper import FAMILIES, paper_top

#: Table 1 past the paper: steps in φ beyond the paper's φ_max, up to this φ
PHI_T1_STEP = 0.005
PHI_T1_TOP = 0.635   # φ < 0.64 (random close packing) is the scene's own bound
#: the grid is refined to steps of PHI_T1_STEP from here (the eq. 3.25 fit range) upwards
PHI_T1_FINE_FROM = 0.52
#: e_t = e_n families (absent from the Table 2 sweep): their eq. 3.25 fit range, run beside the walk
PHI_FIT_FIRST = [0.57, 0.56, 0.55, 0.54, 0.53, 0.52]


def table1_grid(e_n: float, e_t: float, pr: Mapping[str, Any]) -> list[float]:
    """φ of one family for Table 1.

    Parameters
    ----------
    e_n, e_t : float
        The family.
    pr : mapping
        The protocol (its φ grid ``phi``).

    Returns
    -------
    list of float
        Sorted: the protocol grid (steps of 0.01) up to the paper's φ_max (rounded down to that
        grid), the steps of :data:`PHI_T1_STEP` from :data:`PHI_T1_FINE_FROM` up to it, and the
        same steps above it up to :data:`PHI_T1_TOP`.
    """
    top = paper_top(e_n, e_t)
    low = {round(p, 3) for p in pr["phi"] if p <= top + 1e-9}
    k = 0
    while round(PHI_T1_FINE_FROM + k * PHI_T1_STEP, 3) <= PHI_T1_TOP + 1e-9:
        low.add(round(PHI_T1_FINE_FROM + k * PHI_T1_STEP, 3))
        k += 1
    return sorted(p for p in low if p <= top + 1e-9 or p >= PHI_T1_FINE_FROM - 1e-9)


def family_scene(phi: float, e_n: float, e_t: float, pr: Mapping[str, Any],
                 n: int = 500) -> Scene:
    """The sheared EDMD scene of one state point under the protocol ``pr`` (FCC start, N = ``n``).

    Returns
    -------
    Scene
    """
    return Scene(phi=phi, e_n=e_n, e_t=e_t, n_particles=n, equilibrate=pr["equilibrate"],
                 produce=pr["produce"], n_blocks=pr["n_blocks"])


def table1_scenes(pr: Mapping[str, Any]) -> list[Scene]:
    """Every Table 1 grid point of every family (N = 500).

    Returns
    -------
    list of Scene
        :data:`~hybridshear.workflow.sheared_paper.FAMILIES` in order, each over its
        :func:`table1_grid`.
    """
    return [family_scene(p, a, t, pr) for (a, t) in FAMILIES for p in table1_grid(a, t, pr)]


def stops(doc: Mapping[str, Any]) -> str | None:
    """Why a family's walk up in φ stops at this document.

    Returns
    -------
    str or None
        The first check of the current catalogue the document fails, ``failed`` for a broken
        run, None where the walk goes on.
    """
    from hybridshear.sweep.verdict import verdict_of
    return verdict_of(doc, rejudge=True)["first_failure"]


def walk_next(grid: Sequence[float], done: Mapping[float, bool], start: float
              ) -> tuple[float | None, int]:
    """The next point of one family's Table 1 walk, and its rank among the points to run.

    Parameters
    ----------
    grid : sequence of float
        The family's :func:`table1_grid`, sorted.
    done : mapping
        φ → True where the stored point stops the walk (:func:`stops`), False where it passes;
        points not run are absent.
    start : float
        Where the walk starts (the paper's φ_max on the grid).

    Returns
    -------
    phi : float or None
        The point to run next: with a failure known, the grid point just below the lowest one
        if not run yet (None if run: the family is finished); else the lowest grid point from
        ``start`` on above every passing point run there (None at the grid's top).
    rank : int
        0 for the step down (it finishes the family in one run), else 1 + the points the walk
        has run from ``start`` on.
    """
    fails = sorted(p for p, bad in done.items() if bad)
    if fails:
        below = [p for p in grid if p < fails[0] - 1e-9]
        return (below[-1] if below and below[-1] not in done else None), 0
    ran = [p for p in grid if p >= start - 1e-9 and p in done]
    above = [p for p in grid if p >= start - 1e-9 and (not ran or p > max(ran) + 1e-9)]
    return (above[0] if above else None), 1 + len(ran)


def table1_next(store: Store, pr: Mapping[str, Any]) -> list[Scene]:
    """The Table 1 points to run now, the most useful first.

    One walk point per unfinished family (:func:`walk_next`: a walk's next point depends on
    the result of the one before) and, for the e_t = e_n families, the points of the eq. 3.25
    fit range :data:`PHI_FIT_FIRST` below the family's lowest failure that are not run yet.
    Order: a step down (it finishes its family in one run) first; then the families take turns
    (a family's walk point ranks by 1 + the walk steps it has had, a fit point by 1 + its
    position in :data:`PHI_FIT_FIRST`, ties in :data:`~hybridshear.workflow.sheared_paper.FAMILIES` order).

    Parameters
    ----------
    store : Store
        The sweep store the walk runs into.
    pr : mapping
        The protocol.

    Returns
    -------
    list of Scene
        Empty when every family is finished.
    """
    ranked: list[tuple[int, int, Scene]] = []
    for fi, (a, t) in enumerate(FAMILIES):
        grid = table1_grid(a, t, pr)
        done = {}
        for p in grid:
            d = store.read(scene_hash(family_scene(p, a, t, pr).to_dict()))
            if d is not None:
                done[p] = stops(d) is not None
        nxt, rank = walk_next(grid, done, paper_top(a, t))
        if nxt is not None:
            ranked.append((rank, fi, family_scene(nxt, a, t, pr)))
        if t not in (-1.0, 1.0):
            low = min((p for p, bad in done.items() if bad), default=math.inf)
            fit = [p for p in PHI_FIT_FIRST if p in grid and p not in done and p < low - 1e-9
                   and p != nxt]
            ranked += [(1 + PHI_FIT_FIRST.index(p), fi, family_scene(p, a, t, pr)) for p in fit]
    ranked.sort(key=lambda r: (r[0], r[1]))
    return [r[2] for r in ranked]


def run_table1(store_dir: Path, pr: Mapping[str, Any], *, until: float | None = None,
               per_call: int = 1) -> None:
    """Walk Table 1 past the paper's φ_max through the sweep store, one worker, point by point.

    :func:`table1_next` is asked again after each point.  Resumable: a rerun skips stored points
    and resumes an interrupted one from its checkpoint.  One line per point on stderr.

    Parameters
    ----------
    store_dir : path
        The sweep store.
    pr : mapping
        The protocol.
    until : float, optional
        Start no new point once the clock passes this (seconds since the epoch); the point
        running then finishes.
    per_call : int
        Points per :func:`~hybridshear.sweep.run_sweep` call.
    """
    from distributed import Client
    from hybridshear.sweep.runner import start_local_cluster
    store = Store(store_dir)
    cluster = start_local_cluster(1)
    client = Client(cluster)
    try:
        while True:
            if until is not None and time.time() > until:
                print("table1: stopped at the deadline", file=sys.stderr)
                break
            todo = table1_next(store, pr)
            if not todo:
                print("table1: every family walked to its lowest failure (or φ = 0.635)",
                      file=sys.stderr)
                break
            batch = todo[:per_call]
            t0 = time.time()
            rep = run_sweep(batch, store.root, client=client, progress=False)
            for sc in batch:
                d = store.read(scene_hash(sc.to_dict())) or {}
                why = stops(d) if d else "missing"
                print(f"table1: φ={sc.phi:g} e_n={sc.e_n:g} e_t={sc.e_t:g}: {d.get('status')} "
                      f"cpu {d.get('cost', {}).get('cpu_s', 0):.0f} s, wall "
                      f"{time.time() - t0:.0f} s, Q6 {d.get('observables', {}).get('Q6', 0):.3f}"
                      f"{'; stops: ' + why if why else ''}; {len(todo) - len(batch)} more queued now",
                      file=sys.stderr, flush=True)
            del rep
    finally:
        client.close()
        cluster.close()
