"""Event-driven engine: conservation laws, exact energy theorem, determinism, bad starts."""
import math

import numpy as np
import pytest

from hybridshear.edmd import Simulation
from hybridshear.edmd.observables import energy_budget
from hybridshear.edmd.simulation import OverlapError
from hybridshear.scene import Scene, SceneError


def _scene(**kw):
    base = dict(phi=0.5, e_n=0.9, n_particles=108, equilibrate=20, produce=40, n_blocks=4,
                collapse_guard="none")
    base.update(kw)
    return Scene(**base)


def _peculiar_momentum(sim):
    snap = sim.snapshot()
    c = snap["velocity"].copy()
    c[:, 0] -= sim.scene.shear_rate * snap["position"][:, 1]
    return c.sum(axis=0)


@pytest.mark.parametrize("e_t", [-1.0, 1.0])
def test_elastic_energy_conserved(e_t):
    # e_n = 1 and e_t = ±1 conserve translational + rotational energy exactly (no shear)
    sim = Simulation(_scene(e_n=1.0, e_t=e_t, shear_rate=0.0, phi=0.45))
    e0 = sim.kinetic_energy()
    sim.advance_collisions(100_000)
    assert abs(sim.kinetic_energy() / e0 - 1.0) < 1e-10
    assert sim.diagnostics["overlaps"] == 0
    assert sim.min_distance() > 1.0 - 1e-9


@pytest.mark.parametrize("e_t", [-1.0, 0.5])
def test_energy_theorem_exact_under_shear(e_t):
    """E_p(t2) − E_p(t1) = V τ (−γ̇ P_xy − D): exact for every trajectory, so it checks the
    Lees–Edwards images, the kinetic flight integrals, the collisional virial and ΔE together."""
    sim = Simulation(_scene(e_t=e_t))
    sim.advance_collisions(5000)
    sim._start_measuring()
    e1 = sim.kinetic_energy()
    sim.advance_collisions(30_000)
    sim._close_block()
    e2 = sim.kinetic_energy()
    fed, lost = energy_budget(sim.blocks[-1], sim.scene.shear_rate)
    assert e2 - e1 == pytest.approx(fed - lost, rel=1e-9, abs=1e-9 * e1)
    assert sim.s["rapid"].max() < 10


def test_peculiar_momentum_conserved_under_shear():
    sim = Simulation(_scene())
    p0 = _peculiar_momentum(sim)
    sim.advance_collisions(30_000)
    np.testing.assert_allclose(_peculiar_momentum(sim), p0, atol=1e-9)


def test_same_seed_same_result_and_seed_matters():
    a = Simulation(_scene(seed=3)).run(progress=False)
    b = Simulation(_scene(seed=3)).run(progress=False)
    c = Simulation(_scene(seed=4)).run(progress=False)
    assert a["observables"] == b["observables"]
    assert a["observables"]["T"] != c["observables"]["T"]


@pytest.mark.parametrize("e_t", [-1.0, 1.0])
def test_checkpoint_resume_bit_identical(tmp_path, e_t):
    scene = _scene(e_t=e_t)
    ref = Simulation(scene).run(progress=False)
    ck = tmp_path / "run.ck"
    first = Simulation(scene)
    stop = first.plan.blocks[1] + 777  # mid-block, mid-production
    part = first.run(checkpoint=ck, checkpoint_every=5, progress=False, stop_after=stop)
    assert part["status"] == "failed"
    resumed = Simulation.from_checkpoint(ck)
    assert resumed.collisions <= stop
    doc = resumed.run(progress=False)
    assert doc["observables"] == ref["observables"]
    assert doc["diagnostics"]["time"] == ref["diagnostics"]["time"]


def test_checkpoint_of_the_binary_heap_resumes(tmp_path):
    """A checkpoint of the binary-heap layout (no ``hkey``; its heap a binary heap of the event
    times): the same events, the heap rebuilt on load; the run then continues as the
    checkpoint of this layout does (the events have distinct times mid-run)."""
    from hybridshear.edmd.calendar import heap_check
    from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint
    scene = _scene(e_t=1.0)
    ck = tmp_path / "run.ck"
    first = Simulation(scene)
    first.run(checkpoint=ck, checkpoint_every=5, progress=False,
              stop_after=first.plan.blocks[1] + 777)
    header, arrays = load_checkpoint(ck, "edmd")
    header = {k: v for k, v in header.items() if k not in ("format", "method")}
    # that layout kept the event times per particle (ev_t), this one only as the heap keys
    ev_t = np.empty_like(arrays["hkey"])
    ev_t[arrays["heap"]] = arrays["hkey"]
    arrays = {k: v for k, v in arrays.items() if k != "hkey"} | {"ev_t": ev_t}
    import heapq
    entries = [(float(t), i) for i, t in enumerate(ev_t)]
    heapq.heapify(entries)  # a binary min-heap (not in general a 4-ary one)
    binary = np.array([i for _, i in entries], dtype=np.int32)
    keys = ev_t[binary]
    assert not all(keys[(s - 1) // 4] <= keys[s] for s in range(1, keys.size))
    arrays["heap"] = binary
    hpos = np.empty_like(binary)
    hpos[binary] = np.arange(binary.size, dtype=np.int32)
    arrays["hpos"] = hpos
    old = tmp_path / "binary_heap.ck"
    save_checkpoint(old, "edmd", header, arrays)
    a = Simulation.from_checkpoint(old)
    assert heap_check(a.s["heap"], a.s["hkey"], ev_t)
    assert np.array_equal(a.s["heap"][a.s["hpos"]], np.arange(scene.n_particles))
    b = Simulation.from_checkpoint(ck)
    da, db = a.run(progress=False), b.run(progress=False)
    assert da["status"] == db["status"]  # (the checks judge both the same way)
    assert da["observables"] == db["observables"]


def test_overlapping_start_refused():
    sc = _scene()
    sim = Simulation(sc)
    snap = sim.snapshot()
    pos = snap["position"].copy()
    pos[1] = pos[0] + np.array([0.5, 0.0, 0.0])
    with pytest.raises(OverlapError, match="overlap"):
        Simulation(sc, positions=pos, velocities=snap["velocity"])


def test_too_small_box_refused():
    with pytest.raises(SceneError, match="n_particles=32 .*phi=0.63"):
        Simulation(Scene(phi=0.63, n_particles=32))


def test_result_document_fields():
    doc = Simulation(_scene(e_t=0.8)).run(progress=False)
    from hybridshear.io.result import validate_result
    validate_result(doc)
    o = doc["observables"]
    for k in ("T", "T_rot", "collision_rate", "nu", "nu_star", "dissipation", "Q6", "q6",
              "shear_rate_fit"):
        assert k in o and k in doc["errors"] or k == "shear_rate_fit"
    p = np.array(o["stress"]["total"])
    np.testing.assert_allclose(p, np.array(o["stress"]["kinetic"])
                               + np.array(o["stress"]["collisional"]))
    assert p[0, 1] < 0 < p[0, 0]
    # ν* = ν/(φ²√T) and collision_rate = 2ν/n (definitions of DESIGN.md)
    n = 6 * 0.5 / math.pi
    assert o["collision_rate"] == pytest.approx(2 * o["nu"] / n, rel=1e-9)
    assert o["nu_star"] == pytest.approx(o["nu"] / (0.25 * math.sqrt(o["T"])), rel=1e-9)
    # 20 + 40 collisions per particle from the FCC start keep the lattice's order: the run's own
    # checks make it a warning (tests/test_checks_wiring.py); it did not fail
    assert doc["status"] != "failed" and doc["diagnostics"]["overlaps"] == 0


def test_guards_are_counted():
    tc = Simulation(_scene(collapse_guard="tc", tc_time=1e-3)).run(progress=False)
    vel = Simulation(_scene(collapse_guard="velocity", v0=0.5)).run(progress=False)
    none = Simulation(_scene()).run(progress=False)
    assert tc["diagnostics"]["collapse_guard_collisions"] > 0
    assert vel["diagnostics"]["collapse_guard_collisions"] > 0
    assert none["diagnostics"]["collapse_guard_collisions"] == 0


def test_resume_with_a_collapse_guard_after_collapse(tmp_path):
    # φ = 0.63, e_n = 0.5 without a guard collapses; resuming the last good checkpoint with the
    # TC guard continues (and counts the guarded collisions)
    sc = Scene(phi=0.63, e_n=0.5, n_particles=108, equilibrate=50, produce=100, n_blocks=4,
               collapse_guard="none")
    ck = tmp_path / "c.ck"
    doc = Simulation(sc).run(checkpoint=ck, checkpoint_every=2, progress=False)
    assert doc["status"] == "failed" and "collapse" in doc["reason"]
    if not ck.exists():
        pytest.skip("collapsed before the first checkpoint")
    sim = Simulation.from_checkpoint(ck, sc.replace(collapse_guard="tc", tc_time=1e-4))
    doc2 = sim.run(progress=False)
    # the run continues (not failed); at φ = 0.63 its checks flag the order and the guard
    assert doc2["status"] != "failed", doc2.get("reason")
    assert doc2["diagnostics"]["collapse_guard_collisions"] > 0
    with pytest.raises(SceneError, match="e_n"):
        Simulation.from_checkpoint(ck, sc.replace(e_n=0.6))


# --------------------------------------------------------------- refused scenes, memory --
@pytest.mark.parametrize("e_t", [-1.0, 1.0])
def test_sheared_elastic_has_no_steady_state_and_is_refused(e_t):
    sim = Simulation(_scene(e_n=1.0, e_t=e_t))
    with pytest.raises(SceneError, match=r"e_n=1.0 is invalid with shear_rate=1.0.*no steady"):
        sim.run(progress=False)


def test_sheared_elastic_rough_with_tangential_loss_runs():
    # e_n = 1 with -1 < e_t < 1 dissipates through the tangential impulse: a steady state
    doc = Simulation(_scene(e_n=1.0, e_t=0.5)).run(progress=False)
    # (a run this short may honestly get a warning from its checks: it is run, not refused)
    assert doc["status"] != "failed" and doc["observables"]["dissipation"] > 0


def test_memory_estimate_counts_the_state_arrays():
    from hybridshear.edmd.simulation import STATE, STATE_BYTES_PER_PARTICLE, memory_estimate
    sc = _scene(n_particles=500)
    sim = Simulation(sc)
    from hybridshear.edmd.layout import ROW_NAMES
    # the warm and centre fields are views of arrays of rows: those count, padding and all
    per_particle = sum(sim.s[k].nbytes for k in STATE
                       if sim.s[k].shape[:1] == (500,) and k not in ROW_NAMES)
    per_particle += sim.s["warm"].nbytes + sim.s["centre"].nbytes
    assert sim.s["warm"].shape == (500, 64) and sim.s["centre"].shape == (500, 16)
    assert all(sim.s[k].base is not None for k in ROW_NAMES)
    assert per_particle == STATE_BYTES_PER_PARTICLE * 500
    cells = sim.s["head"].nbytes
    assert memory_estimate(sc) >= per_particle + cells
    assert memory_estimate(sc) < 3 * (per_particle + cells)


def test_memory_refused_before_allocating(monkeypatch):
    import hybridshear.edmd.simulation as S
    monkeypatch.setattr(S, "available_memory", lambda: 10 * 2**20)  # 10 MiB free
    with pytest.raises(S.MemoryRefused, match=r"n_particles=32000 .*needs about .*MiB.*10 MiB"):
        Simulation(_scene(n_particles=32000))
    Simulation(_scene(n_particles=500))  # ~0.4 MB fits


def test_checkpoint_remembers_outputs_and_plan(tmp_path):
    from hybridshear.io.checkpoint import load_checkpoint
    sim = Simulation(_scene())
    sim.outputs["json"] = str(tmp_path / "r.json")
    sim.run(checkpoint=tmp_path / "c.ck", checkpoint_every=5, h5md=tmp_path / "t.h5",
            frame_every=0.5, progress=False, stop_after=1500)
    header, _ = load_checkpoint(tmp_path / "c.ck", "edmd")
    assert header["outputs"] == {"json": str(tmp_path / "r.json"),
                                 "h5md": str((tmp_path / "t.h5").resolve()),
                                 "frame_every": 0.5, "checkpoint_every": 5.0}
    assert header["plan"] == {"equilibrate": sim.plan.equilibrate, "blocks": sim.plan.blocks}
    res = Simulation.from_checkpoint(tmp_path / "c.ck")
    assert res.saved_outputs == header["outputs"] and res.collisions == 1500
