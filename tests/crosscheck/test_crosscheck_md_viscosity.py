"""η* of the driven USF (seed 000) by EDMD with the anti-drag drive against the Enskog DSMC (slow).

The comparison and its tolerance live in ``workflows/md_viscosity.py`` (fixed there before the MD
was measured): where Enskog should hold (φ ≤ 0.2) |η*_MD − η*_DSMC| ≤ 3 combined standard errors
+ 3 % of η*_DSMC (Enskog's own expected error); at φ ≥ 0.3 the measured gap is printed, not
asserted.  MD: N = 500, replica standard errors (24 replicas at φ ≤ 0.2, 12 above); DSMC: N = 10⁵ on the same a* window.

Runs go to a fresh temporary folder, or to ``$HYBRIDSHEAR_MD_VISCOSITY_OUT`` (e.g. the workflow's
``workflows/results/md_viscosity``, whose cached runs are then reused).
"""
import importlib.util
import math
import os
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

_PATH = Path(__file__).resolve().parents[2] / "workflows" / "md_viscosity.py"


@pytest.fixture(scope="module")
def mdv():
    name = "hybridshear_workflow_md_viscosity"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, _PATH)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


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
    assert md["failed"] == 0 and md["overlaps"] == 0
    # the same a* window: the window means of a* agree to a few per cent
    assert md["a_star"] == pytest.approx(ds["a_star"], rel=0.05)
    return md, ds, v


@pytest.mark.parametrize("alpha", [0.9, 0.8])
@pytest.mark.parametrize("phi", [0.1, 0.2])
def test_md_eta_matches_enskog_dsmc(mdv, out, phi, alpha):
    md, ds, v = _measure(mdv, out, alpha, phi, mdv.REPLICAS_ENSKOG)
    assert v["asserted"]
    assert abs(v["dev"]) <= v["tolerance"], v


@pytest.mark.parametrize("alpha", [0.9, 0.8])
@pytest.mark.parametrize("phi", [0.3, 0.4, 0.5])
def test_md_eta_gap_at_high_density_is_measured(mdv, out, phi, alpha):
    # Enskog's molecular chaos fails at high density: the gap is reported, not asserted
    md, ds, v = _measure(mdv, out, alpha, phi, mdv.REPLICAS_GAP)
    assert not v["asserted"] and v["pass"] is None
    assert math.isfinite(v["rel"]) and md["total"] > 0
