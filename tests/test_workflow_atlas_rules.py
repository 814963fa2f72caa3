"""The atlas's reference rules (hybridshear.workflow.atlas): runs of one size averaged, the
production allocated over the sizes by the variance of the extrapolated value, and the planner's
EDMD boxes capped at the measured sizes."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hybridshear.planner.model import load_model, plan
from hybridshear.sweep.store import scene_hash
from hybridshear.workflow import atlas


def _doc(sc, n, produce, seed, t, rel, checks=()):
    s = atlas.edmd_scene(sc, n, atlas.FULL.ref_equilibrate, produce, seed, atlas.FULL.n_blocks)
    obs = {"T": t, "pressure": 2.0 * t, "shear_stress": 0.3, "nu": 0.5}
    return {"scene": s, "status": "warning" if checks else "ok", "observables": obs,
            "errors": {k: rel * v for k, v in obs.items()}, "cost": {"cpu_s": 1.0},
            "checks": [{"name": c, "passed": False, "why": c} for c in checks]}


class _Store:
    """A ledger over a few documents (any protocol): ``docs`` by key, as the real one."""

    def __init__(self, docs):
        self.docs = {scene_hash(x["scene"]): x for x in docs}
        self.memo: dict = {}

    def get(self, s):
        return self.docs.get(scene_hash(s))


def test_runs_of_one_size_are_averaged_by_their_own_variance():
    sc = atlas.AtlasScene(0.4, 0.8)
    a = _doc(sc, 1372, 9000.0, 11, 1.000, 0.002)
    b = _doc(sc, 1372, 3000.0, 12, 1.004, 0.004)       # a check run, 1 σ off
    pilot = _doc(sc, 1372, 1000.0, 13, 1.20, 0.01, ("ordering_Q6", "shear_rate_fit"))
    assert atlas.clean_run(a) and not atlas.clean_run(pilot)
    v = atlas.size_value(sc, 1372, atlas.FULL, _Store([a, b, pilot]))
    w = np.array([1 / (0.002 * 1.000) ** 2, 1 / (0.004 * 1.004) ** 2])   # σ = rel × value
    mean = float(np.dot(w, [1.000, 1.004]) / w.sum())
    t, e = atlas.value(v, "T")
    assert t == pytest.approx(mean, rel=1e-12)                 # the transient pilot left out
    assert e == pytest.approx(1 / math.sqrt(w.sum()), rel=1e-12)
    assert e < 0.002 and v["combined_runs"] == 2 and v["scene"]["produce"] == 12000.0
    # runs that disagree (6 σ) are not averaged: the longest stands
    c = _doc(sc, 1372, 3000.0, 12, 1.030, 0.004)
    assert not atlas.runs_consistent([a, c])
    assert atlas.size_value(sc, 1372, atlas.FULL, _Store([a, c])) is a
    # a size whose only run failed a flow check waits for its check run
    assert atlas.size_value(sc, 1372, atlas.FULL, _Store([pilot])) is None


def test_allocation_of_an_extrapolation_is_the_two_point_optimum():
    """With no data yet and equal noise per collision, the cheapest production for v∞ of
    v∞ + b/N from N = 500 and 4000 puts the share x_other/(x_a + x_b) of the CPU at each end
    (x = 1/N: 8/9 at the large box) and costs A²κ((x_a + x_b)/(x_a − x_b))²/Var (Elfving's
    c-optimal design of an extrapolation to x = 0)."""
    ns, amp, kap, target = [500, 4000], 2.0e3, 5e-7, (0.002) ** 2
    alloc = atlas.allocate(ns, {"T": [1e6, 1e6]}, {"T": [amp, amp]}, [kap, kap],
                           {"T": target})
    cpu = {n: kap * n * c for n, c in alloc.items()}
    total = sum(cpu.values())
    xa, xb = 1 / 500, 1 / 4000
    assert cpu[4000] / total == pytest.approx(xa / (xa + xb), abs=0.02)
    assert total == pytest.approx(amp * kap * ((xa + xb) / (xa - xb)) ** 2 / target, rel=0.03)
    # equal CPU at the two sizes needs more for the same variance
    half = [total / 2 / (kap * n) for n in ns]
    var_equal = atlas._intercept_variance(ns, [amp / (n * c) for n, c in zip(ns, half)], 1)
    assert var_equal > 1.3 * target


def test_the_chain_leaves_later_rounds_to_the_allocation():
    sc = atlas.AtlasScene(0.4, 0.8)
    d = atlas.FULL
    n0 = atlas.reference_sizes(sc, d)[0]
    pilot = _doc(sc, n0, d.pilot_produce, atlas._seed(sc, n0, 0), 1.0, 0.05)
    first = atlas.reference_chain(sc, n0, d, _Store([pilot]))[1]
    r1 = _doc(sc, n0, first["produce"], first["seed"], 1.0, 0.01)   # still far above target
    import dataclasses
    rounds = dataclasses.replace(d, allocate=False)
    assert atlas.reference_chain(sc, n0, rounds, _Store([pilot, r1]))[1] is not None
    chain, nxt, done = atlas.reference_chain(sc, n0, d, _Store([pilot, r1]))
    assert nxt is None and done and len(chain) == 2


def test_the_planner_recommends_no_box_beyond_the_measured_sizes():
    model = load_model()
    free = plan(0.2, 0.8, "T", 0.002, model=model)
    ed = [o for o in [free["choice"]] + free["alternatives"] if o["method"] == "edmd"][0]
    assert ed["settings"]["n_particles"] > 4000          # uncapped it goes to large boxes
    capped = plan(0.2, 0.8, "T", 0.002, model=model, n_max=4000)
    ed = [o for o in [capped["choice"]] + capped["alternatives"] if o["method"] == "edmd"][0]
    assert ed["settings"]["n_particles"] <= 4000
    own = dict(model, edmd=dict(model["edmd"], n_max=2048))
    ed = [o for o in [plan(0.2, 0.8, "T", 0.002, model=own)["choice"]]
          + plan(0.2, 0.8, "T", 0.002, model=own)["alternatives"] if o["method"] == "edmd"][0]
    assert ed["settings"]["n_particles"] <= 2048


def test_a_reference_above_target_gets_its_top_up_mostly_at_the_largest_box():
    """Every size has its pilot-sized first round, the 1/N line holds, the extrapolated value
    is above target: the next run is a top-up at the largest size (equal noise per collision)."""
    sc = atlas.AtlasScene(0.4, 0.8)
    d = atlas.FULL
    sizes = atlas.reference_sizes(sc, d)
    n0 = sizes[0]
    docs = [_doc(sc, n0, d.pilot_produce, atlas._seed(sc, n0, 0), 1.0 + 3.0 / n0, 0.05)]
    for n in sizes:
        nxt = atlas.reference_chain(sc, n, d, _Store(docs))[1]
        c = float(nxt["produce"])
        # the pilot asked for N c ≈ const; the runs came out at 0.4 % each (noisier than it said)
        docs.append(_doc(sc, n, c, nxt["seed"], 1.0 + 3.0 / n, 0.004))
    led = _Store(docs)
    assert all(atlas.reference_chain(sc, n, d, led)[2] for n in sizes)
    ref = atlas.reference(sc, d, led)
    assert not ref["T"]["converged"] and ref["T"]["fit_p"] > atlas.FIT_P_MIN
    plan_ = atlas.topup_plan(sc, d, led)
    cpu = {n: n * c for n, c in plan_["total_produce"].items()}
    assert max(cpu, key=cpu.get) == max(sizes)
    assert atlas.topup_scene(sc, d, led)["n_particles"] == max(sizes)
    assert "(top-up)" in atlas.scene_tasks(sc, d, led)["reference"][-1].what


# ------------------------------------------- scenes without a valid infinite-box limit ------
def _hom(doc, passed=True):
    doc["checks"] = list(doc["checks"]) + [{"name": "homogeneity", "passed": passed,
                                            "why": "worst Th2y: late mean 7 = 7 × its level; "
                                                   "largest ratios"}]
    if not passed:
        doc["status"] = "warning"
    return doc


def _phi02(slow=True, sc=atlas.AtlasScene(0.2, 0.7), t4000=0.62):
    """φ 0.2 e_n 0.7 as the store holds it: T 0.5276 … 0.5555 over N 500 … 2916 (off its 1/N
    line, ever faster), N·c·σ² of T 23 → 455 (``slow``; else flat), N 4000 failing homogeneity
    on a temperature amplitude (dropped)."""
    rows = [(500, 18000.0, 0.5276, 0.0016), (864, 7600.0, 0.5325, 0.0021),
            (1372, 24000.0, 0.5377, 0.0011), (2916, 39000.0, 0.5555, 0.0020)]
    docs = []
    for i, (n, c, t, rel) in enumerate(rows):
        if not slow:   # N·c·σ² of the smallest box at every size
            rel = 0.0016 * math.sqrt(500 * 18000.0 / (n * c))
        docs.append(_hom(_doc(sc, n, c, 100 + i, t, rel)))
    docs.append(_hom(_doc(sc, 4000, 40000.0, 200, t4000, 0.008), passed=False))
    return sc, docs


def test_a_slow_mode_beyond_the_heat_mode_size_gives_a_finite_box_below_it():
    """No critical size of uniform shear flow is known at φ 0.2 e_n 0.7, but T rises ever
    faster with L, N·c·σ² grows ×20 and the unsheared heat mode's L_c (16.9) is crossed: the
    reference is the largest box below BOX_SAFETY L_c (N 864, L 13.1), its own value and error;
    the quadratic 1/N² fit (which 4 sizes would allow) is not used."""
    sc, docs = _phi02()
    d = atlas.FULL
    assert not math.isfinite(atlas.critical_length(0.2, 0.7)[0])
    lh = atlas.heat_mode_length(0.2, 0.7)
    assert 15.3 < lh < 19.7          # between the boxes of N 1372 and 2916
    led = _Store(docs)
    used, dropped = atlas.size_plan(sc, d, led)
    assert 4000 in dropped and dropped[4000].startswith("not homogeneous")
    ref = atlas.reference(sc, d, led)
    t = ref["T"]
    assert t["reference_kind"] == atlas.KIND_FINITE and t["reference_size"] == 864
    assert t["value"] == pytest.approx(0.5325, rel=1e-12)
    assert t["L_over_Lc"] == pytest.approx(atlas.box_side(864, 0.2) / lh, rel=1e-12)
    assert t["L_over_Lc"] <= atlas.BOX_SAFETY < atlas.box_side(1372, 0.2) / lh
    assert "heat mode" in t["finite_box_why"] and "slow mode" in t["finite_box_why"]
    assert all(r["reference_kind"] == atlas.KIND_FINITE for r in ref.values())
    # T at ±0.21 %: above the target, so one run at the box, after which it converges
    assert not t["converged"] and t["homogeneity_verified"]
    top = atlas.finite_topup_scene(sc, d, led)
    assert top["n_particles"] == 864 and top["seed"] not in {x["scene"]["seed"] for x in docs}
    rel = 0.0021 * math.sqrt(7600.0 / top["produce"])          # σ² ∝ 1/c
    more = _hom(_doc(sc, 864, top["produce"], 0, 0.5325, 0.0021))
    more["scene"], more["errors"] = top, {k: rel * v for k, v in more["observables"].items()}
    after = atlas.reference(sc, d, _Store(docs + [more]))
    assert after["T"]["converged"] and atlas.finite_topup_scene(sc, d, _Store(docs + [more])) \
        is None
    # a homogeneous box whose noise falls as 1/(N c) has no slow mode: no finite box
    sc2, flat = _phi02(slow=False)
    assert atlas.reference(sc2, d, _Store(flat))["T"]["reference_kind"] != atlas.KIND_FINITE


def test_the_box_evidence_without_any_critical_size_is_no_infinite_box_reference(monkeypatch):
    """With the same evidence but no critical size computed at all, there is no box to stop
    below: no infinite-box reference, said so, not converged, and no 1/N² fit."""
    monkeypatch.setattr(atlas, "heat_mode_length", lambda phi, e_n: math.inf)
    sc, docs = _phi02(t4000=0.5555)
    docs = docs[:-1]                      # nor a broken box of its own
    ref = atlas.reference(sc, atlas.FULL, _Store(docs))
    assert all(r["reference_kind"] == atlas.KIND_LINE and not r["converged"]
               for r in ref.values())
    assert "no infinite-box reference" in ref["T"]["finite_box_why"]
    assert atlas.finite_topup_scene(sc, atlas.FULL, _Store(docs)) is None


def test_a_dense_scene_past_the_heat_mode_size_on_its_line_keeps_its_extrapolation():
    """φ 0.5 e_n 0.7: the boxes of N 1372 and 4000 are beyond the unsheared heat mode's L_c
    (10.1: the shear stabilises it), T on its 1/N line: the extrapolation stands."""
    sc, d = atlas.AtlasScene(0.5, 0.7), atlas.FULL
    assert atlas.box_side(1372, 0.5) > atlas.heat_mode_length(0.5, 0.7)
    docs = [_hom(_doc(sc, n, 4000.0, i, 0.30 - 20.0 / n, 0.002 * math.sqrt(500 / n)))
            for i, n in enumerate(atlas.reference_sizes(sc, d))]
    t = atlas.reference(sc, d, _Store(docs))["T"]
    assert t["reference_kind"] == atlas.KIND_LINE and t["value"] == pytest.approx(0.30)
    assert "finite_box_why" not in t


def test_the_check_run_after_a_failed_run_starts_where_that_run_ended():
    """A pilot (1000 + 1000 collisions per particle) that failed shear_rate_fit is followed by
    a check run as long, equilibrated for 2000: a start-up transient is gone by then, so its
    pass keeps the size and its failure (a state of the box) drops it; a check run already in
    the store (equilibrated as the pilot) keeps its key."""
    sc, d = atlas.AtlasScene(0.58, 0.8), atlas.FULL
    n0 = atlas.reference_sizes(sc, d)[0]
    pilot = _doc(sc, n0, d.pilot_produce, atlas._seed(sc, n0, 0), 0.536, 0.009,
                 ("profile_linearity",))
    chain, nxt, done = atlas.reference_chain(sc, n0, d, _Store([pilot]))
    assert not done and nxt is chain[1]
    assert nxt["equilibrate"] == d.ref_equilibrate + d.pilot_produce
    assert nxt["produce"] == d.pilot_produce and nxt["seed"] == atlas._seed(sc, n0, 1)
    old = _doc(sc, n0, d.pilot_produce, atlas._seed(sc, n0, 1), 0.518, 0.01)
    assert atlas.reference_chain(sc, n0, d, _Store([pilot, old]))[0][1] == old["scene"]

    def checked(passed):
        x = _doc(sc, n0, d.pilot_produce, 0, 0.509, 0.01, () if passed else ("profile_linearity",))
        x["scene"] = dict(nxt)
        return x
    used, dropped = atlas.size_plan(sc, d, _Store([pilot, checked(True)]))
    assert n0 in used
    used, dropped = atlas.size_plan(sc, d, _Store([pilot, checked(False)]))
    assert n0 in dropped and "profile_linearity failed in 2 runs" in dropped[n0]
