"""hybridshear.workflow.dynamics (the library of workflows/kumaran2009_dynamics.py): the plumbing
on a tiny run (fast) and the physics checks that compare two independent routes (slow)."""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from hybridshear.sweep.store import Store
from hybridshear.theory import chi_cs, enskog_self_diffusion, speedy_self_diffusion
from hybridshear.workflow import dynamics as wf


def _protocol(**kw) -> dict:
    """Run lengths of a protocol (the workflow's ``--quick`` values, then ``kw``)."""
    pr = dict(name="quick", equilibrate=1500.0, produce=1500.0, min_span=8.0,
              vacf_windows=3, vacf_lag={"sheared": 1.0, "eq": 5.0}, vacf_window_max=1000,
              n_blocks=10, seed=1)
    pr.update(kw)
    return pr


def _tiny_protocol(wf) -> dict:
    return _protocol(name="tiny", equilibrate=200.0, produce=200.0, min_span=2.0, vacf_windows=2,
                     vacf_lag={"sheared": 0.05, "eq": 0.3}, n_blocks=4)


def test_tiny_run_writes_every_output_and_resumes(tmp_path):
    pr = _tiny_protocol(wf)
    pts = [wf.Point(0.45, 0.9, 1.0, n=108, frames=60, figs=("fig07",)),
           wf.Point(0.30, 1.0, -1.0, n=108, shear_rate=0.0, kind="fine", figs=("fig13",))]
    res = wf.run_workflow(tmp_path, pr, pts, progress=False)
    assert set(res["analyses"]) == {p.name for p in pts}
    for name in ("fig05_msd.png", "fig06_diffusion.png", "fig07_dxx_strain.png",
                 "fig08_dxx_temperature.png", "fig10_fs_equilibrium.png", "fig11_fs_flow.png",
                 "fig12_fs_gradient_vorticity.png", "fig13_vacf_elastic.png", "fig14_vacf.png",
                 "diffusion.csv", "report.md", "checks.json", ".gitignore"):
        assert (tmp_path / name).is_file(), name
    a = res["analyses"][pts[0].name]
    for k in ("xx", "yy", "zz"):
        assert a["D"][k] > 0 and a["D_err"][k] > 0
    assert "vacf" in res["analyses"][pts[1].name]
    rows = (tmp_path / "diffusion.csv").read_text().splitlines()
    assert len(rows) == 3 and "D_xx_err" in rows[0]
    # every point is one document of the sweep store, holding its analysis
    store = Store(tmp_path / wf.STORE)
    assert sorted(store.keys()) == sorted(wf.point_key(p, pr) for p in pts)
    doc = store.read(wf.point_key(pts[0], pr))
    assert doc["scene"] == wf.point_scene(pts[0], pr) and doc["diagnostics"]["analysis"]["D"] == a["D"]
    # resumable: nothing is rerun or re-analysed (same trajectory and store files)
    traj = tmp_path / wf.TRAJECTORIES
    stamp = {p.name: (traj / f"{p.name}.h5").stat().st_mtime for p in pts}
    docs = {k: store.result_path(k).stat().st_mtime for k in store.keys()}
    res2 = wf.run_workflow(tmp_path, pr, pts, progress=False)
    assert res2["runtime"]["cpu_run"] < 1.0
    assert {p.name: (traj / f"{p.name}.h5").stat().st_mtime for p in pts} == stamp
    assert {k: store.result_path(k).stat().st_mtime for k in store.keys()} == docs
    assert res2["analyses"][pts[0].name]["D"] == a["D"]
    # without the trajectories the store alone redraws everything, with the same numbers
    shutil.rmtree(traj)
    csv = (tmp_path / "diffusion.csv").read_text()
    res3 = wf.run_workflow(tmp_path, pr, pts, run=False, progress=False)
    assert res3["analyses"][pts[0].name]["D"] == a["D"]
    assert (tmp_path / "diffusion.csv").read_text() == csv


def test_migrated_points_keep_the_csv_numbers(tmp_path):
    """A point moved from an old diffusion.csv into the store writes the same CSV row back."""
    from hybridshear.workflow.dynamics_migrate import migrate
    pr = _tiny_protocol(wf)
    pts = [wf.Point(0.45, 0.9, 1.0, n=108, frames=60, figs=("fig07",)),
           wf.Point(0.20, 1.0, -1.0, n=108, shear_rate=0.0, kind="fine", figs=("fig13",))]
    wf.run_workflow(tmp_path / "run", pr, pts, progress=False)
    old = tmp_path / "old"
    old.mkdir()
    for f in ("diffusion.csv", "checks.json"):
        shutil.copy(tmp_path / "run" / f, old / f)
    done = migrate(Store(old / wf.STORE), old / "diffusion.csv", old / "checks.json", pr, pts,
                   "test")
    assert sorted(done) == sorted(p.name for p in pts)
    res = wf.run_workflow(old, pr, pts, run=False, progress=False)
    assert (old / "diffusion.csv").read_text() == (tmp_path / "run" / "diffusion.csv").read_text()
    assert all(a.get("migrated_from") == "test" for a in res["analyses"].values())
    assert migrate(Store(old / wf.STORE), old / "diffusion.csv", old / "checks.json", pr, pts,
                   "test") == []
    # a plain resume leaves the migrated points alone; --rerun-migrated recomputes the one that
    # feeds a curve figure (fig13: VACF) and keeps the one that does not (fig07: scalars only)
    res = wf.run_workflow(old, pr, pts, progress=False)
    assert res["runtime"]["cpu_run"] < 1.0
    assert all(a.get("migrated_from") == "test" for a in res["analyses"].values())
    res = wf.run_workflow(old, pr, pts, progress=False, rerun_migrated=True)
    fine, d = res["analyses"][pts[1].name], res["analyses"][pts[0].name]
    assert "migrated_from" not in fine and "vacf" in fine
    assert d.get("migrated_from") == "test"
    assert not wf.is_migrated(Store(old / wf.STORE).read(wf.point_key(pts[1], pr)))


def test_curve_figure_of_migrated_points_is_kept(tmp_path):
    """A curve figure whose points are there only without their curves is not redrawn."""
    from hybridshear.workflow.dynamics_figures import make_figures
    p = wf.Point(0.20, 1.0, -1.0, shear_rate=0.0, kind="fine", figs=("fig13",))
    A = {p.name: {"point": {**p.__dict__}, "name": p.name, "status": "ok", "T": 1.0,
                  "migrated_from": "test", "green_kubo_iso": 0.3, "green_kubo_iso_err": 0.01}}
    (tmp_path / "fig13_vacf_elastic.png").write_bytes(b"kept")
    written, kept = make_figures(A, tmp_path)
    assert kept == ["fig13_vacf_elastic.png"] and "fig06_diffusion.png" in written
    assert (tmp_path / "fig13_vacf_elastic.png").read_bytes() == b"kept"


def test_enskog_and_speedy_formulas():
    # D_E = 3/(8 n χ) √(T/π): at φ → 0 n χ D_E → 3/8 √(1/π)
    phi = 1e-6
    n = 6 * phi / math.pi
    assert enskog_self_diffusion(phi) * n * chi_cs(phi) == pytest.approx(
        0.375 / math.sqrt(math.pi))
    assert chi_cs(0.45) == pytest.approx((1 - 0.225) / 0.55 ** 3)
    # Speedy's fit tends to the Boltzmann value at low density and vanishes at n = 1.09
    assert speedy_self_diffusion(phi) / enskog_self_diffusion(phi) == pytest.approx(1.0, rel=1e-5)
    assert speedy_self_diffusion(1.09 * math.pi / 6) == pytest.approx(0.0, abs=1e-12)


# ----------------------------------------------------------------------------------- slow
@pytest.fixture(scope="module")
def physics_run(tmp_path_factory):
    """Three points run once: the sheared rough fluid of figs 10–12 and the elastic equilibrium
    fluid at φ = 0.2 and 0.45 (MSD and VACF runs), 10⁴ + 10⁴ collisions per particle."""
    out = tmp_path_factory.mktemp("dyn")
    # the paper protocol's run lengths (workflows/kumaran2009_dynamics.py), shorter runs
    pr = _protocol(name="test", equilibrate=1e4, produce=1e4, min_span=20.0, vacf_windows=4,
                   vacf_lag={"sheared": 1.5, "eq": 10.0}, vacf_window_max=2500, n_blocks=20)
    pts = [wf.Point(0.57, 0.9, 1.0, frames=2000, figs=("fig11", "fig12")),
           wf.Point(0.20, 1.0, -1.0, shear_rate=0.0, frames=1000, figs=("enskog",)),
           wf.Point(0.45, 1.0, -1.0, shear_rate=0.0, frames=1000, figs=("enskog",)),
           wf.Point(0.20, 1.0, -1.0, shear_rate=0.0, kind="fine", figs=("fig13",)),
           wf.Point(0.45, 1.0, -1.0, shear_rate=0.0, kind="fine", figs=("fig13",))]
    return wf.run_workflow(out, pr, pts, progress=False)


@pytest.mark.slow
def test_isf_slope_equals_msd_diffusion(physics_run):
    """Seed 001 fig. 12: −d ln F_s/d(k²t) along y and z equals D_yy, D_zz from the MSD, for
    k = 2πn/L, n = 1, 2, 3, within 3 combined standard errors."""
    rows = physics_run["checks"]["isf_vs_msd"]
    assert len(rows) == 6
    bad = [r for r in rows if not r["ok"]]
    assert not bad, bad


@pytest.mark.slow
def test_flow_direction_isf_is_advection(physics_run):
    """Seed 001 fig. 11: |F_s(k_x, t)| is the advection factor |sinc(k_x γ̇ t L/2)| of the imposed
    shear times a Gaussian envelope of the raw x-MSD (4σ up to 0.9 of the first zero), and its first
    zero is at k_x γ̇ t = 2π/L_y for n = 1, 2, 3 — the collapse on k_x t."""
    rows = physics_run["checks"]["advection"]
    assert len(rows) == 3
    assert all(math.isfinite(r["first_zero_measured"]) for r in rows), rows
    bad = [r for r in rows if not r["ok"]]
    assert not bad, bad


@pytest.mark.slow
def test_elastic_diffusion_against_enskog(physics_run):
    """Elastic equilibrium, N = 500: D from the MSD against the Enskog D_E with the known
    correlated-collision factor (Speedy's MD fit, 3σ + 5 %), and against Green–Kubo (3σ).  At
    φ = 0.2 D exceeds D_E, at φ = 0.45 it falls below (Alder, Gass & Wainwright 1970)."""
    rows = {round(r["phi"], 2): r for r in physics_run["checks"]["enskog"]}
    assert set(rows) == {0.2, 0.45}
    for r in rows.values():
        assert r["ok_speedy"], r
        assert r["ok_gk"], r
    assert rows[0.2]["D_over_DE"] - 3 * rows[0.2]["D_over_DE_err"] > 1.0
    assert rows[0.45]["D_over_DE"] + 3 * rows[0.45]["D_over_DE_err"] < 1.0


def test_flow_isf_of_diffusing_walkers_is_advection_times_gaussian(tmp_path):
    """Sheared Brownian walkers that cross the y boundary many times (√(2 D_yy t_run) ≈ L/4):
    |F_s(k_x, t)| = |sinc(k_x γ̇ t L/2)| exp(−k_x² ⟨Δx'²⟩/2) exactly (Gaussian), with
    ⟨Δx'²⟩ = 2 D_xx t + 2 D_xy γ̇ t² + (2/3) D_yy γ̇² t³ — independent of the run length.  (The
    analysis used to refer later time origins to the unwrapped y, which dephased F_s(k_x).)"""
    from hybridshear.analysis.isf import SelfISF
    from hybridshear.analysis.synthetic import sheared_brownian_frames, write_h5md
    from hybridshear.io.trajectory import open_trajectory

    D = ((0.05, 0.01, 0.0), (0.01, 0.05, 0.0), (0.0, 0.0, 0.05))
    p = tmp_path / "bw.h5"
    write_h5md(p, sheared_brownian_frames(400, 400, box=(8.0, 8.0, 8.0), D=D, dt=0.05, seed=3),
               1.0)
    u, meta = open_trajectory(p)
    r = SelfISF(u, meta, multiples=(1, 2), directions="x", n_blocks=3).run().results
    meta.close()
    for name, n in (("kx1", 1), ("kx2", 2)):
        k = 2 * math.pi * n / 8.0
        # the first lobe, k_x γ̇ t L/2 < 0.9π (later lobes carry the ~1/√N scatter of the
        # empirical y distribution)
        t = r.time[r.time * k * 8.0 / 2 < 0.9 * math.pi]
        msd = 2 * D[0][0] * t + 2 * D[0][1] * t ** 2 + (2 / 3) * D[1][1] * t ** 3
        pred = np.abs(np.sinc(k * t * 8.0 / 2 / math.pi)) * np.exp(-0.5 * k * k * msd)
        np.testing.assert_allclose(r.abs_F[name][: t.size], pred, atol=0.01)


def test_a_selection_run_without_write_leaves_the_outputs(tmp_path):
    """``--only`` runs a selection with write=False: the figures, CSV and report drawn from all
    points stay as they are (drawn from the selection, a curve figure would come out empty)."""
    (tmp_path / "fig11_fs_flow.png").write_bytes(b"kept")
    res = wf.run_workflow(tmp_path, _tiny_protocol(wf), [], run=False, progress=False,
                          write=False)
    assert res["analyses"] == {} and res["checks"] is None
    assert (tmp_path / "fig11_fs_flow.png").read_bytes() == b"kept"
    assert not (tmp_path / "report.md").exists() and not (tmp_path / "diffusion.csv").exists()


def _stored_point(tmp_path, p: "wf.Point", pr: dict, *, status: str, checks: list[dict],
                  analysis: dict | None, reason: str | None = None) -> Store:
    """A store holding one hand-made result document of ``p`` (no run)."""
    from hybridshear.io.result import make_result
    diag = {"analysis": analysis} if analysis is not None else {}
    doc = make_result("edmd", wf.point_scene(p, pr), {"T": 1.0}, {"T": 0.0}, diag,
                      {"cpu_s": 1.0}, status="failed" if status == "failed" else "ok",
                      reason=reason, checks=checks)
    doc = dict(doc)
    doc["status"] = status
    if reason is not None:
        doc["reason"] = reason
    store = Store(tmp_path / wf.STORE)
    store.write(wf.point_key(p, pr), doc)
    return store


def test_a_point_that_is_not_ok_names_its_reason(tmp_path):
    """A warning point (its ordering checks failed) and a failed one are listed with a reason
    naming the failed checks and their values, never ``None`` (the report had printed
    ``D φ=0.58 …: None`` for warning points, whose analysis carried no reason)."""
    from hybridshear.workflow.dynamics_report import _summary
    pr = _tiny_protocol(wf)
    p = wf.Point(0.58, 0.9, -1.0, n=256, figs=("fig05",), seed=2, ordered=True)
    q = wf.Point(0.50, 1.0, -1.0, shear_rate=0.0, kind="fine", figs=("fig13",))
    checks = [{"name": "ordering_Q6", "passed": False, "value": 0.378},
              {"name": "overlaps", "passed": True, "value": 0.0}]
    ana = {"version": wf.ANALYSIS_VERSION, "status": "warning", "failed_checks": ["ordering_Q6"],
           "T": 1.0, "Q6": 0.378}
    # the document's own reason predates a re-judging: the present verdicts are named instead
    store = _stored_point(tmp_path, p, pr, status="warning", checks=checks, analysis=ana,
                          reason="failed checks: steady_state_T, ordering_Q6")
    _stored_point(tmp_path, q, pr, status="failed", checks=[], analysis=None,
                  reason="overlaps: 3 pairs")
    traj = tmp_path / wf.TRAJECTORIES
    a = wf.analyse_point(p, pr, store, traj)
    b = wf.analyse_point(q, pr, store, traj)
    assert a["reason"] == "failed checks: ordering_Q6 = 0.378"
    assert b["reason"] == "overlaps: 3 pairs"
    # ordering where the paper shows it makes the warning point valid; the failed one is not
    assert wf.is_valid(a) and not wf.is_valid(b)
    assert not wf.is_valid({**a, "point": {**a["point"], "ordered": False}})
    text = "\n".join(_summary({p.name: a, q.name: b}, {**pr, "name": "tiny"}, {}, [p, q], []))
    assert "None" not in text
    assert "ordering_Q6 = 0.378" in text and "overlaps: 3 pairs" in text
    assert "valid: 1" in text and "not valid: 1" in text


def test_point_reason_is_never_none_unless_ok():
    assert wf.point_reason({"status": "ok", "failed_checks": []}) is None
    assert wf.point_reason({"status": "warning", "failed_checks": ["ordering_q6"]}) == \
        "failed checks: ordering_q6"
    assert wf.point_reason({"status": "warning"}) == "status 'warning', no reason recorded"
    assert wf.point_reason({"status": "failed"}) == "status 'failed', no reason recorded"


def test_melted_points_keep_the_fcc_points_keys():
    """``start`` enters a point's store identity only when it is not the FCC default, so the
    stored FCC points keep their keys; ``ordered`` never does."""
    pr = {**_tiny_protocol(wf), "melt": {"e_n": 0.9, "strain": 2.0, "relax": 50.0,
                                          "q6_max": 0.1}}
    p = wf.Point(0.55, 1.0, -1.0, shear_rate=0.0, kind="fine")
    assert "start" not in wf.point_scene(p, pr) and "melt" not in wf.point_scene(p, pr)
    assert wf.point_key(p, pr) == wf.point_key(wf.Point(0.55, 1.0, -1.0, shear_rate=0.0,
                                                        kind="fine", ordered=True), pr)
    m = wf.Point(0.55, 1.0, -1.0, shear_rate=0.0, kind="fine", start="melt")
    assert wf.point_scene(m, pr)["melt"] == pr["melt"] and m.name.endswith("_melt")
    assert wf.point_key(m, pr) != wf.point_key(p, pr)


def test_a_melted_replica_counts_by_its_fluid_windows():
    """A melted start is valid with one fluid VACF window before it ordered, whatever its
    whole-production ordering and shear-stress checks say; not with none, nor with another
    failed check."""
    from dataclasses import asdict
    m = asdict(wf.Point(0.55, 1.0, -1.0, shear_rate=0.0, kind="fine", start="melt"))
    a = {"point": m, "status": "warning", "vacf_windows_used": 1,
         "failed_checks": ["steady_state_shear_stress", "ordering_Q6"]}
    assert wf.is_valid(a)
    assert not wf.is_valid({**a, "vacf_windows_used": 0})
    assert not wf.is_valid({**a, "failed_checks": ["ordering_Q6", "steady_state_T"]})
    fcc = {**a, "point": {**m, "start": "fcc"}}  # an FCC point that is not marked ordered
    assert not wf.is_valid(fcc)


def test_sign_lobes_of_a_damped_cosine():
    """A damped cosine has one lobe per half period while it is above the noise."""
    from hybridshear.workflow.dynamics_report import sign_lobes
    t = np.linspace(0.0, 10.0, 2001)
    psi = np.exp(-t / 3.0) * np.cos(math.pi * t)   # sign changes at t = 0.5, 1.5, ...
    err = np.full_like(t, 0.01)
    lobes = sign_lobes(t, psi, err)
    # |ψ| > 3σ = 0.03 while e^(−t/3) > 0.03: every half period up to t = 10 is a lobe
    assert [s for s, *_ in lobes] == [1, -1] * 5 + [1]
    assert lobes[1][1] == pytest.approx(0.5, abs=0.02) and lobes[1][2] == pytest.approx(
        1.5, abs=0.03)
    assert lobes[1][3] == pytest.approx(-math.exp(-1 / 3.0), abs=0.01)
    # beneath the noise nothing is a lobe
    assert sign_lobes(t, 0.001 * psi, err) == []
