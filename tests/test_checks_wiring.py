"""Every run judges itself: each method's Result, through the registry, the library classes and
the CLI, carries ``checks`` and the status they give (issue 15, item 1).

The bad scenes are bad for a physical reason the check names: an FCC start with no equilibration
keeps its lattice order (Q6 far above the random-state level of its N); a DSMC time step of 0.3
mean free times is outside the measured accuracy range (δt ≤ 0.1); soft LAMMPS spheres of
stiffness 1e4 overlap by 0.04 d (bound 0.01 d).  The good scenes are equilibrated small runs.
"""
from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from hybridshear import checks as C
from hybridshear import methods
from hybridshear.io.result import read_result
from hybridshear.sweep.store import Store, scene_hash
from hybridshear.sweep.verdict import phi_max, verdict_of, verdicts

ROOT = Path(__file__).resolve().parents[1]
TABLE2 = ROOT / "workflows" / "results" / "kumaran2009_table2" / "store"

#: an equilibrated small sheared EDMD run (every decided check passes for this seed)
EDMD_GOOD = dict(phi=0.3, e_n=0.9, n_particles=108, equilibrate=100.0, produce=200.0,
                 n_blocks=10, seed=1)
#: one collision per particle from the FCC start, no equilibration
EDMD_FCC = dict(phi=0.5, e_n=0.9, n_particles=108, equilibrate=0.0, produce=1.0, seed=1)
DSMC_GOOD = dict(phi=0.2, e_n=0.8, drive="none", n_particles=1000, equilibrate=80.0,
                 produce=200.0, seed=11)
LAMMPS_SOFT = dict(phi=0.3, e_n=0.9, n_particles=108, stiffness=1e4, equilibrate_strain=0.5,
                   produce_strain=1.0, seed=10)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hybridshear", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


def _failed(doc):
    return {c["name"] for c in doc["checks"] if c["passed"] is False}


def _assert_judged(doc, status):
    """The document carries the registry's checks, and the status and reason they give."""
    assert doc["checks"], "no checks in the document"
    groups = methods.get(doc["method"]).checks
    expected = {c["name"] for c in C.run_checks(doc, groups=groups)}
    assert {c["name"] for c in doc["checks"]} == expected
    assert doc["status"] == status, doc.get("reason")
    if status == "warning":
        assert doc["reason"] == "failed checks: " + ", ".join(
            c["name"] for c in doc["checks"] if c["passed"] is False)
    else:
        assert not _failed(doc) and "reason" not in doc


# ------------------------------------------------------------------------------- EDMD --
@pytest.fixture(scope="module")
def edmd_good():
    m = methods.get("edmd")
    return m.run(m.scene(**EDMD_GOOD))


def test_edmd_good_run_through_the_registry_is_ok(edmd_good):
    _assert_judged(edmd_good, "ok")
    decided = {c["name"] for c in edmd_good.checks if c["passed"] is True}
    assert {"steady_state_T", "energy_balance", "ordering_Q6", "overlaps"} <= decided


def test_edmd_fcc_start_through_the_registry_is_a_warning():
    m = methods.get("edmd")
    doc = m.run(m.scene(**EDMD_FCC))
    _assert_judged(doc, "warning")
    assert {"ordering_Q6", "profile_linearity"} <= _failed(doc)
    # the observables are those of the unjudged run: judging again changes nothing
    again = C.finish(json.loads(doc.to_json()))
    assert again["status"] == "warning" and again["checks"] == json.loads(doc.to_json())["checks"]


def test_simulation_run_judges_itself():
    from hybridshear.edmd import Simulation
    from hybridshear.scene import Scene
    doc = Simulation(Scene(**EDMD_FCC)).run(progress=False)
    _assert_judged(doc, "warning")
    assert "ordering_Q6" in doc["reason"]


def test_edmd_cli_prints_the_failing_checks_on_stderr(tmp_path):
    out = tmp_path / "fcc.json"
    args = [f"--{k.replace('_', '-')}={v}" for k, v in EDMD_FCC.items()]
    r = _cli("edmd", *args, "--quiet", "--json", out)
    assert r.returncode == 0, r.stderr       # the run finished: 1 is for failed runs only
    doc = read_result(out)
    _assert_judged(doc, "warning")
    assert "hybridshear edmd: warning: failed checks: " in r.stderr
    assert "ordering_Q6: Q6 = " in r.stderr
    assert "status=warning" in r.stdout


def test_edmd_cli_good_run_is_ok_and_quiet(tmp_path, edmd_good):
    out = tmp_path / "good.json"
    args = [f"--{k.replace('_', '-')}={v}" for k, v in EDMD_GOOD.items()]
    r = _cli("edmd", *args, "--quiet", "--json", out)
    assert r.returncode == 0, r.stderr
    doc = read_result(out)
    _assert_judged(doc, "ok")
    assert "warning" not in r.stderr
    # the CLI and the registry run the same scene to the same numbers and verdict
    assert doc["observables"]["T"] == edmd_good["observables"]["T"]
    assert doc["checks"] == json.loads(edmd_good.to_json())["checks"]


@pytest.mark.slow
def test_driven_edmd_run_judges_itself():
    m = methods.get("edmd")
    doc = m.run(m.scene(phi=0.2, e_n=0.9, drive="antidrag", n_particles=108, equilibrate=20.0,
                        produce=2000.0, seed=7))
    assert doc["status"] in ("ok", "warning")
    _assert_judged(doc, doc["status"])
    names = {c["name"] for c in doc["checks"]}
    assert {"lambda_window", "decorrelation_eta_star"} <= names


# ------------------------------------------------------------------------------- DSMC --
def test_dsmc_good_and_coarse_time_step():
    m = methods.get("dsmc")
    good = m.run(m.scene(**DSMC_GOOD))
    _assert_judged(good, "ok")
    assert {c["name"]: c for c in good.checks}["dsmc_time_step"]["passed"] is True
    coarse = m.run(m.scene(**DSMC_GOOD, dt=0.3))
    _assert_judged(coarse, "warning")
    # the coarse step is what is flagged.  Its 20 blocks of T are marginal for T's correlation
    # time (lag-1 z 1.8 on average over 26 seeds with the per-pair-majorant kernel, above 3.09 in
    # 3 of them, seed 11 among them), so decorrelation_T may be flagged beside it
    assert "dsmc_time_step" in _failed(coarse)
    assert _failed(coarse) <= {"dsmc_time_step", "decorrelation_T"}


def test_dsmc_simulation_and_cli(tmp_path):
    from hybridshear.dsmc import DSMCSimulation, DSMCScene
    doc = DSMCSimulation(DSMCScene(**DSMC_GOOD, dt=0.3)).run().result()
    _assert_judged(doc, "warning")
    out = tmp_path / "d.json"
    args = [f"--{k.replace('_', '-')}={v}" for k, v in DSMC_GOOD.items()]
    r = _cli("dsmc", *args, "--dt=0.3", "--no-progress", "--json", out)
    assert r.returncode == 0, r.stderr
    line = [x for x in r.stderr.splitlines() if "hybridshear dsmc: warning: failed checks: " in x]
    assert len(line) == 1 and "dsmc_time_step" in line[0]  # (and decorrelation_T: see above)
    _assert_judged(read_result(out), "warning")


# ----------------------------------------------------------------------------- LAMMPS --
def test_lammps_soft_spheres_are_a_warning(tmp_path):
    m = methods.get("lammps")
    doc = m.run(m.scene(**LAMMPS_SOFT))
    _assert_judged(doc, "warning")
    assert "lammps_overlap_depth" in _failed(doc)
    out = tmp_path / "l.json"
    args = [f"--{k.replace('_', '-')}={v}" for k, v in LAMMPS_SOFT.items()]
    r = _cli("lammps", *args, "--no-progress", "--json", out)
    assert r.returncode == 0, r.stderr
    assert "hybridshear lammps: warning: failed checks:" in r.stderr
    assert "lammps_overlap_depth: deepest overlap" in r.stderr
    _assert_judged(read_result(out), "warning")


@pytest.mark.slow
def test_lammps_stiff_long_enough_run_is_ok():
    m = methods.get("lammps")
    doc = m.run(m.scene(phi=0.3, e_n=0.7, n_particles=108, stiffness=1e6, equilibrate_strain=2.0,
                        produce_strain=6.0, n_blocks=10, seed=10))
    _assert_judged(doc, "ok")
    assert {c["name"]: c for c in doc.checks}["lammps_overlap_depth"]["passed"] is True


# ------------------------------------------------------------------ theory and `run` --
def test_theory_has_nothing_to_judge():
    m = methods.get("theory")
    doc = m.run(m.scene(phi=0.2, e_n=0.8))
    assert doc["status"] == "ok" and doc["checks"] == [] and m.checks == ()


def test_run_command_prints_the_verdict(tmp_path):
    out = tmp_path / "r.json"
    r = _cli("run", "--method", "edmd", "--phi", "0.5", "--e-n", "0.9", "--observable", "p",
             "--tolerance", "0.1", "--n-particles", "108", "--equilibrate", "0", "--produce", "1",
             "--seed", "1", "--no-progress", "--json", out)
    assert r.returncode == 0, r.stderr
    assert "verdict: warning (failed checks: ordering_Q6" in r.stdout
    assert "hybridshear run: warning: failed checks:" in r.stderr
    doc = read_result(out)
    assert doc["status"] == "warning"
    # a warning run still reports what it measured
    assert doc["diagnostics"]["plan"]["measured"]["value"] == doc["observables"]["pressure"]
    t = _cli("run", "--method", "theory", "--phi", "0.2", "--e-n", "0.8", "--observable", "p",
             "--tolerance", "0.1")
    assert t.returncode == 0 and "verdict: ok (0 of 0 checks pass, 0 skipped)" in t.stdout


# ----------------------------------------------------------------- store and verdicts --
def test_table_judges_a_document_written_before_the_checks(tmp_path):
    """A stored document without ``checks`` gets its verdict in the table; the file is kept."""
    m = methods.get("edmd")
    doc = json.loads(m.run(m.scene(**EDMD_FCC)).to_json())
    old = {k: v for k, v in doc.items() if k not in ("checks", "reason")} | {"status": "ok"}
    st = Store(tmp_path / "s")
    key = scene_hash(old["scene"])
    st.write(key, old)
    before = st.result_path(key).read_bytes()
    from hybridshear.sweep.table import to_csv
    (row,) = list(csv.DictReader(io.StringIO(to_csv(st.root))))
    assert row["status"] == "warning" and "ordering_Q6" in row["failed_checks"].split()
    assert row["reason"].startswith("failed checks: ")
    p, d = row["checks"].split("/")
    assert int(d) > int(p) > 0
    assert st.result_path(key).read_bytes() == before
    v = verdict_of(old)
    assert v["judged"] and v["stored_status"] == "ok" and v["first_failure"] == "ordering_Q6"


def test_phi_max_is_the_last_phi_before_the_first_failing_point():
    def pt(phi, status, failed=()):
        return {"scene": {"phi": phi, "e_n": 0.9, "e_t": -1.0}, "status": status,
                "failed_checks": list(failed),
                "first_failure": "failed" if status == "failed" else (failed[0] if failed else None)}
    pts = [pt(0.6, "warning", ["ordering_Q6"]), pt(0.5, "ok"), pt(0.55, "ok"),
           pt(0.62, "ok"), pt(0.5, "failed")]
    (fam,) = phi_max(pts[:4])
    assert (fam["phi_max"], fam["first_failure"], fam["phi_first_failure"]) == (0.55,
                                                                                "ordering_Q6", 0.6)
    (fam,) = phi_max([pts[4], pts[2]])
    assert math.isnan(fam["phi_max"]) and fam["first_failure"] == "failed"
    (fam,) = phi_max([pts[1], pts[2]])
    assert fam["phi_max"] == 0.55 and fam["first_failure"] is None


@pytest.mark.skipif(not TABLE2.is_dir(), reason="committed Table 2 store not present")
def test_table2_store_points_named_by_the_issue_are_rejected():
    pts = {(p["scene"]["phi"], p["scene"]["e_n"], p["scene"]["e_t"], p["scene"]["n_particles"]): p
           for p in verdicts(TABLE2)}
    assert len(pts) >= 237          # the Table 2 sweep's 237, then the Table 1 walk past φ_max
    # 691 286 collapse-guard collisions, 7 % of all
    guard = pts[(0.57, 0.7, 1.0, 500)]
    assert guard["status"] == "warning" and "collapse_guard" in guard["failed_checks"]
    # Q6 = 0.164: crystallised
    crystal = pts[(0.63, 0.98, -1.0, 500)]
    assert crystal["status"] == "warning" and crystal["first_failure"] == "ordering_Q6"
    # the stored documents are not modified: they still say ok
    assert guard["stored_status"] == crystal["stored_status"] == "ok"
