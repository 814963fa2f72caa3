"""Enskog DSMC of uniform shear flow (hybridshear.dsmc).

Fast tests: conservation laws, exact equilibrium Enskog results (collision frequency and equation of
state), the f0 sampler's moments, input errors, the result document.  Slow tests (``-m slow``): HCS
cumulant vs Sonine, elastic η0* at φ = 0.42 vs Enskog, η* vs theory on the α × φ grid for both
drives, thresholds φ0, undriven USF θ and τ_xy.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hybridshear.dsmc import kernels as K
from hybridshear.dsmc.scene import DSMCScene
from hybridshear.dsmc.simulation import DSMCReplica, DSMCSimulation, block_error
from hybridshear.io.result import validate_result
from hybridshear.scene import SceneError
from hybridshear.theory import chi_cs, eta0_star, eta_star, sonine_c, zeta0_star


def _replica(**kw):
    base = dict(phi=0.2, e_n=0.8, n_particles=4000, drive="none", dt=0.1, seed=3)
    base.update(kw)
    return DSMCReplica(DSMCScene(**base))


# --- conservation ------------------------------------------------------------------------
def test_momentum_conserved_exactly_with_shear_and_inelasticity():
    r = _replica(e_n=0.7, shear_rate=1.0, lambda_start=0.3, lambda_window=0.2, lambda_end=0.1)
    p0 = r.velocities.sum(axis=0)
    for _ in range(20):
        r.advance(10)
    v = r.velocities
    p1 = v.sum(axis=0)
    scale = np.abs(v).sum()
    assert r.collisions_per_particle > 15
    # rounding only: each of ~3e4 collisions conserves V_i + V_j exactly up to 1 ulp
    assert np.all(np.abs(p1 - p0) < 1e-10 * scale)


def test_energy_conserved_exactly_elastic_without_shear():
    r = _replica(e_n=1.0, shear_rate=0.0)
    k0 = 0.5 * (r.velocities ** 2).sum()
    for _ in range(10):
        r.advance(10)
    k1 = 0.5 * (r.velocities ** 2).sum()
    assert r.collisions_per_particle > 8
    assert abs(k1 - k0) < 1e-11 * k0


def test_antidrag_restores_energy_lost_in_collisions_without_shear():
    # HCS + anti-drag: the rescaling is exactly the energy lost, so T stays at its start value
    r = _replica(e_n=0.6, shear_rate=0.0, drive="antidrag")
    t0 = r.temperature
    r.advance(100)
    v = r.velocities
    assert abs((v ** 2).sum() / (3 * len(v)) - t0) < 1e-10
    assert np.all(np.abs(v.mean(axis=0)) < 1e-12)


# --- exact equilibrium Enskog results (α = 1, no shear) ------------------------------------
def test_elastic_equilibrium_collision_frequency_and_equation_of_state():
    phi = 0.3
    r = _replica(phi=phi, e_n=1.0, shear_rate=0.0, n_particles=20000, equilibrate=0, produce=40)
    r.run()
    ts = r.time_series
    # ν_c = 4√π n σ² χ √T for a Maxwellian: the DSMC rate over ν_M is 1
    nu, nu_e = block_error(ts["nu_over_nuM"], 10)
    assert abs(nu - 1.0) < 4 * nu_e + 1e-3
    # Enskog equation of state: p = n T (1 + 4 φ χ), isotropic
    chi = chi_cs(phi)
    for q in ("Pc_xx", "Pc_yy", "Pc_zz"):
        m, e = block_error(ts[q], 10)
        assert abs(m - 4 * phi * chi) < 4 * e + 2e-3 * 4 * phi * chi
    for q in ("Pc_xy", "Pk_xy"):
        m, e = block_error(ts[q], 10)
        assert abs(m) < 5 * e + 1e-3
    c, ce = block_error(ts["cumulant"], 10)
    assert abs(c) < 5 * ce + 2e-3


def test_f0_sampler_has_the_sonine_cumulant():
    # f0 = f_MB [1 + c S2(ξ²)] has 3<V⁴>/(5<V²>²) − 1 = c and <V²> = 3T exactly
    from numba import njit

    @njit(cache=False)
    def draw(n, t, c, fmax):
        out = np.empty((n, 3))
        for p in range(n):
            out[p, 0], out[p, 1], out[p, 2] = K.sample_f0(t, c, fmax)
        return out

    K.seed_rng(11)
    c = 0.2
    xs = np.array([0.0, 2.5, 40.0])
    fmax = float(np.max(1 + c * (0.5 * xs ** 2 - 2.5 * xs + 1.875)))
    v = draw(400_000, 2.0, c, fmax)
    v2 = (v ** 2).sum(axis=1)
    assert abs(v2.mean() / 6.0 - 1.0) < 0.01
    cum = 3 * (v2 ** 2).mean() / (5 * v2.mean() ** 2) - 1
    assert abs(cum - c) < 0.015


# --- a short driven run ---------------------------------------------------------------------
def test_driven_run_result_document(tmp_path):
    scene = DSMCScene(phi=0.2, e_n=0.8, n_particles=3000, drive="bgk", lambda_start=0.1,
                      lambda_window=0.08, lambda_end=0.06, n_replicas=2, seed=5)
    sim = DSMCSimulation(scene).run()
    doc = sim.result()
    validate_result(doc)
    o = doc["observables"]
    for k in ("eta_star", "eta_star_kinetic", "eta_star_collisional"):
        assert math.isfinite(o[k]) and math.isfinite(doc["errors"][k])
    assert "nu0" in o["nu_convention"]
    assert abs(o["eta_star"] - o["eta_star_kinetic"] - o["eta_star_collisional"]) < 1e-9
    assert doc["diagnostics"]["bgk_redraws"] > 0
    assert doc["diagnostics"]["max_mean_velocity_removed"] < 1e-10
    # a coarse sanity check only (the physics comparison is the slow test)
    th = eta_star(0.8, 0.2, "bgk").total
    assert 0.7 * th < o["eta_star"] < 1.3 * th
    json.dumps(doc)


# --- input errors ---------------------------------------------------------------------------
@pytest.mark.parametrize("kw,name", [
    (dict(e_t=0.5), "e_t"), (dict(drive="heat"), "drive"), (dict(dt=0.0), "dt"),
    (dict(n_particles=1), "n_particles"), (dict(lambda_window=0.5), "lambda_window"),
    (dict(phi=0.7), "phi"),
])
def test_bad_scene_names_parameter(kw, name):
    with pytest.raises(SceneError) as exc:
        DSMCScene(**kw)
    msg = str(exc.value)
    assert name in msg and "allowed" in msg and "\n" not in msg


def test_cli_bad_input_one_line():
    out = subprocess.run([sys.executable, "-m", "hybridshear.cli", "dsmc", "--e-n", "1.5"],
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "e_n" in out.stderr


def test_default_window_resolved_and_ordered():
    s = DSMCScene(phi=0.5)
    assert 0 < s.lambda_end < s.lambda_window < s.lambda_start
    # σ a/√T = 10.8 φ a* ≤ 0.16 at the window start, a* = (5√π χ/8) λ/l0
    assert 10.8 * 0.5 * 5 * math.sqrt(math.pi) * chi_cs(0.5) / 8 * s.lambda_window <= 0.16 + 1e-12
    assert DSMCScene(phi=0.2, lambda_start=0.3).lambda_start == 0.3


def test_scene_any_n_and_kinds():
    assert DSMCScene(n_particles=12345).kind == "transient"
    assert DSMCScene(drive="none", e_n=0.9).kind == "steady"
    assert DSMCScene(drive="none", e_n=1.0).kind == "transient"
    assert DSMCScene(shear_rate=0.0).kind == "hcs"
    assert DSMCScene().to_dict()["method"] == "dsmc"


@pytest.mark.parametrize("replicas", [1, 2])
def test_steady_run_carries_its_block_series_and_is_judged_on_them(replicas):
    """The per-block T and shear stress of the production window (replica-averaged block by
    block) are in the document, so the steady-state and decorrelation checks run on them
    instead of being skipped."""
    sim = DSMCSimulation(DSMCScene(phi=0.2, e_n=0.8, drive="none", n_particles=500,
                                   equilibrate=10, produce=40, n_blocks=5, seed=7,
                                   n_replicas=replicas)).run()
    doc = sim.result()
    blocks = doc["diagnostics"]["blocks"]
    assert {len(v) for v in blocks.values()} == {5}
    # block means of the window rows: their mean is the window mean of the same row series
    # (blocks of equal length within one row)
    assert np.mean(blocks["T"]) == pytest.approx(doc["observables"]["T"], rel=1e-2)
    assert np.mean(blocks["shear_stress"]) == pytest.approx(
        sim.estimate_of(sim._row_shear_stress)[0], rel=1e-2)
    by = {c["name"]: c for c in doc["checks"]}
    for name in ("steady_state_T", "steady_state_shear_stress", "decorrelation_T",
                 "decorrelation_shear_stress", "equilibration_T"):
        assert by[name]["passed"] is not None, by[name]


def test_elastic_undriven_transient_gives_no_steady_theta_and_is_judged_as_transient():
    """``dsmc --e-n 1 --drive none`` (the Naitoh–Ono transient, run for η*) reported status ok
    with a "steady" θ and τ_xy (window means of a T that grows without bound), and its checks
    took it for a steady run: no λ/l0 window check.  θ and τ_xy are now only in the series."""
    sim = DSMCSimulation(DSMCScene(phi=0.2, e_n=1.0, drive="none", n_particles=300,
                                   lambda_start=0.1, lambda_window=0.08, lambda_end=0.06,
                                   n_blocks=4, seed=5)).run()
    doc = sim.result()
    validate_result(doc)
    o = doc["observables"]
    assert o["kind"] == "transient" and math.isfinite(o["eta_star"])
    assert "theta" not in o and "tau_xy" not in o and "T" not in o
    assert "theta" not in doc["errors"] and "theta" in o["time_series"]
    by = {c["name"]: c for c in doc["checks"]}
    assert by["lambda_window"]["passed"] is True
    assert by["steady_state_T"]["passed"] is None and "transient" in by["steady_state_T"]["why"]


def test_hcs_run_has_no_block_series():
    """Only the steady USF has a steady T and shear stress to judge by blocks."""
    sim = DSMCSimulation(DSMCScene(phi=0.2, e_n=0.8, n_particles=300, n_blocks=4, seed=1,
                                   shear_rate=0.0, equilibrate=2, produce=5)).run()
    assert sim.block_series() == {}
    assert "blocks" not in sim.result()["diagnostics"]


# ===================================================================== slow physics checks ====
def _run(**kw):
    return DSMCSimulation(DSMCScene(**kw)).run()


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.9, 0.8, 0.7])
def test_hcs_cumulant_vs_sonine(alpha):
    """DSMC's HCS a2 against the Sonine approximations (van Noije & Ernst 1998; Brilliantov &
    Pöschel 2006).  At α = 0.9 the first approximation is within 3σ + 10 %.  At α = 0.8 and 0.7
    DSMC lies 0.0019–0.0023 below it (measured 2026-12-12, N = 1e5): that is the expansion's
    truncation: the second approximation (a2, a3) is nearer to DSMC, by more than the error
    (the second order takes away 86–89 % of the gap in workflows/results/hcs/cumulant.csv)."""
    from hybridshear.theory.sonine import second_sonine
    sim = _run(phi=0.1, e_n=alpha, shear_rate=0.0, drive="antidrag", n_particles=100_000,
               equilibrate=20, produce=400, seed=2)
    c, e = sim.cumulant
    cs, cs2 = sonine_c(alpha), second_sonine(alpha)[0]
    print(f"HCS alpha={alpha}: DSMC c = {c:.5f} ± {e:.5f}, Sonine {cs:.5f}, second {cs2:.5f}")
    if alpha >= 0.9:
        assert abs(c - cs) < 3 * e + 0.1 * abs(cs)
    else:
        assert abs(c - cs) > 3 * e  # the first approximation misses
        assert abs(c - cs) - abs(c - cs2) > 2 * e  # the second is nearer, beyond the error
    z, ze = sim.estimate("zeta_star")
    assert abs(z / zeta0_star(alpha, 0.1) - 1) < 0.01 + 3 * ze / z


def _window(phi):
    from hybridshear.dsmc.scene import default_window
    return default_window(phi)


@pytest.mark.slow
def test_elastic_viscosity_phi042_vs_enskog():
    sim = _run(phi=0.42, e_n=1.0, drive="none", n_particles=100_000, **_window(0.42), seed=4)
    (v, e) = sim.eta_star["total"]
    th = eta0_star(0.42).total
    print(f"eta0*(0.42): DSMC {v:.4f} ± {e:.4f}, Enskog {th:.4f}")
    assert abs(v / th - 1) < 0.03 and e / v < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("drive", ["antidrag", "bgk"])
@pytest.mark.parametrize("alpha", [0.9, 0.8, 0.7])
@pytest.mark.parametrize("phi", [0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
def test_eta_star_vs_theory(phi, alpha, drive):
    p = max(phi, 1e-4)  # φ = 0 (Boltzmann) is run at φ = 10⁻⁴
    sim = _run(phi=p, e_n=alpha, drive=drive, n_particles=50_000, **_window(p), seed=7)
    (v, e) = sim.eta_star["total"]
    th = eta_star(alpha, p, drive).total
    print(f"eta* phi={phi} alpha={alpha} {drive}: DSMC {v:.4f} ± {e:.4f}, theory {th:.4f}")
    assert abs(v / th - 1) < 0.03 and e / v < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("phi", [0.1, 0.2, 0.3, 0.4])
def test_undriven_usf_theta_tau_vs_theory(phi):
    from hybridshear.theory import usf_steady
    alpha = 0.8
    sim = _run(phi=phi, e_n=alpha, drive="none", n_particles=50_000, equilibrate=100,
               produce=400, lambda_start=0.1, lambda_window=0.1, lambda_end=0.05, seed=9)
    th, the = sim.theta
    tau, taue = sim.tau_xy
    u = usf_steady(alpha, phi)
    print(f"USF phi={phi}: theta {th:.5f} ± {the:.5f} (theory {u.theta:.5f}), "
          f"tau_xy {tau:.5f} ± {taue:.5f} (theory {u.tau_xy:.5f})")
    assert abs(th / u.theta - 1) < 0.05 and abs(tau / u.tau_xy - 1) < 0.05


_ETA_CACHE: dict = {}


def _eta_point(phi, alpha, drive):
    key = (phi, alpha, drive if alpha < 1 else "elastic")
    if key not in _ETA_CACHE:
        sim = _run(phi=phi, e_n=alpha, drive=(drive if alpha < 1 else "none"),
                   n_particles=50_000, **_window(phi), seed=int(1000 * phi) + 17)
        _ETA_CACHE[key] = sim.eta_star
    return _ETA_CACHE[key]


@pytest.mark.slow
@pytest.mark.parametrize("drive", ["antidrag", "bgk"])
def test_thresholds_from_dsmc_vs_theory(drive):
    from hybridshear.dsmc.thresholds import ratio_with_error, threshold_from_ratios
    from hybridshear.theory import thresholds
    alpha = 0.8
    phis = [0.025, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
    th = thresholds(alpha, drive)
    for part in ("total", "kinetic", "collisional"):
        rr = [ratio_with_error(_eta_point(p, alpha, drive)[part], _eta_point(p, 1.0, drive)[part])
              for p in phis]
        r0, e0 = threshold_from_ratios(phis, [r[0] for r in rr], [r[1] for r in rr])
        print(f"{drive} {part}: DSMC phi0 = {r0} ± {e0}, theory {th[part]}")
        if th[part] is None:
            assert r0 is None or r0 > 0.3
        else:
            assert r0 is not None and abs(r0 - th[part]) < 0.02


def test_results_do_not_depend_on_the_thread_count():
    # random streams per chunk/group and partial sums combined in a fixed order: the same seed
    # gives bit-identical velocities and accumulators on one and on two threads (N spans several
    # groups and chunks of the kernel, and is large enough for its parallel passes; the 10 steps
    # include a re-sort after the first)
    import numba
    n = max(5 * K.GROUP, K.PARALLEL_MIN)
    assert 10 > K.SORT_EVERY
    assert n > 2 * K.CHUNK
    out = []
    for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(threads)
        r = _replica(n_particles=n, shear_rate=1.0, lambda_start=0.3, lambda_window=0.2,
                     lambda_end=0.1, drive="bgk")
        rows = [r.advance(5) for _ in range(2)]
        out.append((r.velocities, np.array(rows)))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    assert np.array_equal(out[0][0], out[1][0])
    assert np.array_equal(out[0][1], out[1][1])


@pytest.mark.slow
def test_agrees_with_the_previous_engine_on_the_reference_scenes(tmp_path):
    # tests/data/dsmc_main_reference.json: the reference scenes of tools/dsmc_agreement.py run with
    # the DSMC engine before the grouped, in-cache kernel (main at cf58396, one pair stream over the
    # whole system, seed 11); here the current engine with another seed (independent samples).
    # Every estimate must agree within 3.5 combined standard errors (the 2σ count is in the
    # printout: ~5 % expected by chance).
    import importlib.util
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location("dsmc_agreement",
                                                  root / "tools" / "dsmc_agreement.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    ref = json.loads((root / "tests" / "data" / "dsmc_main_reference.json").read_text())
    out = tmp_path / "new.json"
    tool.run(out, replicas=ref["replicas"], seed=ref["seed"] + 1)
    rows = tool.compare(ref, json.loads(out.read_text()))
    assert len(rows) == sum(len(q) for q in ref["scenes"].values())
    for name, k, va, ea, vb, eb, z in rows:
        print(f"{name} {k}: previous {va:.5g} ± {ea:.2g}, now {vb:.5g} ± {eb:.2g}, z = {z:+.2f}")
    bad = [(name, k, round(z, 2)) for name, k, *_, z in rows if not abs(z) < 3.5]
    assert not bad, bad
