"""hybridshear.workflow.sheared_tables: Table 1 rows from documents judged now (hand-built
documents with a known first failure), the Table 2 fits and the two CSVs."""
from __future__ import annotations

import csv
import math

import pytest

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow import sheared_tables as T
from hybridshear.workflow.sheared_paper import FAMILIES, PAPER_T1, PAPER_T2


def _family(steady_doc, spec):
    """(φ, judged document) of φ → failing checks ('' for a passing point, 'failed' a broken run)."""
    out = []
    for phi, fail in spec:
        doc = steady_doc(phi, status="failed") if fail == "failed" else \
            steady_doc(phi, fail=tuple(fail.split()))
        out.append((phi, T.judged(doc)))
    return out


def test_judged_replaces_the_stored_verdict_by_the_current_checks(steady_doc):
    doc = steady_doc(0.55, fail=("collapse_guard",))
    doc.update(status="ok", checks=[], reason=None)      # as judged "in its day"
    d = T.judged(doc)
    assert d["status"] == "warning" and d["failed_checks"] == ["collapse_guard"]
    assert d["first_failure"] == "collapse_guard" and "collapse_guard" in d["reason"]
    assert doc["status"] == "ok"                          # the stored document is not changed
    assert T.judged(steady_doc(0.55))["status"] == "ok"


def test_table1_row_stops_at_the_first_point_the_checks_reject(steady_doc):
    docs = _family(steady_doc, [(0.50, ""), (0.52, ""), (0.53, ""), (0.54, "collapse_guard"),
                                (0.55, "ordering_Q6 overlaps"), (0.56, "")])
    row = T.table1_row(docs, [0.50, 0.52, 0.53, 0.54, 0.55, 0.56])
    assert row["phi_max"] == 0.53
    assert (row["first_failure"], row["phi_first_failure"]) == ("collapse_guard", 0.54)
    assert row["failed_checks"] == "collapse_guard"
    assert row["complete"] is True and row["grid_top"] == 0.56
    # every rejected point from φ = 0.52 up, with its failing checks in catalogue order
    assert row["excluded"] == ["0.54:collapse_guard", "0.55:ordering_Q6+overlaps"]


def test_table1_row_needs_the_grid_point_just_below_the_lowest_failure(steady_doc):
    grid = [0.50, 0.51, 0.52, 0.53, 0.54, 0.55]
    docs = _family(steady_doc, [(0.50, ""), (0.52, ""), (0.54, "failed")])
    row = T.table1_row(docs, grid)
    assert math.isnan(row["phi_max"]) and row["complete"] is False
    assert row["first_failure"] == "failed (at φ = 0.54; φ = 0.53 below it not run yet)"
    assert row["excluded"] == ["0.54:failed"]
    # the neighbour run: φ_max is it, whatever else below is not run (0.51, 0.52)
    docs = _family(steady_doc, [(0.50, ""), (0.53, ""), (0.54, "failed"), (0.55, "")])
    row = T.table1_row(docs, grid)
    assert (row["phi_max"], row["complete"], row["first_failure"]) == (0.53, True, "failed")


def test_table1_row_of_a_walk_that_has_not_failed_yet(steady_doc):
    docs = _family(steady_doc, [(0.50, ""), (0.60, "")])
    row = T.table1_row(docs, [0.50, 0.60, 0.61])
    assert row["phi_max"] == 0.60 and row["complete"] is False
    assert row["first_failure"] == "not reached: all ok up to 0.6 (walk unfinished)"
    top = _family(steady_doc, [(0.60, ""), (0.635, "")])
    row = T.table1_row(top, [0.60, 0.635])
    assert row["complete"] is True and row["first_failure"] == "none up to 0.635"
    empty = T.table1_row([], [0.5])
    assert empty["first_failure"] == "not run yet" and math.isnan(empty["phi_max"])


def test_judge_families_reads_the_declared_points_of_each_family(tmp_path, steady_doc):
    store = Store(tmp_path / "store")
    pr = {"equilibrate": 10.0, "produce": 10.0, "n_blocks": 5}
    for phi, e_t, fail in [(0.52, -1.0, ()), (0.50, -1.0, ("ordering_Q6",)), (0.52, 1.0, ())]:
        doc = steady_doc(phi, 0.9, e_t, fail=fail)
        store.write(scene_hash(doc["scene"]), doc)
    scenes = [Scene(phi=p, e_n=0.9, e_t=t, n_particles=500, **pr)
              for p in (0.50, 0.52, 0.54) for t in (-1.0, 1.0)]
    fams = T.judge_families(store, scenes, [(0.9, -1.0), (0.9, 1.0), (0.8, -1.0)])
    assert [(phi, d["status"]) for phi, d in fams[(0.9, -1.0)]] == [(0.50, "warning"),
                                                                    (0.52, "ok")]
    assert fams[(0.9, -1.0)][0][1]["first_failure"] == "ordering_Q6"
    assert [phi for phi, _ in fams[(0.9, 1.0)]] == [0.52] and fams[(0.8, -1.0)] == []


def test_fit_families_fits_up_to_phi_max_and_skips_a_family_without_one(steady_doc):
    phi_ad, a, nu0 = 0.61, 1.2, 8.0
    docs = [(p, T.judged(steady_doc(p, nu_star=nu0 / (phi_ad - p) ** a)))
            for p in (0.52, 0.53, 0.54, 0.55)]
    # the point above φ_max would spoil the fit
    docs.append((0.56, T.judged(steady_doc(0.56, nu_star=1.0))))
    fams = {(0.9, -1.0): docs, (0.8, -1.0): []}
    stab = {(0.9, -1.0): {"phi_max": 0.55}, (0.8, -1.0): {"phi_max": math.nan}}
    fits = T.fit_families(fams, stab, list(fams))
    assert fits[(0.8, -1.0)] is None
    assert fits[(0.9, -1.0)]["n_points"] == 4
    assert fits[(0.9, -1.0)]["phi_ad"] == pytest.approx(phi_ad, abs=1e-4)


def _rows(stab_phi=0.55):
    stab = {k: {"phi_max": stab_phi, "first_failure": "ordering_Q6", "phi_first_failure": 0.56,
                "failed_checks": "ordering_Q6", "grid_top": 0.6, "complete": True,
                "excluded": ["0.56:ordering_Q6"]} for k in FAMILIES}
    fits = {k: None for k in FAMILIES}
    fits[(0.9, -1.0)] = {"phi_ad": 0.6, "a": 1.1, "nu0": 9.0, "average_error": 1e-4,
                         "n_points": 4}
    return stab, fits


def test_tables_are_written_beside_the_paper_and_a_refit_keeps_the_fit_before(tmp_path):
    stab, fits = _rows()
    t1, t2 = tmp_path / "table1.csv", tmp_path / "table2.csv"
    T.write_table1(t1, stab)
    rows = list(csv.DictReader(t1.open()))
    assert [(float(r["e_n"]), float(r["e_t"])) for r in rows] == list(FAMILIES)
    assert all(float(r["phi_max_paper"]) == PAPER_T1[(float(r["e_n"]), float(r["e_t"]))]
               for r in rows)
    assert rows[0]["first_failure"] == "ordering_Q6" and rows[0]["complete"] == "True"

    assert T.table2_before(t2) == {}                      # no table yet
    # a table of before the checks (fit columns only) is the "before" of the first refit
    with t2.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["e_n", "e_t", "phi_ad", "a", "nu0", "n_points"])
        w.writerow([0.9, -1.0, 0.59, 1.3, 7.5, 6])
        w.writerow([0.8, -1.0, "", "", "", 0])
    before = T.table2_before(t2)
    assert before[(0.9, -1.0)] == {"phi_ad": 0.59, "a": 1.3, "nu0": 7.5, "n_points": 6.0}
    assert before[(0.8, -1.0)]["phi_ad"] is None
    T.write_table2(t2, fits, stab, before)
    r = {(float(x["e_n"]), float(x["e_t"])): x for x in csv.DictReader(t2.open())}
    assert float(r[(0.9, -1.0)]["phi_ad_paper"]) == PAPER_T2[(0.9, -1.0)][0]
    assert (float(r[(0.9, -1.0)]["phi_ad"]), r[(0.9, -1.0)]["n_points"]) == (0.6, "4")
    assert r[(0.9, -1.0)]["excluded"] == "0.56:ordering_Q6"
    assert r[(0.8, -1.0)]["phi_ad"] == "" and r[(0.8, -1.0)]["n_points"] == "0"
    # refitting again keeps the first "before", not the refit's own fit
    again = T.table2_before(t2)
    assert {k: again[k] for k in before} == before
    assert len(again) == len(FAMILIES) and again[(0.7, -1.0)]["phi_ad"] is None


def test_a_failure_below_the_fit_range_stops_the_walk_but_is_not_listed_as_excluded(steady_doc):
    docs = _family(steady_doc, [(0.48, "collapse_guard"), (0.52, ""), (0.53, "ordering_Q6")])
    row = T.table1_row(docs, [0.48, 0.52, 0.53])
    assert math.isnan(row["phi_max"]) and row["phi_first_failure"] == 0.48
    assert row["first_failure"] == "collapse_guard" and row["complete"] is True
    assert row["excluded"] == ["0.53:ordering_Q6"]
