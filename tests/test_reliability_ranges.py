"""Scene ranges set by numerics, not physics (issue 7): the smallest moment of inertia and the
smallest packing fraction of an event-driven run.  Below them the run was silently wrong or
impractically slow; now the scene refuses them in one line naming the parameter and its range."""
from __future__ import annotations

import time

import numpy as np
import pytest

from hybridshear.cli import main
from hybridshear.collide import two_body
from hybridshear.dsmc.scene import DSMCScene
from hybridshear.scene import INERTIA_MIN, PHI_MIN_EDMD, Scene, SceneError


def call(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, err.strip().splitlines()


@pytest.mark.parametrize("inertia", [1e-300, 5e-324, 1e-100, 1e-20, 9.99e-7, 0.0, -1e-6])
def test_tiny_inertia_refused(inertia, capsys):
    with pytest.raises(SceneError, match=r"inertia=.*1e-06 <= inertia <= 0\.25"):
        Scene(inertia=inertia, e_t=0.5)
    rc, lines = call(["edmd", f"--inertia={inertia!r}", "--e-t=0.5", "--quiet"], capsys)
    assert rc == 2 and len(lines) == 1 and "inertia" in lines[0] and "1e-06" in lines[0]


def test_smallest_inertia_collisions_keep_energy():
    # a rough elastic collision (e_n = e_t = 1) conserves energy exactly; the rounding of
    # Δω = k × J/(2I) gives ~ε/√I relative error per collision: ≤ 1e-12 at I = 1e-6 (ε/√I = 1e-13)
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(500):
        v1, v2 = rng.normal(size=(2, 3))
        w1, w2 = rng.normal(size=(2, 3)) / np.sqrt(INERTIA_MIN)  # thermal spins, T_rot = 1
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        if np.dot(v1 - v2, k) <= 0:
            k = -k
        E = lambda a, b, wa, wb: 0.5 * (a @ a + b @ b) + 0.5 * INERTIA_MIN * (wa @ wa + wb @ wb)
        worst = max(worst, abs(E(*two_body(v1, v2, w1, w2, k, 1.0, 1.0, INERTIA_MIN))
                               / E(v1, v2, w1, w2) - 1.0))
    assert worst < 1e-12


def test_smallest_inertia_edmd_run_conserves_energy():
    from hybridshear.edmd.simulation import Simulation
    sc = Scene(phi=0.3, e_n=1.0, e_t=1.0, inertia=INERTIA_MIN, n_particles=108, shear_rate=0.0,
               equilibrate=0, produce=50, n_blocks=2, seed=3)
    sim = Simulation(sc)
    e0 = sim.kinetic_energy()
    doc = sim.run(progress=False)
    assert doc["status"] == "ok"
    # 2700 collisions of relative rounding ≤ 1e-13 each, accumulated as a random walk (≤ 1e-11)
    assert abs(sim.kinetic_energy() / e0 - 1.0) < 1e-11
    assert np.isfinite(doc["observables"]["T_rot"])


@pytest.mark.parametrize("phi", [1e-8, 1e-300, 5e-5, 9.9e-5])
def test_edmd_below_the_smallest_phi_refused_at_once(phi, capsys):
    with pytest.raises(SceneError, match=r"phi=.*0\.0001 <= phi < 0\.64.*dsmc or theory"):
        Scene(phi=phi)
    t0 = time.perf_counter()
    rc, lines = call(["edmd", f"--phi={phi!r}", "--n-particles=32", "--quiet"], capsys)
    assert rc == 2 and len(lines) == 1 and "phi" in lines[0] and "0.0001" in lines[0]
    assert time.perf_counter() - t0 < 5.0
    # the dilute limit stays open to the methods without cells
    assert DSMCScene(phi=phi).phi == phi


def test_smallest_phi_edmd_runs_in_seconds():
    from hybridshear.edmd.simulation import Simulation
    sc = Scene(phi=PHI_MIN_EDMD, n_particles=32, equilibrate=0, produce=20, n_blocks=2)
    t0 = time.process_time()
    doc = Simulation(sc).run(progress=False)
    assert doc["status"] == "ok" and doc["cost"]["collisions"] == 320
    assert time.process_time() - t0 < 10.0  # ~0.3 CPU s measured (N = 32)
