"""Seed 001 Table 1 past the paper's φ_max: the grid of each family and the walk up in φ.

A family's stability limit is the last φ before its first point that the checks reject
(:func:`stops`).  The grid (:func:`table1_grid`) goes on past the paper's φ_max in steps of
:data:`PHI_T1_STEP` up to :data:`PHI_T1_TOP`; :func:`table1_next` orders the points still to run
(the families take turns, a walk ends at its first failure) and :func:`run_table1` runs them one
at a time through the sweep store, so an interrupted walk resumes where it stopped.

``pr`` is the workflow's protocol: a mapping with the run lengths ``equilibrate``, ``produce``
(collisions per particle), ``n_blocks`` and the φ grid ``phi`` (steps of 0.01).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Mapping

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, run_sweep, scene_hash
from hybridshear.workflow.sheared_paper import FAMILIES, paper_top

#: Table 1 past the paper: steps in φ beyond the paper's φ_max, up to this φ
PHI_T1_STEP = 0.005
PHI_T1_TOP = 0.635   # φ < 0.64 (random close packing) is the scene's own bound
#: e_t = e_n families (absent from the Table 2 sweep): φ run first (the eq. 3.25 fit range)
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
        The protocol grid (steps of 0.01) up to the paper's φ_max, then steps of
        :data:`PHI_T1_STEP` up to :data:`PHI_T1_TOP`.
    """
    top = paper_top(e_n, e_t)
    low = [p for p in pr["phi"] if p <= top + 1e-9]
    k = 1
    up = []
    while round(top + k * PHI_T1_STEP, 3) <= PHI_T1_TOP + 1e-9:
        up.append(round(top + k * PHI_T1_STEP, 3))
        k += 1
    return low + up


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


def table1_next(store: Store, pr: Mapping[str, Any]) -> list[Scene]:
    """The Table 1 points still to run, most informative first.

    A family's walk up in φ ends at its lowest stored point that fails (:func:`stops`): only
    points below it are still to run.  Order: the families take turns (one point each per round,
    in :data:`~hybridshear.workflow.sheared_paper.FAMILIES` order); within a family the
    e_t = e_n fit range (:data:`PHI_FIT_FIRST`) first, then upwards from the paper's φ_max, the
    e_t = e_n points below the fit range (figures only) after every other point.  Smooth and
    e_t = 1 families start above the paper's φ_max (the Table 2 sweep ran the grid below it).

    Parameters
    ----------
    store : Store
        The sweep store the walk runs into.
    pr : mapping
        The protocol.

    Returns
    -------
    list of Scene
    """
    ranked: list[tuple[int, int, Scene]] = []
    for fi, (a, t) in enumerate(FAMILIES):
        grid = table1_grid(a, t, pr)
        docs = {p: store.read(scene_hash(family_scene(p, a, t, pr).to_dict())) for p in grid}
        stop = min((p for p, d in docs.items() if d is not None and stops(d)), default=math.inf)
        if t in (-1.0, 1.0):
            first, tail = [], []
        else:
            first = [p for p in PHI_FIT_FIRST if p in grid]
            tail = [p for p in grid if p < min(first) - 1e-9]
        walk = [p for p in grid if p not in first and p not in tail]
        if t in (-1.0, 1.0):   # the Table 2 sweep ran the grid up to the paper's φ_max
            walk = [p for p in walk if p > paper_top(a, t) + 1e-9]
        queue = [p for p in first + walk if docs[p] is None and p < stop - 1e-9]
        done = sum(1 for p in first + walk if docs[p] is not None)  # turns the family has had
        ranked += [(done + k, fi, family_scene(p, a, t, pr)) for k, p in enumerate(queue)]
        ranked += [(1000 + k, fi, family_scene(p, a, t, pr)) for k, p in enumerate(tail)
                   if docs[p] is None and p < stop - 1e-9]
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
                print("table1: every family walked to its first failure (or φ = 0.635)",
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
                      f"{'; stops: ' + why if why else ''}; {len(todo) - len(batch)} left",
                      file=sys.stderr, flush=True)
            del rep
    finally:
        client.close()
        cluster.close()
