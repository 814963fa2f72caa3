"""The Python API in one argument: load_trajectory gives the Universe with its shear metadata
attached, every analysis takes it alone, and the objects print in one short line."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hybridshear.analysis.isf import SelfISF
from hybridshear.analysis.msd import ShearMSD
from hybridshear.analysis.order import BondOrder
from hybridshear.analysis.profiles import ShearProfiles
from hybridshear.analysis.vacf import VACF
from hybridshear.io.result import read_result, to_jsonable
from hybridshear.io.trajectory import (ShearMeta, TrajectoryError, load_trajectory,
                                       open_trajectory)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("api")
    h5, js = d / "run.h5md", d / "run.json"
    r = subprocess.run([sys.executable, "-m", "hybridshear", "edmd", "--phi", "0.4", "--e-n",
                        "0.9", "--n-particles", "108", "--equilibrate", "50", "--produce", "300",
                        "--n-blocks", "5", "--h5md", str(h5), "--frame-every", "0.25",
                        "--json", str(js), "--quiet"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    return h5, js


def test_one_object_carries_the_shear_metadata(run):
    u = load_trajectory(run[0])
    assert isinstance(u.shear, ShearMeta) and u.shear.n_particles == 108
    u2, meta = open_trajectory(run[0])  # the two-value form still works, and attaches it too
    assert u2.shear is meta


def _text(x) -> str:
    """Exact text of a result (complex numbers as [re, im])."""
    return json.dumps(to_jsonable(x), default=lambda z: [z.real, z.imag])


@pytest.mark.parametrize("cls", [ShearMSD, SelfISF, VACF, ShearProfiles, BondOrder])
def test_analyses_take_the_universe_alone(run, cls):
    one = cls(load_trajectory(run[0])).run()
    u, meta = open_trajectory(run[0])
    two = cls(u, meta).run()
    assert sorted(one.results) == sorted(two.results)
    for k in two.results:
        assert _text(one.results[k]) == _text(two.results[k]), k


def test_an_analysis_without_metadata_is_one_line():
    import MDAnalysis
    with pytest.raises(TrajectoryError, match="load_trajectory"):
        ShearMSD(MDAnalysis.Universe.empty(3, trajectory=True))


def test_short_reprs(run):
    u = load_trajectory(run[0])
    msd = ShearMSD(u)
    texts = [repr(u.shear), repr(msd), repr(msd.run()), repr(read_result(run[1]))]
    for t in texts:
        assert "\n" not in t and len(t) < 200, t
    assert texts[1].endswith("not run)") and texts[2].endswith(", run)")


@pytest.mark.parametrize("cls, names", [(ShearMSD, ("D", "D_err", "msd", "time")),
                                        (SelfISF, ("F", "time")), (VACF, ("psi", "time")),
                                        (ShearProfiles, ("T", "shear_rate_fit"))])
def test_result_properties_are_the_results_after_run_and_one_line_before(run, cls, names):
    a = cls(load_trajectory(run[0]))
    for name in names:
        with pytest.raises(AttributeError, match=rf"^{cls.__name__}\.{name} is not computed yet"):
            getattr(a, name)
        assert getattr(cls, name).__doc__        # documented
    a.run()
    for name in names:
        assert getattr(a, name) is a.results[name]
