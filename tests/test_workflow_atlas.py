"""The speed–accuracy atlas (hybridshear.workflow.atlas, workflows/atlas.py) and the planner's refit
from it (hybridshear.planner.atlas_fit)."""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybridshear.sweep.store import Store
from hybridshear.workflow import atlas

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ the 1/N extrapolation ---
def test_extrapolation_recovers_a_line_exactly():
    ns = [500, 1372, 4000]
    vals = [2.0 + 30.0 / n for n in ns]
    f = atlas.extrapolate(ns, vals, [0.01, 0.01, 0.01])
    assert f["value"] == pytest.approx(2.0, rel=1e-12)
    assert f["slope"] == pytest.approx(30.0, rel=1e-9)
    assert f["chi2"] == pytest.approx(0.0, abs=1e-18)
    # equal errors: the standard error of v∞ is σ times the design's inflation factor
    assert f["error"] == pytest.approx(0.01 * atlas.inflation(ns), rel=1e-9)


def test_extrapolation_error_is_the_scatter_of_repeated_fits():
    rng = np.random.default_rng(7)
    ns = np.array([500, 2048, 4000])
    sig = np.array([0.02, 0.01, 0.015])
    fits = [atlas.extrapolate(list(ns), list(1.0 - 5.0 / ns + rng.normal(0, sig)), list(sig))
            for _ in range(4000)]
    v = np.array([f["value"] for f in fits])
    assert abs(v.mean() - 1.0) < 4 * fits[0]["error"] / math.sqrt(len(v))
    assert v.std() == pytest.approx(fits[0]["error"], rel=0.05)
    # χ² of a true model has one degree of freedom: mean 1
    assert np.mean([f["chi2"] for f in fits]) == pytest.approx(1.0, rel=0.1)


def test_sizes_off_the_one_over_n_line_fail_the_fit_probability():
    ns = [500, 1372, 4000]
    on = atlas.extrapolate(ns, [2.0 + 30.0 / n + e for n, e in zip(ns, (0.01, -0.01, 0.005))],
                           [0.01] * 3)
    assert atlas.fit_p(on) > 0.1
    # the largest box 10 σ off (a box that broke down): the intercept's error is meaningless
    off = atlas.extrapolate(ns, [2.0 + 30.0 / n for n in ns[:2]] + [2.0 + 30.0 / 4000 + 0.1],
                            [0.01] * 3)
    assert atlas.fit_p(off) < atlas.FIT_P_MIN
    assert math.isnan(atlas.fit_p(atlas.extrapolate(ns[:2], [1.0, 1.1], [0.01, 0.01])))


def test_a_uniform_flow_failure_is_confirmed_by_a_second_run_before_the_size_stops():
    """One failed shear_rate_fit (a single ~3.9 σ test) asks for another round at least as long,
    even of a precise run (φ = 0.5 e_n = 0.9 and φ = 0.55 stopped at one such failure with
    references above the target and nothing planned); a second failure of the size (unless a
    longer run of it passed), or one failed homogeneity check, stops the chain."""
    ok = {"checks": [{"name": "shear_rate_fit", "passed": True},
                     {"name": "decorrelation_T", "passed": False}]}
    banded = {"checks": [{"name": "shear_rate_fit", "passed": False, "why": "off"}]}
    layered = {"checks": [{"name": "homogeneity", "passed": False, "why": "Th2y"}]}
    assert atlas.uniform_flow(ok) and not atlas.uniform_flow(banded)
    assert atlas.not_uniform([ok, banded]) is None
    assert "2 runs" in atlas.not_uniform([banded, ok, banded])
    assert atlas.not_uniform([layered]).startswith("not homogeneous")
    sc = atlas.AtlasScene(0.3, 0.8)
    # a longer run that passed outweighs two short failures; one as short or shorter does not
    def run(produce, passed):
        return {"status": "ok", "scene": {"produce": produce},
                "checks": [{"name": "shear_rate_fit", "passed": passed, "why": "off"}]}
    assert atlas.not_uniform([run(1700, False), run(1700, False), run(4700, True)]) is None
    assert "2 runs" in atlas.not_uniform([run(1700, False), run(4700, False), run(4700, True)])
    assert "2 runs" in atlas.not_uniform([run(1700, False), run(1700, False), run(1000, True)])
    failed_long = dict(run(9000, True), status="failed")   # a failed run's checks say nothing
    assert "2 runs" in atlas.not_uniform([run(1700, False), run(1700, False), failed_long])
    n0 = atlas.reference_sizes(sc, TINY)[0]

    class Led:  # the pilot and (optionally) a first round at n0
        def __init__(self, pilot, first=None):
            self.pilot, self.first = pilot, first

        def get(self, s):
            if s["n_particles"] != n0:
                return None
            if s["produce"] == TINY.pilot_produce and s["seed"] == atlas._seed(sc, n0, 0):
                return self.pilot
            return self.first if s["seed"] == atlas._seed(sc, n0, 1) else None

    def doc(rel, **kw):
        x = dict(_doc(rel, TINY.pilot_produce), status="ok", checks=[], cost={"cpu_s": 1.0})
        x["scene"].update(n_particles=n0, equilibrate=TINY.ref_equilibrate)
        return dict(x, **kw)
    noisy, precise = doc(0.05), doc(1e-5)
    assert atlas.reference_chain(sc, n0, TINY, Led(precise))[2]          # precise: done
    chain, nxt, done = atlas.reference_chain(sc, n0, TINY, Led(noisy))
    assert nxt is not None and not done
    # a precise pilot that failed shear_rate_fit: one more run, as long as it (not sized from
    # its error: a noisy failed run would ask for the cap)
    chain, nxt, done = atlas.reference_chain(sc, n0, TINY, Led(dict(precise, **banded)))
    assert not done and nxt["produce"] == TINY.pilot_produce
    assert atlas.reference_chain(sc, n0, TINY, Led(dict(noisy, **banded)))[1]["produce"] == \
        TINY.pilot_produce
    # ... which passes: the size goes on (done: precise); which fails again: dropped
    again = dict(precise, **banded)
    again["scene"] = dict(precise["scene"], produce=nxt["produce"])
    assert atlas.reference_chain(sc, n0, TINY, Led(dict(precise, **banded), precise))[2]
    led = Led(dict(precise, **banded), again)
    assert atlas.reference_chain(sc, n0, TINY, led)[2]
    assert "shear_rate_fit failed in 2 runs" in atlas.size_plan(sc, TINY, led)[1][n0]
    # a failed homogeneity check stops at once
    chain, nxt, done = atlas.reference_chain(sc, n0, TINY, Led(dict(noisy, **layered)))
    assert nxt is None and done


# ------------------------------------------------------------------- run lengths, sizes -----
def _doc(rel: float, produce: float) -> dict:
    obs = {"T": 2.0, "pressure": 3.0, "shear_stress": 1.0, "nu": 4.0}
    return {"scene": {"produce": produce, "shear_rate": 1.0}, "observables": obs,
            "errors": {k: rel * v for k, v in obs.items()}}


def test_needed_produce_scales_the_variance_as_one_over_the_length():
    # σ_rel = 1 % at 1000 collisions per particle; 0.2 % needs 25 × as long, × safety 1.3
    need = atlas.needed_produce(_doc(0.01, 1000.0), 0.002, 1.3, 1e9)
    exact = 1000.0 * 25.0 * 1.3 * 1.25  # η* carries √(1 + 1/4) × the error of −P_xy here
    assert exact <= need < 1.1 * exact
    assert atlas.needed_produce(_doc(0.01, 1000.0), 0.002, 1.3, 5000.0) == 5000.0
    assert atlas.needed_produce(_doc(1e-4, 1000.0), 0.002, 1.3, 1e9) == 1000.0


def test_reference_boxes_stay_below_the_critical_size():
    crit = atlas._read_critical()
    for sc in atlas.FULL.scenes:
        sizes = atlas.reference_sizes(sc, atlas.FULL)
        assert len(sizes) >= 3, sc
        lmax, why = atlas.box_limit(sc.phi, sc.e_n)
        for n in sizes:
            assert atlas.box_side(n, sc.phi) <= lmax
        row = crit.get((sc.e_n, sc.phi))
        if row and math.isfinite(row["measured"]):
            assert lmax <= atlas.BOX_SAFETY * row["measured"] + 1e-9
        assert min(sizes) >= atlas.smallest_disordered_n(sc.phi, sc.e_n)


def test_eta_star_is_the_theory_documents_own():
    from hybridshear import methods
    m = methods.get("theory")
    doc = dict(m.run(m.scene_class(phi=0.3, e_n=0.8)))
    v, _ = atlas.value(doc, "eta_star")
    assert v == pytest.approx(doc["observables"]["eta_star"], rel=1e-9)


def test_pareto_and_cheapest():
    cost = np.array([1.0, 2.0, 3.0, 0.5, np.nan])
    err = np.array([0.1, 0.05, 0.07, 0.2, 0.01])
    assert list(atlas.pareto(cost, err)) == [3, 0, 1]

    def rows(label, method, cpu, bound, status="ok"):
        return [{"setting": label, "method": method, "cpu_s": cpu, "bound": bound,
                 "status": status, "reference_run": False, "ref_converged": True}
                for _ in atlas.OBSERVABLES]
    rs = rows("a", "edmd", 10.0, 0.004) + rows("b", "dsmc", 1.0, 0.03) + \
        rows("c", "theory", 0.01, 0.2) + rows("d", "lammps", 0.1, 0.001, "failed")
    assert atlas.cheapest(rs, 0.01)["setting"] == "a"
    assert atlas.cheapest(rs, 0.05)["setting"] == "b"
    assert atlas.cheapest(rs, 0.0001) is None


def test_a_started_scene_whose_reference_turned_dear_waits_its_turn(monkeypatch):
    """Started scenes go first, except one whose remaining reference is above DEFER_CPU: it is
    ordered among the scenes not started, by its cost."""
    a, b, c, h = (atlas.AtlasScene(0.2, 0.7), atlas.AtlasScene(0.3, 0.8),
                  atlas.AtlasScene(0.4, 0.9), atlas.AtlasScene(0.5, 0.9))
    d = dataclasses.replace(TINY, scenes=(a, b, c, h), held_out=(h,))
    cost = {a: 10 * atlas.DEFER_CPU, b: 100.0, c: 50.0, h: 60.0}
    monkeypatch.setattr(atlas, "reference_estimate", lambda sc, d, led: cost[sc])
    monkeypatch.setattr(atlas, "_started", lambda sc, d, led: sc in (a, b))
    # a and b (fitted) begun, h (held out) not: the held-out group is behind and goes first
    assert atlas.scene_order(d, None) == [b, h, c, a]
    cost[a] = atlas.DEFER_CPU  # at the bound it still goes first
    assert atlas.scene_order(d, None) == [b, a, h, c]


def test_held_out_scenes_are_not_starved_by_fitted_ones_that_start(monkeypatch):
    """Each fitted scene that starts jumps ahead of every scene not started; with the
    alternation always opening on the fitted group, a held-out scene never came next (the full
    atlas ran 22 fitted scenes and no held-out one).  The group with the smaller share of its
    scenes begun now opens the alternation."""
    f1, f2, f3, h1, h2 = (atlas.AtlasScene(0.1, 0.9), atlas.AtlasScene(0.2, 0.9),
                          atlas.AtlasScene(0.3, 0.9), atlas.AtlasScene(0.4, 0.9),
                          atlas.AtlasScene(0.5, 0.9))
    d = dataclasses.replace(TINY, scenes=(f1, f2, f3, h1, h2), held_out=(h1, h2))
    cost = {f1: 10.0, f2: 20.0, f3: 30.0, h1: 40.0, h2: 50.0}
    monkeypatch.setattr(atlas, "reference_estimate", lambda sc, d, led: cost[sc])
    begun: set = set()
    monkeypatch.setattr(atlas, "_started", lambda sc, d, led: sc in begun)
    ran = []
    for _ in range(5):  # start the first scene not yet begun, as run_all does
        nxt = next(sc for sc in atlas.scene_order(d, None) if sc not in begun)
        begun.add(nxt)
        ran.append(nxt)
    assert ran[:2] == [f1, h1] and ran.index(h2) < ran.index(f3)


# ------------------------------------------------------------- two processes on one store --
def test_run_all_passes_over_a_point_held_by_another_process(monkeypatch, tmp_path):
    """A task locked elsewhere is skipped for the next ready one; when only held tasks remain
    the run waits for them (here: the other process finishes "a" after one poll)."""
    class T:
        def __init__(self, key):
            self.key, self.what = key, key
    state = {"done": set(), "polls": 0, "calls": []}

    def next_tasks(d, led, lammps, extra):
        return [T(k) for k in ("a", "b", "c") if k not in state["done"]]

    def run_task(t, store, checkpoint_every=None):
        state["calls"].append(t.key)
        assert checkpoint_every == atlas.CHECKPOINT_EVERY  # a killed atlas loses little
        if t.key == "a" and state["polls"] == 0:
            return {"key": "a", "outcome": "busy"}
        state["done"].add(t.key)
        return {"key": t.key, "outcome": "ok"}

    def sleep(s):
        state["polls"] += 1
    monkeypatch.setattr(atlas, "next_tasks", next_tasks)
    monkeypatch.setattr(atlas, "run_task", run_task)
    monkeypatch.setattr(atlas.time, "sleep", sleep)
    n = atlas.run_all(TINY, Store(tmp_path / "store"), lammps=False, log=lambda s: None)
    assert state["calls"] == ["a", "b", "c", "a"]
    assert state["polls"] == 1 and n == 3


# ----------------------------------------------------------------- a tiny atlas, end to end --
TINY = dataclasses.replace(
    atlas.QUICK, name="tiny", scenes=(atlas.AtlasScene(0.3, 0.8),), held_out=(),
    n_lo=108, n_hi=500, ref_equilibrate=50.0, pilot_produce=100.0, max_produce=300.0,
    edmd=(dict(n=32, equilibrate=50.0, produce=100.0),),
    dsmc=(dict(n=500, dt=0.1, equilibrate=10.0, produce=30.0),), lammps=(), n_blocks=10)


def test_tiny_atlas_runs_resumes_and_reports(tmp_path):
    store = Store(tmp_path / "store")
    log: list[str] = []
    n = atlas.run_all(TINY, store, lammps=False, log=log.append)
    sizes = atlas.reference_sizes(TINY.scenes[0], TINY)
    assert sizes == (108, 256, 500)
    assert n >= 1 + 1 + 1 + len(sizes)  # theory, EDMD and DSMC settings, one run per size
    assert atlas.run_all(TINY, store, lammps=False, log=log.append) == 0  # resumed: nothing left
    from hybridshear.workflow.atlas_report import write_report
    prog = write_report(TINY, store, tmp_path, lammps=False)
    with open(tmp_path / "references.csv") as fh:
        refs = list(csv.DictReader(fh))
    assert {r["observable"] for r in refs} == set(atlas.OBSERVABLES)
    for r in refs:
        assert int(r["n_sizes"]) == 3 and float(r["rel_error"]) > 0
        assert set(["phi", "e_n", "e_t", "value"]) <= set(r)
    with open(tmp_path / "points.csv") as fh:
        pts = list(csv.DictReader(fh))
    methods_ = {r["method"] for r in pts}
    assert {"edmd", "dsmc", "theory"} <= methods_
    for r in pts:  # the systematic part is value/ref − 1, z its ratio to the combined error
        if r["sys"] not in ("", "nan"):
            v, ref, e, re_ = (float(r[k]) for k in ("value", "ref", "error", "ref_error"))
            assert float(r["sys"]) == pytest.approx(v / ref - 1, rel=1e-4, abs=1e-6)
            assert float(r["z"]) == pytest.approx((v - ref) / math.hypot(e, re_), rel=1e-3)
    assert (tmp_path / "maps.png").stat().st_size > 1000
    assert (tmp_path / "charts" / f"{TINY.scenes[0].name}.png").exists()
    assert prog["spent_cpu_s"] > 0 and prog["remaining_cpu_s"] == 0.0


@pytest.mark.slow
def test_quick_workflow_end_to_end(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = tmp_path / "atlas"
    r = subprocess.run([sys.executable, str(ROOT / "workflows" / "atlas.py"), str(out), "--quick"],
                       capture_output=True, text=True, env=env, timeout=3000)
    assert r.returncode == 0, r.stderr[-3000:]
    for f in ("references.csv", "points.csv", "maps.png", "maps.csv", "cost.json",
              "planner_check.csv", "plan_model.json", "report.md"):
        assert (out / f).exists(), f
    assert len(list((out / "charts").glob("*.png"))) == len(atlas.QUICK.scenes)
    with open(out / "planner_check.csv") as fh:
        checks = list(csv.DictReader(fh))
    assert checks and all(c["run_status"] in ("ok", "warning", "failed") for c in checks)
    model = json.loads((out / "plan_model.json").read_text())
    assert [0.5, 0.8, -1.0] in model["source"]["held_out"]
    assert all(s[:2] != [0.5, 0.8] for s in model["source"]["scenes"])
    # resumable: a second run finds nothing to do
    r2 = subprocess.run([sys.executable, str(ROOT / "workflows" / "atlas.py"), str(out),
                         "--quick"], capture_output=True, text=True, env=env, timeout=3000)
    assert "ran 0 points" in r2.stderr


def test_bad_until_is_one_line_and_exit_2(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, str(ROOT / "workflows" / "atlas.py"), str(tmp_path),
                        "--until", "noon"], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 2 and "--until" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_reference_off_its_one_over_n_line_judges_no_setting():
    from hybridshear.workflow.atlas_report import scene_summary
    ref = {k: {"n_sizes": 3, "rel_error": 0.001, "converged": True, "fit_p": 0.5, "chi2": 0.4}
           for k in atlas.OBSERVABLES}
    rows = [{"setting": "a", "method": "edmd", "cpu_s": 1.0, "bound": 0.004, "status": "ok",
             "reference_run": False, "ref_converged": True, "failed_checks": "",
             "reason": None} for _ in atlas.OBSERVABLES]
    sc = atlas.AtlasScene(0.2, 0.7)
    good = scene_summary(sc, rows, ref, 0.002)
    assert good["reference"] and good["best_5_judged"] and good["best_1"]["setting"] == "a"
    ref["T"].update(fit_p=1e-60, chi2=308.0, converged=False)
    bad = scene_summary(sc, rows, ref, 0.002)
    assert not bad["reference"] and not bad["best_1_judged"] and bad["best_1"] is None
    assert "T (χ² 308)" in bad["reference_why"] and "target" not in bad["reference_why"]


# ---------------------------------------------------------------- homogeneity of the sizes ---
class _SizeLedger:
    """Every reference run exists, precise (no further rounds); runs of the sizes in ``bad``
    fail the check ``check``."""

    def __init__(self, bad=(), check="homogeneity"):
        self.bad, self.check = set(bad), check

    def get(self, s):
        n = s.get("n_particles", 1)
        obs = {"T": 0.53 + 5.0 / n, "pressure": 1.0, "shear_stress": 0.2, "nu": 3.0}
        fail = n in self.bad
        return {"scene": dict(s), "status": "warning" if fail else "ok", "observables": obs,
                "errors": {k: 5e-4 * v for k, v in obs.items()}, "cost": {"cpu_s": 1.0},
                "checks": [{"name": self.check, "passed": not fail,
                            "why": f"worst Th2y: late mean 5 = 6 × its level; largest ratios"}]}


def test_an_inhomogeneous_reference_size_is_replaced_by_the_next_smaller_fcc_size():
    sc, d = atlas.AtlasScene(0.2, 0.7), atlas.FULL
    assert atlas.reference_sizes(sc, d) == (500, 1372, 4000)
    assert atlas.size_plan(sc, d, _SizeLedger()) == ((500, 1372, 4000), {})
    used, dropped = atlas.size_plan(sc, d, _SizeLedger({4000}))
    assert used == (500, 1372, 2916) and list(dropped) == [4000]
    used, dropped = atlas.size_plan(sc, d, _SizeLedger({4000, 2916}))
    assert used == (500, 1372, 2048) and sorted(dropped) == [2916, 4000]
    ref = atlas.reference(sc, d, _SizeLedger({4000}))
    assert ref["T"]["sizes"] == [500, 1372, 2916]
    assert "N=4000 not homogeneous (worst Th2y" in ref["T"]["dropped_sizes"]
    # the replacement size is planned as a reference task while it has not run
    assert not atlas.scene_tasks(sc, d, _SizeLedger({4000}))["reference"]
    led = _SizeLedger({4000})
    led.get = lambda s, g=led.get: None if s.get("n_particles") == 2916 else g(s)
    assert [t.scene["n_particles"] for t in atlas.scene_tasks(sc, d, led)["reference"]] == [2916]


def test_old_runs_of_a_size_rerun_with_mode_samples_can_drop_it():
    """A store of old documents (no mode samples) keeps its sizes; once the first production
    round of a size is run again with the samples and fails, the size is dropped (its chain
    stops there: the longer old round no longer counts)."""
    sc, d = atlas.AtlasScene(0.2, 0.7), atlas.FULL

    class Led(_SizeLedger):   # errors ∝ 1/√c, not 1/√(N c): several rounds per large size
        def get(self, s):
            doc = super().get(s)
            rel = 0.3 / math.sqrt(float(s.get("produce", 1.0)))
            doc["errors"] = {k: rel * v for k, v in doc["observables"].items()}
            return doc
    old = Led()
    old.get = lambda s, g=old.get: dict(g(s), checks=[])
    runs = [float(s["produce"]) for s in atlas.reference_chain(sc, 4000, d, old)[0]]
    assert len(runs) >= 2 and atlas.size_plan(sc, d, old) == ((500, 1372, 4000), {})
    rerun = Led({4000})
    rerun.get = lambda s, g=rerun.get, o=old.get: (g(s) if s.get("n_particles") == 4000 and
                                                   float(s["produce"]) == runs[0] else o(s))
    assert [float(s["produce"]) for s in atlas.reference_chain(sc, 4000, d, rerun)[0]] == \
        runs[:1]
    assert atlas.size_plan(sc, d, rerun)[0] == (500, 1372, 2916)


def test_a_size_is_never_dropped_for_another_check_an_old_document_or_one_flow_failure():
    sc, d = atlas.AtlasScene(0.2, 0.7), atlas.FULL
    assert atlas.size_plan(sc, d, _SizeLedger({4000}, check="decorrelation_T"))[0] == \
        (500, 1372, 4000)
    # every run of N = 4000 fails shear_rate_fit: confirmed by the second, dropped
    used, dropped = atlas.size_plan(sc, d, _SizeLedger({4000}, check="shear_rate_fit"))
    assert used == (500, 1372, 2916) and "not a uniform shear flow" in dropped[4000]
    # only its first round fails: the second (at least as long) passes, the size stays
    once = _SizeLedger({4000}, check="shear_rate_fit")
    first = atlas.reference_chain(sc, 4000, d, _SizeLedger())[0][0]
    once.get = lambda s, g=once.get, ok=_SizeLedger().get: (g(s) if s == first else ok(s))
    chain = atlas.reference_chain(sc, 4000, d, once)[0]
    assert len(chain) >= 2 and chain[1]["produce"] == chain[0]["produce"]
    assert atlas.size_plan(sc, d, once) == ((500, 1372, 4000), {})
    old = _SizeLedger()
    old.get = lambda s, g=old.get: dict(g(s), checks=[])   # written before the mode samples
    assert atlas.size_plan(sc, d, old) == ((500, 1372, 4000), {})
    assert atlas.inhomogeneous({"checks": [{"name": "homogeneity", "passed": None}]}) is None


def _mode_doc(rng, vortex=0.0, slab=0.0, samples=16, n=1000, box=16.0):
    """A sheared (γ̇ = 1, e_n 0.8) ideal-gas document whose mode series hold a transverse velocity
    modulation u_y = vortex · sin(2πz/L) or a density slab ∝ 1 + slab · cos(2πz/L)."""
    from hybridshear import checks
    from hybridshear.edmd import modes
    ser: dict = {}
    for _ in range(samples):
        pos = np.empty((0, 3))
        while len(pos) < n:
            p = rng.uniform(0, box, (2 * n, 3))
            keep = rng.uniform(size=2 * n) < (1 + slab * np.cos(2 * np.pi * p[:, 2] / box)) / (1 + slab)
            pos = np.vstack([pos, p[keep]])
        pos = pos[:n]
        vel = rng.normal(size=(n, 3))
        vel[:, 1] += vortex * np.sin(2 * np.pi * pos[:, 2] / box)
        vel[:, 0] += pos[:, 1] - box / 2
        for k, v in modes.amplitudes(pos, vel, box, 1.0).items():
            ser.setdefault(k, []).append(v)
    doc = {"scene": {"phi": 1e-6, "n_particles": n, "e_n": 0.8, "e_t": -1.0, "shear_rate": 1.0,
                     "n_blocks": 20}, "diagnostics": {"box": [box] * 3, "modes": ser}}
    doc["checks"] = [checks.homogeneity(doc)]
    return doc


def test_a_velocity_only_excess_keeps_the_size_and_a_density_slab_drops_it():
    # u_y amplitude 0.25: N (0.125)²/T = 16 × the self level, beyond the dissipative bound
    # 3.6 Γ⁻¹(1 − α/M; 16)/16 ≈ 7; the slab: N (0.25)² = 62 × S(k) = 1
    rng = np.random.default_rng(7)
    vortex = _mode_doc(rng, vortex=0.25)
    assert vortex["checks"][0]["passed"] is False and "V1zy" in vortex["checks"][0]["why"]
    assert atlas.inhomogeneous(vortex) is None
    slab = _mode_doc(rng, slab=0.5)
    assert slab["checks"][0]["passed"] is False
    assert "S1z" in atlas.inhomogeneous(slab)
    # without the samples the check's verdict stands
    bare = {"checks": vortex["checks"]}
    assert atlas.inhomogeneous(bare) == vortex["checks"][0]["why"]


# -------------------------------------------- finite boxes, probes and a curvature in 1/N ---
class _Led:
    """Every run exists: T = ``tfun(N)`` (the other observables constant), relative errors
    ``rel`` (precise enough that each size needs one run), a passed homogeneity check when
    ``modes`` (else none: an old document), and ``bad`` sizes failing it."""

    def __init__(self, tfun, rel=1e-3, modes=True, bad=(), only=None):
        self.tfun, self.rel, self.modes, self.bad, self.only = tfun, rel, modes, set(bad), only
        self.memo: dict = {}   # the documents never change: the atlas may remember

    def get(self, s):
        n = s.get("n_particles", 1)
        if self.only is not None and not self.only(s):
            return None
        obs = {"T": self.tfun(n), "pressure": 1.0, "shear_stress": 0.3, "nu": 0.28}
        checks = ([{"name": "homogeneity", "passed": n not in self.bad,
                    "why": "worst Th1z: late mean 9 = 9 × its level; largest ratios"}]
                  if self.modes else [])
        return {"scene": dict(s), "status": "ok", "observables": obs,
                "errors": {k: self.rel * v for k, v in obs.items()}, "cost": {"cpu_s": 1.0},
                "checks": checks}


def _no_probe(sc):
    """A ledger filter: every run but the homogeneity probes."""
    return lambda s: s["seed"] != atlas._seed(sc, s["n_particles"], "modes")


def _near_critical(sc):
    """T rising ever faster as L nears the scene's critical size."""
    lc = atlas.critical_length(sc.phi, sc.e_n)[0]
    return lambda n: 2.8 * (1.0 + 0.05 * (atlas.box_side(n, sc.phi) / lc) ** 4)


def test_a_box_nearing_its_instability_gets_a_finite_box_reference():
    """φ = 0.1, e_n = 0.8: L_c 34.9 (measured); T rising ever faster with L toward it has no
    infinite-box limit: the reference is the largest box (its own value and error), L/L_c given;
    the same numbers on a 1/N line, or off it the ordinary way (flattening as 1/N → 0), stay
    1/N extrapolations."""
    sc, d = atlas.AtlasScene(0.1, 0.8), atlas.FULL
    lc = atlas.critical_length(sc.phi, sc.e_n)[0]
    assert 30.0 < lc < 40.0
    tfun = _near_critical(sc)
    ref = atlas.reference(sc, d, _Led(tfun))
    t = ref["T"]
    assert t["reference_kind"] == atlas.KIND_FINITE and t["reference_size"] == 4000
    assert t["value"] == pytest.approx(tfun(4000), rel=1e-12)
    # its run and its homogeneity probe (one box, two seeds) are averaged: error 1/√2 of one's
    assert t["error"] == pytest.approx(1e-3 * tfun(4000) / math.sqrt(2.0), rel=1e-12)
    assert t["L_over_Lc"] == pytest.approx(atlas.box_side(4000, 0.1) / lc, rel=1e-12)
    assert t["L_over_Lc"] <= atlas.BOX_SAFETY
    assert t["converged"] and t["homogeneity_verified"]
    assert "no infinite-box limit" in t["finite_box_why"]
    assert all(r["reference_kind"] == atlas.KIND_FINITE for r in ref.values())
    # the line's intercept would have been below every box: the extrapolation is not the value
    assert t["line_value"] > t["value"] or t["fit_p"] < atlas.FIT_P_MIN
    # without a mode sample the box is not known homogeneous: not converged, a probe planned
    old = _Led(tfun, modes=False, only=_no_probe(sc))
    assert not atlas.reference(sc, d, old)["T"]["converged"]
    probes = atlas.probes_needed(sc, d, old)
    assert [p["n_particles"] for p in probes] == [4000, 1372, 500]
    # controls
    line = atlas.reference(sc, d, _Led(lambda n: 3.0 - 60.0 / n))["T"]
    assert line["reference_kind"] == atlas.KIND_LINE and line["converged"]
    curved = _Led(lambda n: 3.0 - 100.0 / n - 1e5 / n ** 2)
    three = atlas.reference(sc, d, curved, _base=True)["T"]
    assert three["fit_p"] < atlas.FIT_P_MIN and three["reference_kind"] == atlas.KIND_LINE
    flat = atlas.reference(sc, d, curved)["T"]     # with the fourth size: the 1/N² fit
    assert flat["reference_kind"] == atlas.KIND_QUADRATIC
    assert flat["value"] == pytest.approx(3.0, abs=1e-9)
    # (a scene with no USF instability known, φ = 0.2 e_n = 0.7, is judged on its own
    # evidence, a slow mode and the unsheared heat mode: tests/test_workflow_atlas_rules.py)


def test_a_finite_box_judges_edmd_at_its_own_n_and_sets_dsmc_and_theory_beside_it():
    r = {"reference_kind": atlas.KIND_FINITE, "value": 3.0, "error": 0.003,
         "sizes": [500, 1372, 4000], "size_values": [2.8, 2.9, 3.0],
         "size_errors": [0.002, 0.0025, 0.003]}
    assert atlas.judged_against(r, "edmd", 500) == (2.8, 0.002, True)
    assert atlas.judged_against(r, "lammps", 1372) == (2.9, 0.0025, True)
    v, e, ok = atlas.judged_against(r, "edmd", 256)
    assert math.isnan(v) and not ok
    assert atlas.judged_against(r, "dsmc", 2000) == (3.0, 0.003, False)
    assert atlas.judged_against(r, "theory", None) == (3.0, 0.003, False)
    line = dict(r, reference_kind=atlas.KIND_LINE)
    assert atlas.judged_against(line, "edmd", 256) == (3.0, 0.003, True)


def test_probes_only_where_the_reference_is_off_its_line_and_a_failed_probe_drops_the_size():
    sc, d = atlas.AtlasScene(0.2, 0.7), atlas.FULL
    assert atlas.probes_needed(sc, d, _Led(lambda n: 0.53 + 5.0 / n, modes=False)) == []
    jump = (lambda n: 0.53 + 5.0 / n + (0.1 if n == 4000 else 0.0))
    old = _Led(jump, modes=False, only=_no_probe(sc))
    probes = atlas.probes_needed(sc, d, old)
    assert [p["n_particles"] for p in probes] == [4000, 1372, 500]
    for p in probes:   # own seed, at most probe_produce, as long as the size's run otherwise
        chain = atlas.reference_chain(sc, p["n_particles"], d, old)[0]
        assert p["seed"] not in {s["seed"] for s in chain}
        assert p["produce"] == min(max(s["produce"] for s in chain), d.probe_produce)
    # the N = 4000 probe ran and failed homogeneity: the size is dropped, 2916 planned
    key = atlas.scene_hash(probes[0])

    class Probed(_Led):
        def get(self, s):
            doc = super().get(s)
            if atlas.scene_hash(s) == key:
                doc["checks"] = [{"name": "homogeneity", "passed": False,
                                  "why": "worst Th2y: late mean 5 = 6 × its level; largest"}]
            return doc
    used, dropped = atlas.size_plan(sc, d, Probed(jump, modes=False))
    assert used == (500, 1372, 2916) and "not homogeneous (worst Th2y" in dropped[4000]


def test_a_curvature_in_one_over_n_gets_a_fourth_size_and_a_fit_that_tests_it():
    """Three homogeneous sizes off their 1/N line, no instability known (φ = 0.2, e_n = 0.9):
    a fourth size is planned; with it v∞ + b/N + c/N² has one degree of freedom, recovers the
    curved truth exactly and passes, and the reference uses it."""
    sc, d = atlas.AtlasScene(0.2, 0.9), atlas.FULL
    assert not math.isfinite(atlas.critical_length(0.2, 0.9)[0])
    truth = (lambda n: 1.9 - 20.0 / n - 2.0e4 / n ** 2)
    three = _Led(truth, only=lambda s: s.get("n_particles") != 2048)
    assert atlas.reference(sc, d, three)["T"]["fit_p"] < atlas.FIT_P_MIN
    assert atlas.curvature_size(sc, d, three) == 2048
    assert [t.scene["n_particles"] for t in atlas.scene_tasks(sc, d, three)["reference"]] == \
        [2048]
    four = atlas.reference(sc, d, _Led(truth))["T"]
    assert four["sizes"] == [500, 1372, 2048, 4000]
    assert four["reference_kind"] == atlas.KIND_QUADRATIC and four["dof"] == 1
    assert four["value"] == pytest.approx(1.9, abs=1e-9) and four["chi2"] < 1e-12
    # not planned while a size's homogeneity is unknown (a probe comes first)
    assert atlas.curvature_size(sc, d, _Led(truth, modes=False,
                                            only=lambda s: s.get("n_particles") != 2048)) is None
    # a fourth size that is no homogeneous box tests nothing: left out
    assert atlas.sizes_in_use(sc, d, _Led(truth, bad={2048})) == (500, 1372, 4000)
    # a fourth size that does not fit either: no quadratic, not converged
    jumpy = atlas.reference(sc, d, _Led(lambda n: truth(n) + (0.05 if n == 2048 else 0.0)))["T"]
    assert jumpy["reference_kind"] == atlas.KIND_LINE and not jumpy["converged"]


def test_extrapolate2_recovers_a_quadratic_and_its_error_is_the_scatter():
    rng = np.random.default_rng(3)
    ns = [500, 1372, 2048, 4000]
    x = 1.0 / np.array(ns, float)
    sig = np.array([0.002, 0.002, 0.0025, 0.003])
    vals = [atlas.extrapolate2(ns, list(1.0 - 30 * x - 4e3 * x * x + rng.normal(0, sig)),
                               list(sig)) for _ in range(3000)]
    v = np.array([f["value"] for f in vals])
    assert abs(v.mean() - 1.0) < 4 * vals[0]["error"] / math.sqrt(len(v))
    assert v.std() == pytest.approx(vals[0]["error"], rel=0.06)


def test_one_flow_failure_of_a_reference_size_plans_its_check_run_and_costs_it():
    """φ = 0.5, e_n = 0.9 as the store had it: N = 4000's only run failed shear_rate_fit and the
    reference was above its target with 0 CPU s still planned; now the check run is a task and
    the cost table counts it."""
    sc, d = atlas.AtlasScene(0.5, 0.9), atlas.FULL
    base = _Led(lambda n: 0.93 + 3.0 / n)
    first = atlas.reference_chain(sc, 4000, d, base)[0][0]

    class Led(_Led):
        def get(self, s):
            if s.get("n_particles") == 4000 and s.get("seed") != first["seed"]:
                return None          # N = 4000 has only its first run
            doc = super().get(s)
            if s == first:
                doc["checks"] = [{"name": "shear_rate_fit", "passed": False,
                                  "why": "fitted du_x/dy = 1.001 ± 0.00032 (+4.0 σ)"}]
            return doc
    led = Led(lambda n: 0.93 + 3.0 / n)
    tasks = atlas.scene_tasks(sc, d, led)["reference"]
    assert [(t.scene["n_particles"], t.scene["produce"]) for t in tasks] == \
        [(4000, first["produce"])]
    assert atlas.reference_estimate(sc, d, led) > 0


def test_the_summary_of_a_finite_box_names_it_and_judges_only_its_own_n():
    from hybridshear.workflow.atlas_report import _words, scene_summary
    sc, d = atlas.AtlasScene(0.1, 0.8), atlas.FULL
    led = _Led(_near_critical(sc))
    ref = atlas.reference(sc, d, led)
    rows = atlas.point_rows(sc, d, led, ref, bias={})
    by = {(r["setting"], r["observable"]): r for r in rows}
    # an EDMD setting at N = 500 is judged against the N = 500 box, one at N = 108 not at all
    r500 = next(r for (s, o), r in by.items() if s.startswith("EDMD N=500 c=") and o == "T"
                and not r["reference_run"])
    assert r500["comparable"] and r500["ref"] == pytest.approx(_near_critical(sc)(500))
    r108 = next(r for (s, o), r in by.items() if s.startswith("EDMD N=108") and o == "T")
    assert not r108["comparable"] and math.isnan(r108["bound"])
    th = by[("theory (Enskog, Gaussian)", "T")]
    assert not th["comparable"] and math.isnan(th["bound"]) and math.isfinite(th["sys"])
    summ = scene_summary(sc, rows, ref, d.target)
    assert summ["reference_kind"] == atlas.KIND_FINITE and summ["reference"]
    assert "no infinite-box limit" in summ["reference_why"] and "L/L_c = 0.79" in \
        summ["reference_why"]
    assert "theory (Enskog, Gaussian)" in summ["infinite_system_vs_box"]
    line = _words(dataclasses.replace(d, scenes=(sc,)), {sc.name: summ})[0]
    assert "no infinite-box limit" in line and "not their error" in line


def test_unusable_store_documents_are_skipped_and_said(tmp_path):
    from hybridshear.sweep.store import Store
    store = Store(tmp_path / "store")
    store.root.mkdir(parents=True)
    (store.root / "0000000000000000.json").write_text("")             # empty
    (store.root / "1111111111111111.json").write_text('{"scene": {')   # truncated
    led = atlas.Ledger(store)
    assert led.docs == {} and len(led.bad) == 2
    said = []
    atlas.run_all(atlas.QUICK, store, lammps=False, deadline=0.0, log=said.append)
    assert len(said) == 1 and "2 unusable document(s)" in said[0]

