"""The planner's noise model and equilibration as the atlas calibrates them
(hybridshear.planner.atlas_fit.fit_noise_correction, fit_equilibration; the planner's use of
them in hybridshear.planner.model)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hybridshear.planner import atlas_fit
from hybridshear.planner import model as pm


def _row(phi, n, c, value, error, failed="", eq=500.0, e_n=0.9, obs="T"):
    return {"method": "edmd", "observable": obs, "value": value, "error": error,
            "status": "warning" if failed else "ok", "phi": phi, "e_n": e_n, "e_t": -1.0,
            "n_particles": n, "produce": c, "equilibrate": eq, "failed_checks": failed}


def _box_runs(rng, phi, c_f, boxes=30):
    """Per box one long run (c = 40 000) and short ones (c = 300, 1000, 3000) whose scatter is
    σ_block √(1 + c_f/c) while they report σ_block = A/√(N c)."""
    rows = []
    for b in range(boxes):
        n, a, truth = 500, 0.3, 1.0 + 0.01 * b
        for c in (40000.0, 300.0, 1000.0, 3000.0):
            sb = a / math.sqrt(n * c)
            v = truth + rng.normal() * sb * math.sqrt(1.0 + c_f / c)
            rows.append(_row(phi, n + b * 0, c, v, sb, e_n=0.5 + 0.01 * b))
    return rows


def test_the_noise_correction_recovers_the_true_scatter_of_short_runs():
    """Runs of one box whose true scatter exceeds their block errors by √(1 + 600/c): the fit
    finds c_f near 600, the z of the short runs against the long one is too wide with the
    block errors and unit-width with the correction; an honest set (c_f = 0) gets ≈ 0."""
    rng = np.random.default_rng(7)
    rows = _box_runs(rng, 0.3, 600.0) + _box_runs(rng, 0.5, 600.0)
    fit = atlas_fit.fit_noise_correction(rows)
    assert fit["phi"] == [0.3, 0.5]
    assert all(300.0 < c < 1200.0 for c in fit["c_f"])
    assert fit["rms_z_block"] > 1.15 and 0.85 < fit["rms_z_corrected"] < 1.15
    honest = atlas_fit.fit_noise_correction(_box_runs(rng, 0.3, 0.0) + _box_runs(rng, 0.5, 0.0))
    assert all(c < 150.0 for c in honest["c_f"]) and 0.85 < honest["rms_z_block"] < 1.15
    # a run that failed a check is no noise sample; nor is a box whose runs disagree
    rep = atlas_fit.repeat_rows(rows + [_row(0.3, 7, 100.0, 9.0, 0.01, "steady_state_T")])
    assert all(r["clean"] or r["n"] == 7 for r in rep)
    assert not [r for r in atlas_fit.repeat_rows([_row(0.3, 8, 100.0, 1.0, 0.01),
                                                  _row(0.3, 8, 1000.0, 1.0, 0.001),
                                                  _row(0.3, 8, 1000.0, 1.5, 0.001)])]


def test_the_equilibration_is_the_shortest_length_the_transient_checks_pass():
    ok = [_row(0.4, 500, 500.0, 1.0, 0.01, eq=500.0) for _ in range(20)]
    short = [_row(0.4, 500, 500.0, 1.0, 0.01, "steady_state_T" if i < 6 else "", eq=200.0)
             for i in range(20)]
    assert atlas_fit.fit_equilibration(ok + short)["value"] == [500.0]
    # where 200 passes too, 200 (the planner's floor)
    fine = [_row(0.4, 500, 500.0, 1.0, 0.01, "decorrelation_T", eq=200.0) for _ in range(20)]
    assert atlas_fit.fit_equilibration(ok + fine)["value"] == [200.0]
    # every length tried still ordering: twice the longest; small ordered boxes do not count
    dense = [_row(0.6, 500, 1000.0, 1.0, 0.01, "ordering_Q6", eq=1000.0) for _ in range(5)]
    small = [_row(0.6, 108, 1000.0, 1.0, 0.01, "ordering_Q6", eq=5000.0) for _ in range(5)]
    fit = atlas_fit.fit_equilibration(dense + small)
    assert fit["value"] == [2000.0] and fit["transient_failures"] == [{"1000": [5, 5]}]


def test_the_planner_runs_long_enough_for_the_corrected_noise():
    """With c_f the planner's EDMD run has A/√(N c) √(1 + c_f/c) within its noise budget, is
    longer than without, and equilibrates as the table says."""
    base = pm.load_model()
    m = {**base, "edmd": {**base["edmd"], "n_max": 500,
                          "noise_correction": {"phi": [0.3, 0.5], "c_f": [800.0, 800.0]},
                          "equilibrate_phi": {"phi": [0.3, 0.5], "value": [500.0, 1000.0]}}}
    plain = {**base, "edmd": {**base["edmd"], "n_max": 500}}
    a, b, n = 0.3, 0.004, 500
    c = pm.edmd_length(a, b, n, 800.0)
    assert pm.edmd_sigma(a, n, c, 800.0) == pytest.approx(b, rel=1e-12)
    assert pm.edmd_length(a, b, n) == pytest.approx(a * a / (n * b * b), rel=1e-12)
    new = pm.plan_edmd(m, 0.4, 0.9, "T", 0.02)
    old = pm.plan_edmd(plain, 0.4, 0.9, "T", 0.02)
    assert new.settings["equilibrate"] == 800.0 and old.settings["equilibrate"] == pm.EDMD_EQ
    st = new.settings
    sig = pm.edmd_sigma(pm._stat_a(m, "edmd", "T", 0.4, 0.9), st["n_particles"], st["produce"],
                        800.0)
    assert sig == pytest.approx(new.stat, rel=1e-12) and new.error <= 0.02
    assert st["produce"] * st["n_particles"] > old.settings["produce"] * \
        old.settings["n_particles"]
