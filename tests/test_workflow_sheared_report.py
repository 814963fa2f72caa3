"""hybridshear.workflow.sheared_report: the cost of a store and the report's tables."""
from __future__ import annotations

import math

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow import sheared_report as R
from hybridshear.workflow.sheared_paper import FAMILIES
from hybridshear.workflow.sheared_states import chapman_enskog
from hybridshear.workflow.sheared_tables import judged

PR = {"equilibrate": 10.0, "produce": 10.0, "n_blocks": 5}


def test_fmt():
    assert R.fmt(0.12345) == "0.123" and R.fmt(2.0, "{:g}") == "2"
    assert R.fmt(None) == R.fmt(math.nan) == R.fmt(math.inf) == "—"


def test_cost_is_the_median_rate_at_n_500_and_the_sums_over_every_stored_point(tmp_path,
                                                                               steady_doc):
    store = Store(tmp_path / "store")
    scenes = []
    for phi, n, coll, cpu in [(0.50, 500, 1e6, 10.0), (0.52, 500, 3e6, 10.0),
                              (0.54, 500, 4e6, 10.0), (0.50, 256, 1e6, 100.0)]:
        sc = Scene(phi=phi, e_n=0.9, e_t=-1.0, n_particles=n, **PR)
        doc = steady_doc(phi)
        doc["scene"] = sc.to_dict()
        doc["cost"] = {"collisions": coll, "cpu_s": cpu, "wall_s": 2 * cpu}
        store.write(scene_hash(sc.to_dict()), doc)
        scenes.append(sc)
    scenes.append(Scene(phi=0.56, e_n=0.9, e_t=-1.0, n_particles=500, **PR))   # not run
    c = R.cost(store, scenes)
    assert c == {"rate": 3e5, "wall_s": 260.0, "cpu_s": 130.0}
    assert math.isnan(R.cost(store, scenes[-1:])["rate"])


def test_report_lists_every_family_and_the_selected_ok_points(steady_doc):
    fams = {k: [] for k in FAMILIES}
    ok = judged(steady_doc(0.55, 0.9, -1.0))
    fams[(0.9, -1.0)] = [(0.55, ok), (0.57, judged(steady_doc(0.57, fail=("ordering_Q6",)))),
                         (0.56, judged(steady_doc(0.56)))]
    stab = {k: {"phi_max": math.nan, "first_failure": "not run yet", "phi_first_failure": None,
                "failed_checks": "", "complete": False, "excluded": []} for k in FAMILIES}
    stab[(0.9, -1.0)].update(phi_max=0.56, first_failure="ordering_Q6", phi_first_failure=0.57,
                             failed_checks="ordering_Q6", complete=True,
                             excluded=["0.57:ordering_Q6"])
    fits = {k: None for k in FAMILIES}
    fits[(0.9, -1.0)] = {"phi_ad": 0.6123, "a": 1.234, "nu0": 9.87, "average_error": 1.5e-4,
                         "n_points": 3}
    text = R.report(fams, stab, fits, {}, {"rate": 2.5e5, "wall_s": 10.0, "cpu_s": 5.0},
                    dict(PR, n_blocks=5), 42, quick=True)
    lines = text.splitlines()
    assert lines[0].endswith("quick protocol") and text.endswith("\n")
    assert "Store: 42 scenes analysed" in text and "2.5e+05 collisions per CPU second" in text
    t1 = [ln for ln in lines if ln.startswith("| 0.9 | -1 | 0.6 |")]
    assert t1 == ["| 0.9 | -1 | 0.6 | 0.56 | ordering_Q6 | 0.57 | ordering_Q6 | yes |"]
    # one Table 1 and one Table 2 row per family; a family without a fit shows dashes
    assert sum(ln.startswith("| 0.8 | 0.8 |") for ln in lines) == 2
    t2 = [ln for ln in lines if ln.startswith("| 0.9 | -1 | 0.620 |")]
    assert t2 and "| 0.612 |" in t2[0] and "| 1.23 |" in t2[0] and "| 0.57:ordering_Q6 |" in t2[0]
    assert "| 0.7 | -1 | 0.601 | — | — |" in text
    # selected points: only ok points at φ 0.4, 0.5, 0.55, 0.57 (0.57 is rejected here)
    sel = [ln for ln in lines[lines.index("## Selected points (N = 500)"):] if ln.startswith("| 0.9")]
    ce = chapman_enskog(ok)
    assert len(sel) == 1 and sel[0].startswith("| 0.9 | -1 | 0.55 | 0.0100 ± 0.0001 | 20.0 |")
    assert f"| {ce['p_over_nu']:.4f} |" in sel[0]
