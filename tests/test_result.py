"""The Result class: the /1 document as an object, read and written unchanged; checks and status."""
import json
from pathlib import Path

import pytest

from hybridshear.io.observables import CONVENTIONS, TABLE, as_dict, shear_stress_of
from hybridshear.io.result import Result, make_result, read_result, write_result

RESULTS = Path(__file__).resolve().parent.parent / "workflows" / "results"
STORE_DOCS = sorted(RESULTS.glob("*/store/*.json"))[:40]


def _doc(**kw):
    return make_result("edmd", {"phi": 0.5, "e_n": 0.9}, {"T": 2.0, "shear_stress": 3.0},
                       {"T": 0.1}, {"overlaps": 0}, {"wall_s": 1.0}, **kw)


def test_make_result_is_a_result_with_the_parts_as_attributes():
    r = _doc()
    assert isinstance(r, Result) and isinstance(r, dict)
    assert (r.status, r.method, r.observables["T"], r.errors["T"]) == ("ok", "edmd", 2.0, 0.1)
    assert r.checks == [] and r["conventions"] == CONVENTIONS
    assert r.diagnostics == {"overlaps": 0} and r.cost == {"wall_s": 1.0}
    assert "version" in r.provenance and r.scene["phi"] == 0.5
    # the mapping face of the transition
    assert r["observables"] is r.observables and "scene" in r and set(dict(r)) == set(r.keys())
    assert json.loads(json.dumps(r))["observables"] == {"T": 2.0, "shear_stress": 3.0}


def test_checks_set_the_status():
    r = _doc()
    r.add_check("steady", 0.3, 2.0, True, "no trend")
    assert r.status == "ok"
    r.add_check("undecided", None, 2.0, None, "too few blocks")
    assert r.status == "ok"
    r.add_check("energy balance", 4.1, 3.0, False, "|-P_xy a - D| > 3 sigma")
    assert r.status == "warning" and [c["passed"] for c in r.checks] == [True, None, False]
    failed = _doc(status="failed", reason="collapse")
    failed.add_check("steady", 0.3, 2.0, False, "trend")
    assert failed.status == "failed" and failed.reason == "collapse"


def test_json_round_trip_keeps_every_bit(tmp_path):
    r = _doc()
    r.observables["x"] = 0.1 + 0.2
    r.observables["bad"] = float("nan")
    back = Result.from_json(r.to_json())
    assert back.observables["x"] == 0.1 + 0.2 and back.observables["bad"] is None
    write_result(tmp_path / "r.json", r)
    again = read_result(tmp_path / "r.json")
    assert isinstance(again, Result) and again == back
    assert Result.from_json(tmp_path / "r.json") == back


@pytest.mark.skipif(not STORE_DOCS, reason="no committed store")
def test_committed_documents_read_unchanged():
    for p in STORE_DOCS:
        raw = json.loads(p.read_text())
        r = read_result(p)
        assert dict(r) == raw  # nothing added on reading an old /1 document
        if "checks" not in raw:  # written before the checks: none invented on reading
            assert r.checks == [] and r.status in ("ok", "failed")
        else:
            assert r.checks == raw["checks"]


def test_repr_and_html_are_short_and_name_the_numbers():
    r = _doc()
    assert repr(r).startswith("Result(method='edmd', status='ok'") and len(repr(r)) < 120
    html = r._repr_html_()
    assert "<table>" in html and "shear_stress" in html and "0.1" in html


def test_plot_profiles_or_bars():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ax = _doc().plot()
    assert [t.get_text() for t in ax.get_yticklabels()] == ["T", "shear_stress"]
    prof = _doc()
    prof.observables["profiles"] = {"y": [0.5, 1.5], "u_x": [-1.0, 1.0], "n": [1.0, 1.0],
                                    "T": [2.0, 2.0]}
    axes = prof.plot()
    assert len(axes) == 3
    fig, one = plt.subplots()
    assert prof.plot(ax=one) is one
    plt.close("all")


def test_observables_table_names_the_sign_of_the_shear_stress():
    assert shear_stress_of([[1.0, -0.3, 0.0], [-0.3, 1.0, 0.0], [0.0, 0.0, 1.0]]) == 0.3
    assert "-stress.total[0][1]" in TABLE["shear_stress"].meaning
    assert as_dict()["schema"] == CONVENTIONS and "T" in as_dict()["observables"]
