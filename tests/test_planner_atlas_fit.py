"""The planner's model refitted from atlas points (hybridshear.planner.atlas_fit): synthetic points
with known noise amplitudes, Enskog errors and costs are fitted back."""
from __future__ import annotations

import math

import pytest

from hybridshear.planner import atlas_fit
from hybridshear.planner.model import _stat_a, enskog_error, plan

OBS = ("T", "pressure", "shear_stress", "nu")
#: the truth of the synthetic atlas
A_EDMD = {0.1: 6.0, 0.5: 20.0}
ENSKOG = {0.9: 0.02, 0.7: 0.06}   # DSMC's signed relative error, per e_n (same at every φ)
KAPPA = 2e-6


def _rows():
    rows = []
    for phi in A_EDMD:
        for e_n in ENSKOG:
            base = dict(phi=phi, e_n=e_n, e_t=-1.0, status="ok", ref_converged=True,
                        reference_run=False, dt=math.nan, stiffness=math.nan,
                        dt_fraction=math.nan)
            for n, c in ((500, 2000.0), (2048, 8000.0)):
                for ob in OBS:
                    rows.append(dict(base, method="edmd", n_particles=n, produce=c,
                                     equilibrate=500.0, cpu_s=KAPPA * n * (500.0 + c),
                                     observable=ob, sys=0.0,
                                     stat=A_EDMD[phi] / math.sqrt(n * c)))
            for dt in (0.1, 0.03):
                for ob in OBS:
                    rows.append(dict(base, method="dsmc", n_particles=2000, produce=500.0,
                                     equilibrate=100.0, dt=dt,
                                     cpu_s=2000 * 600.0 * (1e-6 + 1e-7 / dt), observable=ob,
                                     sys=ENSKOG[e_n], stat=0.01))
            for ob in OBS:
                rows.append(dict(base, method="theory", n_particles=math.nan,
                                 produce=math.nan, equilibrate=math.nan, cpu_s=0.01,
                                 observable=ob, sys=ENSKOG[e_n] + 0.01, stat=0.0))
    return rows


def test_fit_recovers_the_synthetic_truth():
    m = atlas_fit.fit_from_atlas(_rows())
    for phi, a in A_EDMD.items():
        assert _stat_a(m, "edmd", "T", phi) == pytest.approx(a, rel=1e-9)
        assert _stat_a(m, "edmd", "eta", phi, 0.8) == pytest.approx(a, rel=1e-9)
    k = m["edmd"]["kappa_cpu_per_particle_collision"]["value"]
    assert k == pytest.approx([KAPPA, KAPPA], rel=1e-9)
    assert m["dsmc"]["cpu_a"] == pytest.approx(1e-6, rel=1e-6)
    assert m["dsmc"]["cpu_b"] == pytest.approx(1e-7, rel=1e-6)
    for e_n, err in ENSKOG.items():
        assert enskog_error(m, "T", 0.3, e_n) == pytest.approx(err, rel=1e-9)
    # linear in e_n between the tabulated ones, held outside
    assert enskog_error(m, "p", 0.3, 0.8) == pytest.approx(0.04, rel=1e-9)
    assert enskog_error(m, "p", 0.3, 0.95) == pytest.approx(0.02, rel=1e-9)
    assert m["theory"]["closure_gap"]["T"]["value"] == pytest.approx([0.01, 0.01], rel=1e-9)


def test_held_out_scenes_are_left_out_and_the_refit_plans():
    m = atlas_fit.fit_from_atlas(_rows(), exclude=[(0.5, 0.7, -1.0)])
    assert [0.5, 0.7, -1.0] not in [list(s) for s in m["source"]["scenes"]]
    res = plan(0.5, 0.7, "T", 0.05, model=m)
    assert res["choice"]["method"] in ("edmd", "dsmc", "theory", "lammps")
    with pytest.raises(ValueError):
        atlas_fit.fit_from_atlas([r for r in _rows() if r["e_t"] > 0])


def test_an_observable_without_atlas_noise_keeps_the_base_models():
    """A quick atlas whose EDMD stress errors are all undefined (too short to block) has no EDMD
    noise data for η: the refit keeps the shipped model's table for it (and says so) instead of a
    model that cannot plan η (the quick atlas ended in an InputError)."""
    from hybridshear.planner.model import load_model
    rows = [dict(r, stat=math.nan) if r["method"] == "edmd" and r["observable"] == "shear_stress"
            else r for r in _rows()]
    m = atlas_fit.fit_from_atlas(rows)
    base = load_model()
    assert m["edmd"]["stat_A"]["eta"] == base["edmd"]["stat_A"]["eta"]
    assert m["source"]["kept_from_base"]["edmd_stat_A"] == ["eta", "D"]  # D: never in the atlas
    assert _stat_a(m, "edmd", "T", 0.1) == pytest.approx(A_EDMD[0.1], rel=1e-9)  # fitted still
    res = plan(0.3, 0.8, "eta", 0.05, model=m)
    assert res["choice"]["method"] in ("edmd", "dsmc", "theory", "lammps")
