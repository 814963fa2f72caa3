"""Linear stability of the USF (Navier–Stokes Enskog hydrodynamics): exact limits."""
import math

import numpy as np
import pytest

from hybridshear.theory import chi_cs, zeta0_star
from hybridshear.theory.stability import (critical_size, critical_sizes, growth_rate, hydro,
                                          kappa_star, longwave_criterion, matrix)


def test_elastic_limit_gives_the_equilibrium_hydrodynamic_modes():
    # α = 1: no shear in the base state; two shear modes −(η/n)k², sound at the adiabatic speed
    # c² = (∂p/∂n)_T + 2 p (∂p/∂T)_n/(3 n²), every mode damped
    hd = hydro(1.0, 0.2)
    assert hd.gamma_dot == 0.0
    k = 1e-3
    ev = np.linalg.eigvals(matrix(hd, k, "z"))
    c = math.sqrt(hd.p_n + 2.0 * hd.p * hd.p_T / (3.0 * hd.n ** 2))
    assert np.max(np.abs(ev.imag)) / k == pytest.approx(c, rel=1e-6)
    assert np.sum(np.isclose(ev.real, -hd.eta / hd.n * k * k, rtol=1e-9)) == 2
    assert np.all(growth_rate(1.0, 0.2, np.geomspace(1e-3, 5, 30), "y") < 0)


def test_elastic_enskog_conductivity():
    # κ/κ0 of the elastic Enskog gas (first Sonine): χ⁻¹[(1 + (12/5)φχ)² + (512/25π)φ²χ²]
    for phi in (0.05, 0.2, 0.4):
        chi = chi_cs(phi)
        ref = ((1 + 2.4 * phi * chi) ** 2 + 512 / (25 * math.pi) * phi ** 2 * chi ** 2) / chi
        assert kappa_star(1.0, phi)[0] == pytest.approx(ref, rel=1e-12)


def test_uniform_temperature_mode_decays_at_the_cooling_rate():
    # k = 0: heating ∝ √T, cooling ∝ T^{3/2} around the steady USF → δT decays at exactly ζ
    for a, phi in ((0.9, 0.05), (0.7, 0.3)):
        hd = hydro(a, phi)
        ev = np.linalg.eigvals(matrix(hd, 0.0, "y"))
        zeta = zeta0_star(a, phi) * hd.n / (5.0 / 16.0 / math.sqrt(math.pi))  # ζ0* ν0 at T = 1
        assert ev.real.min() == pytest.approx(-zeta, rel=1e-9)
        assert np.allclose(np.sort(np.abs(ev))[:4], 0.0, atol=1e-12)


@pytest.mark.parametrize("a,phi", [(0.8, 0.1), (0.7, 0.05), (0.9, 0.1)])
def test_vorticity_long_waves_grow_at_the_local_balance_rate(a, phi):
    # along z each layer keeps γ̇: at k → 0, s = k √(−(∂p/∂n) along the local heating-cooling
    # balance), the clustering criterion computed separately from the balance itself
    hd = hydro(a, phi)
    lw = longwave_criterion(a, phi, "z")
    assert lw < 0
    k = 1e-5
    assert growth_rate(a, phi, k, "z") / k == pytest.approx(math.sqrt(-hd.p / hd.n * lw), rel=1e-3)


@pytest.mark.parametrize("a,phi", [(0.8, 0.1), (0.8, 0.2), (0.8, 0.3), (0.7, 0.3), (0.9, 0.05)])
def test_small_k_growth_sign_follows_the_long_wave_criterion(a, phi):
    for d in ("y", "z"):
        s = growth_rate(a, phi, 1e-4, d)
        assert (s > 0) == (longwave_criterion(a, phi, d) < 0), d


def test_critical_size_is_where_growth_changes_sign():
    lc = critical_size(0.8, 0.1, "z")
    kc = 2 * math.pi / lc
    assert growth_rate(0.8, 0.1, 0.99 * kc, "z") > 0
    assert growth_rate(0.8, 0.1, 1.01 * kc, "z") < 0
    # more inelastic → smaller critical box (the clustering length scales like ℓ/√(1−α²))
    assert critical_size(0.7, 0.1, "z") < lc < critical_size(0.9, 0.1, "z")


def test_invalid_input():
    with pytest.raises(ValueError, match="direction"):
        matrix(hydro(0.8, 0.1), 0.1, "x")
    with pytest.raises(ValueError, match="phi"):
        hydro(0.8, 0.7)


def test_critical_sizes_gives_both_directions_and_refuses_outside_its_range():
    # low φ: clustering along the vorticity z only; dense: gradient banding along y only
    y, z = critical_sizes(0.8, 0.1)
    assert math.isinf(y) and z == critical_size(0.8, 0.1, "z")
    y, z = critical_sizes(0.8, 0.4)
    assert y == critical_size(0.8, 0.4, "y") and math.isinf(z)
    with pytest.raises(ValueError, match="phi"):
        critical_sizes(0.8, 0.6)
    with pytest.raises(ValueError, match="alpha"):
        critical_sizes(0.0, 0.1)
