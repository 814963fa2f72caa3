"""hybridshear.workflow.sheared_figures: the ratios drawn (by hand) and every figure written from
a few hand-built points."""
from __future__ import annotations

import math

import pytest

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow import sheared_figures as F


def _d(**obs):
    return {"observables": {k: v[0] for k, v in obs.items()},
            "errors": {k: v[1] for k, v in obs.items()}}


def test_ratios_and_their_errors():
    d = _d(nu_star=(4.0, 0.2), pressure=(2.0, 0.1), nu=(8.0, 0.4), dissipation=(3.0, 0.3),
           T=(0.5, 0.01))
    assert F.inverse_nu_star(d) == pytest.approx((0.25, 0.2 / 16))
    r, e = F.per_collision("pressure")(d)
    assert r == 0.25 and e == pytest.approx(0.25 * math.hypot(0.05, 0.05))
    assert F.dissipation_over_nu_t(d) == pytest.approx((0.75, 0.075))
    # a zero numerator has no relative error of its own
    assert F.per_collision("pressure")(_d(pressure=(0.0, 0.1), nu=(8.0, 0.4))) == (0.0, 0.0)


def test_every_figure_is_written_from_a_few_points(tmp_path, steady_doc):
    store = Store(tmp_path / "store")
    pr = {"equilibrate": 10.0, "produce": 10.0, "n_blocks": 5}
    scenes = []
    for e_t in (-1.0, 1.0):
        for phi in (0.52, 0.54, 0.56):
            doc = steady_doc(phi, 0.9, e_t, nu_star=10.0 / (0.6 - phi), q6=0.02)
            store.write(scene_hash(doc["scene"]), doc)
            scenes.append(Scene(phi=phi, e_n=0.9, e_t=e_t, n_particles=500, **pr))
    fams = {(0.9, t): [(s.phi, store.read(scene_hash(s.to_dict()))) for s in scenes
                       if s.e_t == t] for t in (-1.0, 1.0)}
    fams[(0.8, -1.0)] = []                               # a family with no point yet
    fits = {(0.9, -1.0): {"phi_ad": 0.6, "a": 1.0, "nu0": 10.0}, (0.9, 1.0): None,
            (0.8, -1.0): None}
    F.write_figures(tmp_path, fams, fits, store, scenes, [0.9])
    for name in F.FIGURES:
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
