"""hybridshear.workflow.sheared_table1: the Table 1 grid past the paper's φ_max, and the walk
over a tiny store (families take turns, a walk ends at its first failing point)."""
from __future__ import annotations

import pytest

from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow import sheared_table1 as W
from hybridshear.workflow.sheared_paper import FAMILIES

#: a tiny protocol: run lengths, and the 0.01 grid 0.50, 0.55, 0.56
PR = {"equilibrate": 10.0, "produce": 10.0, "n_blocks": 5, "phi": [0.50, 0.55, 0.56]}


def test_grid_runs_past_the_papers_phi_max_in_steps_of_0_005_to_0_635():
    full = {"phi": [round(0.40 + 0.01 * k, 2) for k in range(24)]}
    g = W.table1_grid(0.98, -1.0, full)     # paper 0.63
    assert g[:3] == [0.40, 0.41, 0.42] and g[-2:] == [0.63, 0.635] and len(g) == 25
    g = W.table1_grid(0.95, 1.0, full)      # paper 0.594: the 0.01 grid stops at 0.59
    assert g[g.index(0.59):] == [0.59, 0.595, 0.6, 0.605, 0.61, 0.615, 0.62, 0.625, 0.63, 0.635]
    assert W.table1_grid(0.6, -1.0, PR) == [0.50, 0.55, 0.56] + [
        0.565, 0.57, 0.575, 0.58, 0.585, 0.59, 0.595, 0.6, 0.605, 0.61, 0.615, 0.62, 0.625, 0.63,
        0.635]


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


def test_an_empty_store_starts_every_family_once_above_the_papers_phi_max(tmp_path):
    todo = W.table1_next(Store(tmp_path / "store"), PR)
    first = [(s.e_n, s.e_t, s.phi) for s in todo[:len(FAMILIES)]]
    # by hand from Table 1: e.g. smooth e_n 0.98 (0.63) → 0.635, rough e_n 0.95 (0.594) → 0.595;
    # the e_t = e_n families begin in the eq. 3.25 fit range (0.56 of this protocol's grid)
    assert first == [(0.98, -1.0, 0.635), (0.95, -1.0, 0.625), (0.90, -1.0, 0.605),
                     (0.80, -1.0, 0.605), (0.70, -1.0, 0.575), (0.60, -1.0, 0.565),
                     (0.98, 1.0, 0.605), (0.95, 1.0, 0.595), (0.90, 1.0, 0.585),
                     (0.80, 1.0, 0.575), (0.70, 1.0, 0.575), (0.60, 1.0, 0.565),
                     (0.90, 0.90, 0.56), (0.80, 0.80, 0.56)]
    # smooth and e_t = 1 families never walk below the paper's φ_max (the Table 2 sweep did)
    assert not [s for s in todo if s.e_t in (-1.0, 1.0) and s.phi <= 0.56]
    # the e_t = e_n points below the fit range come after every other point
    assert [(s.e_n, s.phi) for s in todo[-2:]] == [(0.90, 0.50), (0.80, 0.50)]
    assert all(s.phi >= 0.55 for s in todo[:-2])


def test_a_walk_ends_at_its_first_failure_and_a_family_that_ran_waits_its_turn(tmp_path,
                                                                               steady_doc):
    store = Store(tmp_path / "store")
    _put(store, steady_doc(0.565, 0.6, -1.0, pr=PR))                          # ok
    _put(store, steady_doc(0.58, 0.6, -1.0, pr=PR, fail=("collapse_guard",)))  # stops the walk
    _put(store, steady_doc(0.635, 0.98, -1.0, pr=PR, status="failed"))        # the top, broken
    todo = W.table1_next(store, PR)
    fam = [s.phi for s in todo if (s.e_n, s.e_t) == (0.6, -1.0)]
    assert fam == [0.57, 0.575]                     # below the failure, not the stored 0.565
    assert not [s for s in todo if (s.e_n, s.e_t) == (0.98, -1.0) and s.phi > 0.63]
    # smooth e_n 0.98 has only its top above 0.63 and it is stored: nothing left to run there
    assert not [s for s in todo if (s.e_n, s.e_t) == (0.98, -1.0)]
    # e_n 0.6 has had two turns (two stored points): its next point comes in round three
    order = [(s.e_n, s.e_t) for s in todo]
    assert order.index((0.6, -1.0)) > 2 * (len(FAMILIES) - 2)
    # a rerun with the whole family stored below its failure has nothing left there
    for phi in (0.57, 0.575):
        _put(store, steady_doc(phi, 0.6, -1.0, pr=PR))
    assert not [s for s in W.table1_next(store, PR) if (s.e_n, s.e_t) == (0.6, -1.0)]


@pytest.mark.parametrize("e_n", [0.9, 0.8])
def test_e_t_equal_e_n_walks_the_fit_range_downwards_first(tmp_path, e_n):
    todo = [s.phi for s in W.table1_next(Store(tmp_path / "store"), PR)
            if (s.e_n, s.e_t) == (e_n, e_n)]
    assert todo[:3] == [0.56, 0.55, 0.575] and todo[-1] == 0.50
