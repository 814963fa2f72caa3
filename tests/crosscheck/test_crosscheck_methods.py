"""Cross-checks between the methods (all ``-m slow``; see :mod:`hybridshear.workflow.crosscheck`).

Tolerances are fixed in :mod:`hybridshear.workflow.crosscheck`: EDMD against the Enskog DSMC at φ ≤ 0.2 within
3 combined standard errors plus a 3 % allowance for the Enskog equation; EDMD against the LAMMPS
ladder extrapolated to k → ∞ within 3 combined standard errors.  At φ = 0.4–0.5 the EDMD–Enskog gap
is measured and printed, not asserted to vanish.

Reused elsewhere, not duplicated here: EDMD elastic equilibrium against Carnahan–Starling
(``tests/test_edmd_physics.py``), the DSMC against the Enskog/Sonine theory (``tests/test_dsmc.py``,
``tests/test_theory.py::test_usf_gaussian_closure_against_enskog_dsmc``).
"""
import math

import pytest

pytestmark = pytest.mark.slow


def _show(rows):
    for r in rows:
        d = r.as_dict()
        print(f"{r.check} {r.scene} {d['quantity']}: {r.a:.5g} ± {r.a_err:.2g} vs {r.other} "
              f"{r.b:.5g} ± {r.b_err:.2g}  ({100 * r.rel:+.2f} %, {r.z:+.1f} sigma) {r.verdict}")


# Measured 2026-12-12 (N = 500, 2000 collisions per particle): at φ = 0.1, e_n = 0.8 EDMD is above
# the Enskog DSMC by +5.7 % in T (9σ), +4.9 % in p, +5.3 % in −P_xy.  It is not noise (seeds 1–3
# agree) and it grows with the box: T = 2.813, 2.871, 2.91, 2.943 for N = 108, 256, 500, 2048
# against DSMC 2.753 ± 0.006 — the velocity correlations that molecular chaos neglects.  It was a
# strict xfail of the test below; on the neighbour-list EDMD and the grouped DSMC (2026-12-17) the
# same run gives T 2.8715 ± 0.016 against 2.7344 ± 0.010 (+5.0 %, 7.1σ), so the excess is the same
# but sits on the edge of the 3σ + 3 % allowance (0.137 against 0.139) and the xfail passed by a
# hair.  The finding is what is asserted now: EDMD above Enskog by more than 3 combined σ
# (``test_edmd_exceeds_enskog_at_phi_0_1_alpha_0_8``); the tolerance of the other cases is unchanged.
_ENSKOG_CASES = [(0.05, 0.9), (0.05, 0.8), (0.1, 0.9), (0.2, 0.9), (0.2, 0.8)]


@pytest.mark.parametrize("phi,alpha", _ENSKOG_CASES)
def test_edmd_matches_enskog_dsmc_in_usf(crosscheck, phi, alpha):
    rows, ed, ds = crosscheck.compare_edmd_dsmc(phi, alpha)
    _show(rows)
    print(ed.notes)
    # finite size: the box spans many mean free paths and the sheared state stays uniform
    assert ed.notes["box_over_mfp"] > 5.0
    assert ed.notes["profile_max_z_n"] < 4.0 and ed.notes["profile_max_z_T"] < 4.0
    assert ed.notes["overlaps"] == 0
    checked = [r for r in rows if r.other == "dsmc" and r.allowance is not None]
    assert len(checked) == 4
    bad = [(r.quantity, r.rel, r.z) for r in checked if r.verdict != "pass"]
    assert not bad, bad


def test_edmd_exceeds_enskog_at_phi_0_1_alpha_0_8(crosscheck):
    # the excess of the comment above: T, p and −P_xy of EDMD above the Enskog DSMC, each by more
    # than 3 combined standard errors, in a box that is uniform and far from overlapping
    rows, ed, ds = crosscheck.compare_edmd_dsmc(0.1, 0.8)
    _show(rows)
    assert ed.notes["profile_max_z_n"] < 4.0 and ed.notes["profile_max_z_T"] < 4.0
    assert ed.notes["overlaps"] == 0
    by = {r.quantity: r for r in rows if r.other == "dsmc" and r.allowance is not None}
    for q in ("T", "pressure", "shear_stress"):
        assert by[q].z > 3.0 and by[q].rel > 0.0, (q, by[q].rel, by[q].z)


@pytest.mark.parametrize("alpha", [0.9, 0.8])
@pytest.mark.parametrize("phi", [0.4, 0.5])
def test_enskog_gap_at_high_density_is_measured(crosscheck, phi, alpha):
    # the failure of molecular chaos (seed 001 §3): reported, not asserted to vanish
    rows, ed, ds = crosscheck.compare_edmd_dsmc(phi, alpha, gap=True)
    _show(rows)
    edmd_rows = [r for r in rows if r.check.startswith("EDMD")]
    assert len(edmd_rows) == 4
    for r in edmd_rows:
        assert r.verdict == "gap" and r.sigma > 0 and math.isfinite(r.z)


def test_edmd_matches_lammps_ladder_extrapolated(crosscheck, tmp_path):
    rows, rep = crosscheck.lammps_ladder(tmp_path / "ladder")
    _show(rows)
    from hybridshear.lammps.ladder import format_report
    print(format_report(rep))
    assert len(rows) == 4
    bad = [(r.quantity, r.rel, r.z) for r in rows if r.verdict != "pass"]
    assert not bad, bad
