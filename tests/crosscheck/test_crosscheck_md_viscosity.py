"""η* of the driven USF (seed 000) by EDMD with the anti-drag drive against the Enskog DSMC (slow).

The comparison and its tolerance live in :mod:`hybridshear.workflow.viscosity` (fixed there before
the MD was measured; ``workflows/md_viscosity.py`` writes the report): where Enskog should hold
(φ ≤ 0.2) |η*_MD − η*_DSMC| ≤ 3 combined standard errors
+ 3 % of η*_DSMC (Enskog's own expected error); at φ ≥ 0.3 the measured gap is printed, not
asserted.  MD: N = 500, replica standard errors (24 replicas at φ ≤ 0.2, 12 above); DSMC: N = 10⁵ on the same a* window.

Measured (``workflows/results/md_viscosity/report.md``): α = 0.9 at φ = 0.1, 0.2 and α = 0.8 at
φ = 0.1 pass; α = 0.8 at φ = 0.2 fails (+27 %, strict xfail): with N = 500 the box is at the
threshold of the shear instability that the global rescaling drive shares with the cooling state.

Runs go to a fresh temporary folder, or to ``$HYBRIDSHEAR_MD_VISCOSITY_OUT`` (e.g. the workflow's
``workflows/results/md_viscosity``, whose cached runs are then reused).
"""
import math
import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

@pytest.fixture(scope="module")
def mdv(viscosity):
    return viscosity


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    env = os.environ.get("HYBRIDSHEAR_MD_VISCOSITY_OUT")
    return Path(env) if env else tmp_path_factory.mktemp("md_viscosity")


def _measure(mdv, out, alpha, phi, replicas):
    md = mdv.md_point(out, alpha, phi, mdv.DELTA_MAIN, replicas)
    ds = mdv.dsmc_point(out, alpha, phi)
    v = mdv.verdict(md, ds)
    print(f"alpha={alpha} phi={phi}: MD {md['total']:.4f} ± {md['total_err']:.4f} "
          f"({md['replicas']} replicas), DSMC {ds['total']:.4f} ± {ds['total_err']:.4f}: "
          f"{100 * v['rel']:+.2f} % = {v['n_sigma']:+.1f} sigma (tolerance {v['tolerance']:.4f})")
    print(f"  window mean a*: MD {md['a_star']:.5f}, DSMC {ds['a_star']:.5f}")
    assert md["failed"] == 0 and md["overlaps"] == 0
    return md, ds, v


# Measured 2026-12-12 (N = 500, 24 replicas, Δ = 0.3): at φ = 0.2, α = 0.8 MD is 2.554 ± 0.050
# against DSMC 2.009 ± 0.007 (+27 %, 11 σ), far beyond 3 σ + 3 %.  The box is at the threshold of
# the shear instability of the cooling state under the global rescaling (stability margin
# R = ν k²/(ζ/2) = 1.01 for its slowest transverse mode, ``stability_margin``): the drive amplifies
# collective flow, whose energy in the window is well above equipartition (``--modes``).  Kept as a
# strict xfail; the tolerance is not widened.  ``test_md_eta_in_a_stable_box`` is the same point in
# a box with R = 2.8 (N = 108), chosen on that criterion before it was measured.
_ENSKOG_CASES = [(0.1, 0.9), (0.1, 0.8), (0.2, 0.9),
                 pytest.param(0.2, 0.8, marks=pytest.mark.xfail(
                     strict=True, reason="MD +27 %: box at the shear-instability threshold "
                                         "(R = 1.0, see comment)"))]


@pytest.mark.parametrize("phi,alpha", _ENSKOG_CASES)
def test_md_eta_matches_enskog_dsmc(mdv, out, phi, alpha):
    md, ds, v = _measure(mdv, out, alpha, phi, mdv.REPLICAS_ENSKOG)
    assert v["asserted"]
    # the same a* window: the window means of a* agree to a few per cent (in the unstable boxes
    # of the gap tests T carries collective flow and the rows fill the window differently)
    assert md["a_star"] == pytest.approx(ds["a_star"], rel=0.05)
    assert abs(v["dev"]) <= v["tolerance"], v


# Measured 2026-12-12 (48 replicas, cell engine): MD 2.154 ± 0.023 against DSMC 2.009 ± 0.007,
# +7.2 %, just beyond the tolerance, and this was a strict xfail.  Remeasured 2026-12-17 with more
# replicas (seeds 1–144): the cell engine (cf58396) gives 2.076 ± 0.017 (130 usable; its first 43
# alone: 2.136 ± 0.023, so the old figure was a high draw) and the neighbour-list engine
# 2.083 ± 0.016 (144; 2.065 ± 0.028 over the 48 this test runs), against DSMC 2.015 ± 0.006:
# +2.5 to +3.4 %, inside the same tolerance (3σ + 3 %), which is unchanged.
def test_md_eta_in_a_stable_box(mdv, out):
    # α = 0.8, φ = 0.2 with N = 108: R = 2.8 (the slowest transverse mode is damped)
    assert mdv.stability_margin(0.8, 0.2, 108) > 2.0
    md = mdv.md_point(out, 0.8, 0.2, mdv.DELTA_MAIN, 48, 108)
    ds = mdv.dsmc_point(out, 0.8, 0.2)
    v = mdv.verdict(md, ds)
    print(f"N=108: MD {md['total']:.4f} ± {md['total_err']:.4f}, DSMC {ds['total']:.4f}: "
          f"{100 * v['rel']:+.2f} % = {v['n_sigma']:+.1f} sigma (tolerance {v['tolerance']:.4f})")
    assert md["failed"] == 0 and md["overlaps"] == 0
    assert abs(v["dev"]) <= v["tolerance"], v


@pytest.mark.parametrize("alpha", [0.9, 0.8])
@pytest.mark.parametrize("phi", [0.3, 0.4, 0.5])
def test_md_eta_gap_at_high_density_is_measured(mdv, out, phi, alpha):
    # Enskog's molecular chaos fails at high density: the gap is reported, not asserted
    md, ds, v = _measure(mdv, out, alpha, phi, mdv.REPLICAS_GAP)
    assert not v["asserted"] and v["pass"] is None
    assert math.isfinite(v["rel"]) and md["total"] > 0
