"""The EDMD run loop of operations: triggers, writers, updaters and stop conditions attached to a
simulation; attaching them never changes the trajectory; the drive uses only public API."""
import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

import hybridshear.edmd.simulation as S
from hybridshear.edmd import Simulation
from hybridshear.edmd import operations as ops
from hybridshear.scene import Scene, SceneError

SMALL = dict(phi=0.45, e_n=0.9, n_particles=108, equilibrate=10, produce=40, n_blocks=4, seed=2)


class Recorder(ops.Writer):
    """Records (collisions, time) at each firing."""

    def __init__(self, trigger):
        super().__init__(trigger)
        self.seen = []

    def act(self, sim):
        self.seen.append((sim.collisions, sim.time))


def _same(a, b):
    assert a["observables"] == b["observables"] and a["errors"] == b["errors"]
    assert a["diagnostics"]["time"] == b["diagnostics"]["time"]


def test_periodic_collisions_fires_on_exact_multiples():
    sim = Simulation(Scene(**SMALL))
    rec = sim.operations.add(Recorder(ops.Periodic(collisions=3)))  # 3 × 108 / 2 = 162 pairs
    ref = Simulation(Scene(**SMALL)).run(progress=False)
    doc = sim.run(progress=False)
    _same(doc, ref)  # a writer does not change the physics
    counts = [c for c, _ in rec.seen]
    assert counts == list(range(162, sim.plan.total + 1, 162))


def test_periodic_strain_fires_at_exact_times_from_zero():
    sim = Simulation(Scene(**SMALL))
    rec = Recorder(ops.Periodic(strain=0.25))
    ref = Simulation(Scene(**SMALL)).run(progress=False)
    doc = sim.run(progress=False, operations=[rec])
    _same(doc, ref)
    times = np.array([t for _, t in rec.seen])
    k = np.arange(times.size)
    np.testing.assert_allclose(times, 0.25 * k, rtol=0, atol=1e-12)
    assert times[-1] <= sim.time < times[-1] + 0.25 and times.size > 3


def test_periodic_start_and_bad_periods():
    sim = Simulation(Scene(**SMALL))
    t = ops.Periodic(collisions=1, start=10)
    t.attach(sim)
    assert t.next_collision(sim) == 10 + 54
    for bad in (dict(), dict(collisions=1, strain=1), dict(collisions=0), dict(strain=-1.0),
                dict(strain=float("nan"))):
        with pytest.raises(SceneError):
            ops.Periodic(**bad)


def test_stop_condition_and_stop_after():
    a = Simulation(Scene(**SMALL))
    stop = ops.Stop(ops.Periodic(collisions=1), condition=lambda s: s.collisions >= 1000,
                    reason="enough")
    doc = a.run(progress=False, operations=[stop])
    assert a.collisions == 1026 and a.stop_reason == "enough"  # first multiple of 54 ≥ 1000
    assert doc["status"] == "failed" and "before the production run finished" in doc["reason"]
    b = Simulation(Scene(**SMALL))
    b.run(progress=False, stop_after=1026)
    assert b.collisions == 1026 and np.array_equal(a.s["pos"], b.s["pos"])


def test_frame_cap_stops_after_that_many_frames(tmp_path):
    sim = Simulation(Scene(**SMALL))
    cap = ops.FrameCap(4)
    sim.run(h5md=tmp_path / "t.h5", frame_every=0.2, progress=False, operations=[cap])
    assert sim.frames_written == 4 and sim.stop_reason == cap.reason
    from hybridshear.io import open_trajectory
    u, _ = open_trajectory(tmp_path / "t.h5")
    assert len(u.trajectory) == 4


def test_updater_that_changes_state_fires_before_writers():
    order = []

    class Up(ops.Updater):
        def act(self, sim):
            order.append("updater")

    class Wr(ops.Writer):
        def act(self, sim):
            order.append("writer")

    sim = Simulation(Scene(**SMALL))
    sim.run(progress=False, stop_after=200,
            operations=[Wr(ops.Periodic(collisions=1)), Up(ops.Periodic(collisions=1))])
    assert order[:4] == ["updater", "writer", "updater", "writer"]


def test_kernel_calls_split_anywhere_leave_the_trajectory_unchanged(monkeypatch, tmp_path):
    """The kernel's event bound splits the loop at arbitrary events (here every 97 events):
    observables and frames are bit-identical to unsplit calls."""
    ref = Simulation(Scene(**SMALL, e_t=0.5)).run(h5md=tmp_path / "a.h5", frame_every=0.3,
                                                   progress=False)
    monkeypatch.setattr(S, "EVENT_STEP", (97, 97, 97))
    sim = Simulation(Scene(**SMALL, e_t=0.5))
    doc = sim.run(h5md=tmp_path / "b.h5", frame_every=0.3, progress=False)
    _same(doc, ref)
    assert sim.events > 30 * 97  # many calls
    import h5py
    with h5py.File(tmp_path / "a.h5") as fa, h5py.File(tmp_path / "b.h5") as fb:
        from hybridshear.io.h5md import particles_group
        np.testing.assert_array_equal(particles_group(fa)["position/value"][:],
                                      particles_group(fb)["position/value"][:])


def test_kernel_returns_at_the_event_bound():
    sim = Simulation(Scene(**SMALL))
    why = sim._call(10**9)
    assert why == "events" and sim.events == S.EVENT_STEP[0]


def test_drive_and_cooling_use_only_public_simulation_api():
    """No call of a private Simulation method, no ``sim.s`` and no import of
    hybridshear.edmd.simulation from the protocols (which the simulation imports)."""
    import hybridshear.edmd.cooling as C
    import hybridshear.edmd.drive as D
    for mod in (D, C, ops):
        tree = ast.parse(Path(inspect.getfile(mod)).read_text())
        for node in ast.walk(tree):
            base = node.value if isinstance(node, ast.Attribute) else None
            is_sim = (isinstance(base, ast.Name) and base.id == "sim") or \
                (isinstance(base, ast.Attribute) and base.attr == "sim")
            if is_sim:
                assert not node.attr.startswith("_"), f"{mod.__name__}: sim.{node.attr}"
                assert node.attr != "s", f"{mod.__name__}: sim.s"
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [getattr(node, "module", None) or ""] + [a.name for a in node.names]
                assert not any("edmd.simulation" in n for n in names), mod.__name__


def test_no_subclass_needed_for_a_new_output(tmp_path):
    """A writer of the kinetic energy every strain unit, attached from outside."""
    sim = Simulation(Scene(**SMALL))

    class Energy(ops.Writer):
        rows = []

        def act(self, s):
            self.rows.append(s.kinetic_energy())

    w = sim.operations.add(Energy(ops.Periodic(strain=1.0)))
    sim.run(progress=False)
    assert len(w.rows) == int(sim.time) + 1 and all(e > 0 for e in w.rows)


def test_a_plan_behind_the_state_fails_instead_of_running_for_ever():
    sim = Simulation(Scene(**SMALL))
    sim.run(progress=False, stop_after=sim.plan.blocks[1] + 10)
    sim.plan = S.RunPlan.of(Scene(**{**SMALL, "produce": 10}))  # block 3 ends in the past
    doc = sim.run(progress=False)
    assert doc["status"] == "failed" and "does not fit" in doc["reason"]


def _kernel_that_signals_while_it_compiles(signum: int):
    """A fresh (uncached) Numba kernel whose type inference sends ``signum`` to this process, so
    the signal arrives while the kernel compiles, as on a cold cache where the event loop's first
    call compiles for minutes."""
    import os

    from numba import njit
    from numba.extending import overload

    def poke():
        pass

    @overload(poke)
    def _typing():
        os.kill(os.getpid(), signum)
        return lambda: None

    @njit
    def kernel():
        poke()
        return 1
    return kernel


@pytest.mark.parametrize("signum", [2, 15])
def test_a_signal_while_a_kernel_compiles_acts_at_once(signum):
    kernel = _kernel_that_signals_while_it_compiles(signum)
    with ops.interrupt_signals(), ops.deferred_signals():
        with pytest.raises(ops.Interrupted) as got:
            kernel()
        ops.check_interrupt()  # nothing left pending
    assert got.value.signum == signum


def test_a_signal_between_kernel_calls_waits_for_the_safe_point():
    import os
    import signal as _signal
    with ops.interrupt_signals(), ops.deferred_signals():
        os.kill(os.getpid(), _signal.SIGINT)
        sum(range(1000))  # Python runs on: the handler only records the signal
        with pytest.raises(ops.Interrupted):
            ops.check_interrupt()


def test_mode_samples_read_the_state_only_and_survive_a_checkpoint(tmp_path):
    """The run with its mode samples is the run without them (the production plan alone), and a
    run stopped at a checkpoint and resumed has the same samples as the uninterrupted one."""
    sim = Simulation(Scene(**SMALL))
    sim.execute([ops.Production()])
    bare = sim.result()
    full = Simulation(Scene(**SMALL)).run(progress=False)
    _same(full, bare)
    ser = full["diagnostics"]["modes"]
    assert "modes" not in bare["diagnostics"]
    assert len(ser["T"]) == SMALL["n_blocks"] * ops.SAMPLES_PER_BLOCK
    assert ser["collisions_per_particle"][-1] == pytest.approx(SMALL["equilibrate"]
                                                               + SMALL["produce"], rel=1e-6)
    ck = tmp_path / "run.ck"
    s1 = Simulation(Scene(**SMALL))
    s1.run(checkpoint=ck, checkpoint_every=7, progress=False, stop_after=s1.plan.blocks[1] + 77)
    resumed = Simulation.from_checkpoint(ck).run(checkpoint=ck, progress=False)
    assert resumed["diagnostics"]["modes"] == ser
