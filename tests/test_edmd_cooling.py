"""The homogeneous cooling state by EDMD with velocity rescaling: the cumulant estimator, the
rescaling, ζ* and c against the first Sonine theory (fast, loose) and against the Enskog DSMC
HCS (slow, in units of the combined error)."""
import math

import numpy as np
import pytest

from hybridshear.edmd import Simulation
from hybridshear.edmd.cooling import RESCALE_INTERVAL, cumulant
from hybridshear.scene import Scene, SceneError
from hybridshear.theory import sonine_c, zeta0_star


def test_cumulant_of_exact_distributions():
    # six velocities ±e_x, ±e_y, ±e_z: |c| = 1 for all, ⟨c⁴⟩/⟨c²⟩² = 1, a2 = 3/5 − 1
    v = np.vstack([np.eye(3), -np.eye(3)])
    assert cumulant(v) == pytest.approx(-0.4, abs=1e-15)
    # a Maxwellian has a2 = 0 (sampling error ~ √(8/(3N)))
    g = np.random.default_rng(1).standard_normal((400_000, 3))
    assert abs(cumulant(g)) < 5 * math.sqrt(8 / 3 / 400_000)
    # a2 does not depend on the temperature or on a mean flow
    assert cumulant(3.0 * g[:1000] + 5.0) == pytest.approx(cumulant(g[:1000]), rel=1e-12)


@pytest.fixture(scope="module")
def hcs():
    sim = Simulation(Scene(phi=0.1, e_n=0.8, n_particles=108, shear_rate=0.0, equilibrate=20,
                           produce=1500, n_blocks=10, seed=4))
    return sim, sim.run(progress=False)


def test_hcs_rescales_to_unit_temperature(hcs):
    sim, doc = hcs
    assert doc["status"] == "ok", doc.get("reason")
    ts = sim.cooling_run.time_series
    # T_end: the kinetic T just before each rescaling; every stretch starts at T = 1 and cools
    # by about (1 − α²)/3 per collision per particle
    drop = 1.0 - ts["T_end"]
    expect = (1 - 0.8 ** 2) / 3 * RESCALE_INTERVAL
    assert np.all(drop > 0) and abs(np.mean(drop) / expect - 1) < 0.15
    snap = sim.snapshot()
    # after the run T is within one stretch of 1 (never 1e-33 as without the rescaling)
    t_now = np.sum((snap["velocity"] - snap["velocity"].mean(0)) ** 2) / (3 * 108)
    assert 1 - 2 * expect < t_now <= 1 + 1e-12
    assert doc["diagnostics"]["rescalings"] == len(ts["T"])


def test_hcs_zeta_and_cumulant_near_sonine(hcs):
    _, doc = hcs
    o, e = doc["observables"], doc["errors"]
    assert o["kind"] == "hcs" and o["nu_convention"]
    # ζ* = ζ/ν0 (ν0 without χ): the Enskog value (5/12) χ (1 − α²)(1 + 3c/16) up to velocity
    # correlations at φ = 0.1 (a few %)
    assert abs(o["zeta_star"] / zeta0_star(0.8, 0.1) - 1) < 0.05 + 5 * e["zeta_star"] / o[
        "zeta_star"]
    assert abs(o["cumulant"] - sonine_c(0.8)) < 5 * e["cumulant"] + 0.005


def test_hcs_refuses_checkpoints_and_frames(tmp_path):
    sim = Simulation(Scene(phi=0.1, e_n=0.8, n_particles=108, shear_rate=0.0, produce=10))
    with pytest.raises(SceneError, match="homogeneous cooling"):
        sim.run(checkpoint=tmp_path / "c.ck")


def _dsmc_hcs(alpha, phi):
    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCSimulation
    sc = DSMCScene(phi=phi, e_n=alpha, shear_rate=0.0, drive="antidrag", n_particles=100_000,
                   equilibrate=20, produce=400, seed=2)
    return DSMCSimulation(sc).run(progress=False).result()


#: φ = 0.1: dilute enough that the EDMD velocity correlations (absent from the Enskog DSMC and
#: the Sonine theory) are small; N = 500 (box 6.2 mean free paths, below the clustering size)
PHI = 0.1


def _edmd_hcs(alpha):
    sim = Simulation(Scene(phi=PHI, e_n=alpha, n_particles=500, shear_rate=0.0, equilibrate=50,
                           produce=8000, n_blocks=20, seed=3))
    doc = sim.run(progress=False)
    assert doc["status"] == "ok", doc.get("reason")
    o, e = doc["observables"], doc["errors"]
    print(f"EDMD HCS alpha={alpha} phi={PHI}: c = {o['cumulant']:.5f} ± {e['cumulant']:.5f} "
          f"(Sonine {sonine_c(alpha):.5f}), zeta* = {o['zeta_star']:.5f} ± {e['zeta_star']:.5f} "
          f"(Enskog {zeta0_star(alpha, PHI):.5f})")
    return o["cumulant"], e["cumulant"]


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.9, 0.8])
def test_hcs_cumulant_edmd_vs_sonine(alpha):
    c, ce = _edmd_hcs(alpha)
    cs = sonine_c(alpha)
    # the first Sonine approximation is within ~10 % of the exact a2 for α ≥ 0.7
    assert abs(c - cs) < 3 * ce + 0.1 * abs(cs)


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.9, pytest.param(0.8, marks=pytest.mark.xfail(
    strict=True, reason="EDMD c above DSMC by 4-6 σ at α = 0.8: the N = 500 box is at 0.79 of "
                        "the HCS shear-instability size (see docstring)"))])
def test_hcs_cumulant_edmd_vs_dsmc(alpha):
    """Measured 2026-12-17: α = 0.9 EDMD −0.01501 ± 0.00057, DSMC −0.01571 ± 0.00022 (1.1 σ).

    α = 0.8: one seed of the cell engine gave −0.01275 ± 0.00055 against DSMC −0.01450 ± 0.00022
    (2.95 σ, a pass by luck); seeds 1–3 give −0.01158 ± 0.00045 against −0.01427 ± 0.00011
    (5.8 σ), the neighbour-list engine −0.01146 ± 0.00078 (4.1 σ; 0.1 σ from the cell engine's
    three seeds). The excess grows with the box relative to the HCS shear-instability size L_c
    (workflows/results/hcs/report.md: at α = 0.7, +0.000 at L/L_c = 0.25 up to +0.004 at 0.79),
    so it is the finite box, not the engine; kept as a strict xfail, the tolerance not widened."""
    c, ce = _edmd_hcs(alpha)
    ds = _dsmc_hcs(alpha, PHI)
    cd, cde = ds["observables"]["cumulant"], ds["errors"]["cumulant"]
    print(f"DSMC HCS alpha={alpha}: c = {cd:.5f} ± {cde:.5f}")
    assert abs(c - cd) < 3 * math.hypot(ce, cde)
