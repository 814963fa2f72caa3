"""hybridshear.workflow.sheared_table1: the Table 1 grid past the paper's φ_max, and the walk
over a tiny store (from the paper's φ_max up to the lowest failure, then the step below it;
families take turns)."""
from __future__ import annotations

import pytest

from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow import sheared_table1 as W
from hybridshear.workflow.sheared_paper import FAMILIES

#: a tiny protocol: run lengths, and the 0.01 grid 0.50, 0.55, 0.56 (0.005 steps from 0.52)
PR = {"equilibrate": 10.0, "produce": 10.0, "n_blocks": 5, "phi": [0.50, 0.55, 0.56]}


def test_grid_is_0_01_below_0_52_then_0_005_steps_to_0_635():
    full = {"phi": [round(0.40 + 0.01 * k, 2) for k in range(24)]}
    g = W.table1_grid(0.98, -1.0, full)     # paper 0.63
    assert g[:3] == [0.40, 0.41, 0.42] and g[-2:] == [0.63, 0.635]
    assert g[11:14] == [0.51, 0.52, 0.525] and len(g) == 12 + 24 and g == sorted(g)
    g = W.table1_grid(0.95, 1.0, full)      # paper 0.594: the walk starts at 0.59
    assert g[g.index(0.59):] == [0.59, 0.595, 0.6, 0.605, 0.61, 0.615, 0.62, 0.625, 0.63, 0.635]
    assert W.table1_grid(0.6, -1.0, PR) == [0.50] + [round(0.52 + 0.005 * k, 3)
                                                     for k in range(24)]


def test_table1_scenes_cover_every_family_grid_at_n_500():
    sc = W.table1_scenes(PR)
    assert len(sc) == sum(len(W.table1_grid(a, t, PR)) for a, t in FAMILIES)
    assert {(s.e_n, s.e_t) for s in sc} == set(FAMILIES) and {s.n_particles for s in sc} == {500}
    assert (sc[0].equilibrate, sc[0].produce, sc[0].n_blocks) == (10.0, 10.0, 5)


def _put(store, doc):
    store.write(scene_hash(doc["scene"]), doc)


def test_stops_names_the_first_failing_check(steady_doc):
    assert W.stops(steady_doc(0.55)) is None
    assert W.stops(steady_doc(0.55, fail=("ordering_Q6", "collapse_guard"))) == "ordering_Q6"
    assert W.stops(steady_doc(0.55, status="failed")) == "failed"


def test_an_empty_store_starts_every_family_at_the_papers_phi_max(tmp_path):
    todo = W.table1_next(Store(tmp_path / "store"), PR)
    first = [(s.e_n, s.e_t, s.phi) for s in todo[:len(FAMILIES)]]
    # by hand from Table 1 (rounded down to 0.01): e.g. smooth e_n 0.98 → 0.63, rough e_n 0.95
    # (0.594) → 0.59
    assert first == [(0.98, -1.0, 0.63), (0.95, -1.0, 0.62), (0.90, -1.0, 0.60),
                     (0.80, -1.0, 0.60), (0.70, -1.0, 0.57), (0.60, -1.0, 0.56),
                     (0.98, 1.0, 0.60), (0.95, 1.0, 0.59), (0.90, 1.0, 0.58),
                     (0.80, 1.0, 0.57), (0.70, 1.0, 0.57), (0.60, 1.0, 0.56),
                     (0.90, 0.90, 0.57), (0.80, 0.80, 0.57)]
    # then the e_t = e_n fit range downwards, one point per family and round (0.56 … 0.52)
    rest = [(s.e_n, s.phi) for s in todo[len(FAMILIES):]]
    assert rest == [(a, p) for p in (0.56, 0.55, 0.54, 0.53, 0.52) for a in (0.90, 0.80)]


def test_a_walk_goes_up_until_a_failure_then_takes_the_step_below_it(tmp_path, steady_doc):
    store = Store(tmp_path / "store")
    _put(store, steady_doc(0.565, 0.6, -1.0, pr=PR))                          # ok
    _put(store, steady_doc(0.58, 0.6, -1.0, pr=PR, fail=("collapse_guard",)))  # lowest failure
    _put(store, steady_doc(0.59, 0.6, -1.0, pr=PR, fail=("overlaps",)))
    for phi in (0.60, 0.605):                                                 # smooth 0.9: up
        _put(store, steady_doc(phi, 0.9, -1.0, pr=PR))
    _put(store, steady_doc(0.63, 0.98, -1.0, pr=PR))                          # ok at the start
    _put(store, steady_doc(0.635, 0.98, -1.0, pr=PR, status="failed"))        # the top, broken
    todo = W.table1_next(store, PR)
    fam = {}
    for s in todo:
        fam.setdefault((s.e_n, s.e_t), []).append(s.phi)
    # the step below the lowest failure finishes the family and goes first; no φ above it
    assert fam[(0.6, -1.0)] == [0.575] and (todo[0].e_n, todo[0].e_t) == (0.6, -1.0)
    assert fam[(0.9, -1.0)] == [0.61]       # one step above the highest passing point
    assert (0.98, -1.0) not in fam          # ok at 0.63, broken at 0.635: finished
    # smooth 0.9 has had two walk steps: it comes after every family's first point
    order = [(s.e_n, s.e_t) for s in todo]
    assert order.index((0.9, -1.0)) > max(order.index(f) for f in FAMILIES
                                          if f not in ((0.9, -1.0), (0.98, -1.0)))
    _put(store, steady_doc(0.575, 0.6, -1.0, pr=PR))
    assert not [s for s in W.table1_next(store, PR) if (s.e_n, s.e_t) == (0.6, -1.0)]


def test_a_failure_at_the_start_walks_down_and_keeps_the_fit_range_below_it(tmp_path,
                                                                             steady_doc):
    store = Store(tmp_path / "store")
    _put(store, steady_doc(0.57, 0.8, 0.8, pr=PR, fail=("ordering_Q6",)))
    todo = [s.phi for s in W.table1_next(store, PR) if (s.e_n, s.e_t) == (0.8, 0.8)]
    assert todo == [0.565, 0.56, 0.55, 0.54, 0.53, 0.52]
    _put(store, steady_doc(0.565, 0.8, 0.8, pr=PR, fail=("collapse_guard",)))
    todo = [s.phi for s in W.table1_next(store, PR) if (s.e_n, s.e_t) == (0.8, 0.8)]
    assert todo == [0.56, 0.55, 0.54, 0.53, 0.52]
    # a fit point keeps its rank (its place in the fit range) when the ones above it have run:
    # it does not jump ahead of the other families' walk steps
    for phi in (0.56, 0.55):
        _put(store, steady_doc(phi, 0.8, 0.8, pr=PR))
    todo = [(s.e_n, s.e_t, s.phi) for s in W.table1_next(store, PR)]
    assert todo.index((0.8, 0.8, 0.54)) > todo.index((0.9, 0.9, 0.55)) > \
        todo.index((0.9, 0.9, 0.56)) > todo.index((0.6, 1.0, 0.56))


def test_walk_next_by_hand():
    g = [0.50, 0.52, 0.525, 0.53, 0.535]
    assert W.walk_next(g, {}, 0.52) == (0.52, 1)
    assert W.walk_next(g, {0.52: False, 0.525: False}, 0.52) == (0.53, 3)
    assert W.walk_next(g, {0.52: False, 0.53: True}, 0.52) == (0.525, 0)
    assert W.walk_next(g, {0.52: True}, 0.52) == (0.50, 0)
    assert W.walk_next(g, {0.50: False, 0.52: True}, 0.52) == (None, 0)
    assert W.walk_next(g, {0.50: True}, 0.52) == (None, 0)     # nothing below the grid
    assert W.walk_next(g, {p: False for p in g[1:]}, 0.52) == (None, 5)   # the top, all ok
