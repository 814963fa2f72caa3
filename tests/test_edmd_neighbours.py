"""Neighbour shells: the shell radius chosen per box (the φ table, a given value),
and checkpoints that keep the shell and cells they were written with."""
import math

import numpy as np
import pytest

from hybridshear.edmd import Simulation
from hybridshear.edmd import layout as L
from hybridshear.edmd import simulation as S
from hybridshear.scene import Scene, SceneError


def _scene(**kw):
    base = dict(phi=0.3, e_n=0.9, n_particles=256, equilibrate=20, produce=40, n_blocks=4,
                collapse_guard="none", seed=5)
    base.update(kw)
    return Scene(**base)


def test_shell_follows_phi_and_a_given_value_wins():
    # the measured optima at N = 500 (sheared): ~0.5-0.6 at φ 0.1, ~0.1-0.15 at φ 0.6, and the
    # flat optimum around 0.2-0.25 between φ 0.4 and 0.55
    lo = Simulation(Scene(phi=0.1, e_n=0.9, n_particles=500))
    hi = Simulation(Scene(phi=0.6, e_n=0.9, n_particles=500))
    assert 0.45 <= lo.diagnostics["shell_radius"] <= 0.5
    assert 0.1 <= hi.diagnostics["shell_radius"] <= 0.15
    assert lo.diagnostics["shell_radius_source"] == "phi table"
    for phi in (0.4, 0.45, 0.5, 0.55):
        assert 0.2 <= S.shell_radius(phi) <= 0.25
    eq = Simulation(Scene(phi=0.3, e_n=1.0, shear_rate=0.0, n_particles=500))
    assert eq.diagnostics["shell_radius"] == S.SKIN_EQUILIBRIUM
    given = Simulation(Scene(phi=0.1, e_n=0.9, n_particles=500), shell_radius=0.2)
    d = given.diagnostics
    assert (d["shell_radius"], d["shell_radius_start"], d["shell_radius_source"]) == \
        (0.2, 0.2, "given")
    # cells at least 1 + 2δ_s wide
    assert given.box[0] / d["list_cells_per_side"] >= 1.4
    for bad in (0.0, -0.1, math.nan, 5.0):
        with pytest.raises(SceneError, match="shell_radius"):
            Simulation(Scene(phi=0.1, e_n=0.9, n_particles=500), shell_radius=bad)


def test_checkpoint_of_an_earlier_shell_resumes_with_its_shell_and_cells(tmp_path):
    """A checkpoint written with another shell and cell grid than this version's default (as
    main's fixed 0.2 was), without the header's ``shell`` (earlier versions): it resumes with
    its own shell and cells and continues bit-identically to an uninterrupted run of that
    shell; the default here gives other cells, so a shape check against a default state would
    refuse it."""
    from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint
    scene = _scene()
    assert S.list_geometry(Simulation(scene).box[0], 256)[1] != \
        S.list_geometry(Simulation(scene).box[0], 256, shell=0.2)[1]
    ref = Simulation(scene, shell_radius=0.2).run(progress=False)
    ck = tmp_path / "run.ck"
    first = Simulation(scene, shell_radius=0.2)
    first.run(checkpoint=ck, checkpoint_every=5, progress=False,
              stop_after=first.plan.blocks[1] + 377)
    header, arrays = load_checkpoint(ck, "edmd")
    header = {k: v for k, v in header.items() if k not in ("format", "method", "shell")}
    old = tmp_path / "earlier.ck"
    save_checkpoint(old, "edmd", header, arrays)
    res = Simulation.from_checkpoint(old)
    assert res.s["fp"][L.SKIN] == 0.2
    assert int(res.s["ip"][L.NCX]) == int(first.s["ip"][L.NCX])
    assert res.diagnostics["shell_radius_source"] == "checkpoint of an earlier version"
    doc = res.run(progress=False)
    assert doc["observables"] == ref["observables"]
    assert doc["diagnostics"]["time"] == ref["diagnostics"]["time"]
    # a shell shrunk since the start (a full list) keeps its cells too
    arrays = dict(arrays)
    arrays["fp"] = arrays["fp"].copy()
    arrays["fp"][L.SKIN] *= 0.8
    shrunk = tmp_path / "shrunk.ck"
    save_checkpoint(shrunk, "edmd", header, arrays)
    res = Simulation.from_checkpoint(shrunk)
    assert res.s["fp"][L.SKIN] == pytest.approx(0.16, abs=1e-15)
    assert int(res.s["ip"][L.NCX]) == int(first.s["ip"][L.NCX])


def test_resume_keeps_the_rule_shell_and_its_source(tmp_path):
    scene = _scene()
    ck = tmp_path / "run.ck"
    first = Simulation(scene)
    first.run(checkpoint=ck, checkpoint_every=5, progress=False,
              stop_after=first.plan.blocks[1] + 377)
    res = Simulation.from_checkpoint(ck)
    assert res.diagnostics["shell_radius_start"] == first.diagnostics["shell_radius_start"]
    assert res.diagnostics["shell_radius_source"] == "phi table"
    assert np.array_equal(res.s["ip"], first.s["ip"])
