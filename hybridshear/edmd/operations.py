"""The EDMD run loop's operations: updaters, writers and stop conditions fired on triggers.

The model is HOOMD-blue's ``Simulation.operations`` and ``Trigger``: an :class:`Operation` is
attached to a :class:`~hybridshear.edmd.simulation.Simulation` and acts when its :class:`Trigger`
says so; :meth:`Simulation.execute` advances the event loop from one firing to the next.  Triggers
count in collisions (per particle, as the run lengths) or in strain (time units at γ̇ = 0), so
an output or a drive changes by attaching an operation, never by subclassing the simulation.

After every kernel call the due operations act in this order: updaters (they change the state:
the production bookkeeping, the anti-drag drive, the HCS velocity rescaling), writers (H5MD
frames, checkpoints, the progress bar, the low-k mode samples of :class:`ModeSamples`), stop
conditions.  Splitting the event loop at any event
leaves the trajectory unchanged (the kernel resumes where it stopped), so attaching a writer never
changes the physics.

Signals: :func:`interrupt_signals` turns SIGINT and SIGTERM into :class:`Interrupted`, raised
between two kernel calls (the kernel returns to Python several times a second), never in the
middle of a frame or a checkpoint.
"""
from __future__ import annotations

import contextlib
import math
import signal
import sys
from pathlib import Path
from typing import Callable, Iterator

from hybridshear.edmd import modes
from hybridshear.edmd.triggers import At, EveryCall, Periodic, Trigger
from hybridshear.scene import SceneError

# ``"Simulation"`` in the annotations is hybridshear.edmd.simulation.Simulation, which imports
# this module (never the other way round)


# ---------------------------------------------------------------------------- operations --
class Operation:
    """Something that acts on a simulation when its trigger fires.

    Subclasses override :meth:`act`; :meth:`attach` and :meth:`finish` are called once at the
    start and the end of :meth:`Simulation.execute` (``finish`` also after a failure or an
    interruption, e.g. to close a file).
    """

    kind = "writer"

    def __init__(self, trigger: Trigger) -> None:
        self.trigger = trigger

    def attach(self, sim: "Simulation") -> None:
        self.trigger.attach(sim)

    def act(self, sim: "Simulation") -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def finish(self, sim: "Simulation", completed: bool) -> None:
        """End of the run; ``completed`` is False after an exception (interruption)."""


class Updater(Operation):
    """An operation that changes the state (acts before the writers)."""

    kind = "updater"


class Writer(Operation):
    """An operation that only reads the state."""

    kind = "writer"


class Stop(Operation):
    """Stop the run when the trigger fires and ``condition(sim)`` (if given) is true.

    ``reason`` is kept as ``sim.stop_reason``; ``fail=True`` also marks the run failed with it.
    """

    kind = "stop"

    def __init__(self, trigger: Trigger, condition: Callable[["Simulation"], bool] | None = None,
                 reason: str = "stop condition", fail: bool = False) -> None:
        super().__init__(trigger)
        self.condition = condition
        self.reason = reason
        self.fail = fail

    def act(self, sim: "Simulation") -> None:
        if self.condition is None or self.condition(sim):
            if self.fail:
                sim.fail(self.reason)
            sim.request_stop(self)


class StopAfter(Stop):
    """Stop (as an interruption would) once ``collisions`` pair collisions are done."""

    def __init__(self, collisions: int) -> None:
        super().__init__(At(collisions), reason=f"stop_after={int(collisions)} collisions")
        self.collisions = int(collisions)

    def attach(self, sim: "Simulation") -> None:
        super().attach(sim)
        if sim.collisions >= self.collisions:
            sim.request_stop(self)


class FrameCap(Stop):
    """Stop once ``frames`` H5MD frames have been written (``sim.frames_written``)."""

    def __init__(self, frames: int) -> None:
        super().__init__(EveryCall(), condition=lambda s: s.frames_written >= self.frames,
                         reason=f"frame cap of {int(frames)} frames reached")
        self.frames = int(frames)


class _PlanTrigger(Trigger):
    """The collision targets of the run plan (equilibration end, block ends)."""

    def next_collision(self, sim: "Simulation") -> int:
        plan = sim.plan
        if not sim.measuring:
            return plan.equilibrate
        nb = len(sim.blocks)
        return plan.blocks[nb] if nb < len(plan.blocks) else sim.collisions


class Production(Updater):
    """The scene's run plan: measurement starts at ``equilibrate``, blocks close at their
    collision targets, and the run stops when the last block is closed."""

    def __init__(self) -> None:
        super().__init__(_PlanTrigger())

    def attach(self, sim: "Simulation") -> None:
        self.act(sim)

    def act(self, sim: "Simulation") -> None:
        plan = sim.plan
        if not sim.measuring and sim.collisions >= plan.equilibrate:
            sim.start_measuring()
        nb = len(sim.blocks)
        if sim.measuring and nb < len(plan.blocks) and sim.collisions > plan.blocks[nb]:
            # never run on past a block's end (a plan changed behind the run's back)
            sim.fail(f"block {nb + 1} should have ended at {plan.blocks[nb]} collisions, the "
                     f"run is at {sim.collisions}: the run plan does not fit this state")
            sim.request_stop(self)
            return
        if sim.measuring and nb < len(plan.blocks) and sim.collisions == plan.blocks[nb]:
            sim.close_block()
        if len(sim.blocks) >= len(plan.blocks):
            sim.request_stop(self)


#: H5MD frames per collision per particle beyond which --frame-every is refused as far too small
#: (a frame interval of 1e-9 strain wrote frames for ever, a collision per particle spanning
#: ~1e8 of them)
MAX_FRAMES_PER_COLLISION = 100.0


class H5MDFrames(Writer):
    """H5MD frames every ``strain`` strain units (time units at γ̇ = 0).

    A fresh trajectory gets the start frame at t = 0; a resumed one (``sim.frames_written`` > 0)
    is truncated to the frames the checkpoint knows and continues with the next one.
    """

    def __init__(self, path: str | Path, strain: float) -> None:
        if not strain or not math.isfinite(strain) or strain <= 0:
            raise SceneError("frame_every is invalid: allowed a positive strain interval "
                             "with --h5md")
        super().__init__(Periodic(strain=strain))
        self.path = Path(path)
        self.strain = float(strain)
        self.writer = None
        self.created = False   # this run made the file (a fresh trajectory)
        self.start_frames = 0  # frames the file had when this run took it over
        self.refused = False   # this run was refused after the file was opened

    def attach(self, sim: "Simulation") -> None:
        from hybridshear.io.h5md import H5MDWriter
        self.trigger.index = sim.frames_written
        self.trigger.attach(sim)
        due = self.trigger.next_time(sim)
        if sim.frames_written > 0 and due < sim.time * (1 - 1e-12) - 1e-12:
            raise SceneError(f"frame_every={self.strain:g} does not continue the trajectory "
                             f"{self.path}: frame {sim.frames_written} would be at t = {due:.6g} "
                             f"but the run is at t = {sim.time:.6g}; allowed the frame interval "
                             "the trajectory was written with")
        resuming = sim.frames_written > 0
        if not resuming and sim.time > 0:
            raise SceneError(f"h5md={self.path} is invalid here: a trajectory starts with its run "
                             f"(t = 0), this run is at t = {sim.time:.6g} with no frames "
                             "written; allowed H5MD frames only from the start of a run")
        self.created = not resuming
        self.start_frames = sim.frames_written
        try:
            self.writer = H5MDWriter(self.path, sim.scene.n_particles, box=tuple(sim.box),
                                     shear_rate=sim.scene.shear_rate,
                                     scene=sim.scene.to_dict(), diameter=1.0,
                                     mode="a" if resuming else "w",
                                     frames=sim.frames_written if resuming else None)
            if resuming:
                self.writer.truncate(sim.frames_written)
        except (ValueError, OSError) as exc:
            raise SceneError(str(exc)) from None
        sim.outputs["h5md"] = str(self.path.expanduser().resolve())
        sim.outputs["frame_every"] = self.strain

    def act(self, sim: "Simulation") -> None:
        snap = sim.snapshot()
        self.writer.append(step=sim.collisions, time=snap["time"], positions=snap["position"],
                           velocities=snap["velocity"], omega=snap["omega"],
                           images=snap["image"], le_offset=snap["le_offset"],
                           nonaffine=snap["nonaffine"])
        sim.frames_written += 1
        cpp = 2.0 * sim.collisions / sim.scene.n_particles
        if sim.frames_written > MAX_FRAMES_PER_COLLISION * (1.0 + cpp):
            self.refused = True
            raise SceneError(f"frame_every={self.strain:g} is invalid: {sim.frames_written} "
                             f"frames in {cpp:.3g} collisions per particle; allowed an interval "
                             f"giving at most {MAX_FRAMES_PER_COLLISION:g} frames per collision "
                             "per particle")

    def finish(self, sim: "Simulation", completed: bool) -> None:
        """Close the file.  A refused run leaves the trajectory as it found it: a file it made
        is removed, one it continued is cut back to its first frames; so is a fresh file with
        no frame (another output refused before the start frame).  An interrupted run keeps its
        frames (its checkpoint continues them)."""
        if self.writer is None:
            return
        undo = self.refused or (not completed and self.created and sim.frames_written == 0)
        try:
            if undo and not self.created:
                self.writer.truncate(self.start_frames)
        finally:
            self.writer.close()
            self.writer = None
        if undo and self.created:
            with contextlib.suppress(OSError):
                self.path.unlink()
        if undo:
            sim.frames_written = self.start_frames
            if self.created:
                sim.outputs.pop("h5md", None)
                sim.outputs.pop("frame_every", None)


class Checkpoint(Writer):
    """Checkpoints every ``collisions`` collisions per particle (atomic), only after a stretch
    free of inelastic collapse (so the last checkpoint is the last good state), and at the end
    of a run that did not fail."""

    def __init__(self, path: str | Path, collisions: float) -> None:
        super().__init__(Periodic(collisions=collisions))
        self.path = Path(path)
        self.collisions = float(collisions)

    def attach(self, sim: "Simulation") -> None:
        super().attach(sim)
        sim.outputs["checkpoint_every"] = self.collisions

    def act(self, sim: "Simulation") -> None:
        if sim.healthy:
            sim.update_cost()
            sim.save(self.path)

    def finish(self, sim: "Simulation", completed: bool) -> None:
        if completed and sim.status == "ok":
            sim.update_cost()
            sim.save(self.path)


class Progress(Writer):
    """A tqdm bar on stderr (``enabled`` None: only on a terminal, after 2 s).

    ``value(sim)`` and ``total`` give the progress (default: collisions of the run plan).
    """

    def __init__(self, enabled: bool | None = None, *, total: float | None = None,
                 value: Callable[["Simulation"], float] | None = None, desc: str = "edmd",
                 unit: str = "coll") -> None:
        super().__init__(EveryCall())
        self.enabled, self.total, self.value = enabled, total, value
        self.desc, self.unit = desc, unit
        self.bar = None

    def attach(self, sim: "Simulation") -> None:
        from tqdm import tqdm
        total = self.total if self.total is not None else sim.plan.total
        start = self.value(sim) if self.value else sim.collisions
        self.bar = tqdm(total=total, initial=start, unit=self.unit, unit_scale=True,
                        file=sys.stderr, delay=2.0, desc=self.desc, leave=False,
                        disable={True: False, False: True}.get(self.enabled))

    def act(self, sim: "Simulation") -> None:
        v = self.value(sim) if self.value else sim.collisions
        if v > self.bar.n:
            self.bar.update(v - self.bar.n)

    def finish(self, sim: "Simulation", completed: bool) -> None:
        if self.bar is not None:
            self.bar.close()


#: low-k mode samples per production block (:class:`ModeSamples`): 80 for the default 20
#: blocks, 40 in the late half the homogeneity check judges
SAMPLES_PER_BLOCK = 4


class ModeSamples(Writer):
    """The low-k Fourier amplitudes of the box (:func:`hybridshear.edmd.modes.amplitudes`)
    ``per_block`` times per production block, evenly in collisions from the end of the
    equilibration (the last of each block at the block's end), appended to
    ``sim.mode_series`` (one list per amplitude, plus ``collisions_per_particle`` and
    ``strain``).  Reads the state only (a snapshot), so the trajectory is unchanged."""

    def __init__(self, per_block: int = SAMPLES_PER_BLOCK) -> None:
        super().__init__(EveryCall())
        self.per_block = int(per_block)

    def attach(self, sim: "Simulation") -> None:
        sc = sim.scene
        period = sc.produce / (sc.n_blocks * self.per_block)
        self.trigger = Periodic(collisions=period, start=sim.plan.equilibrate)
        self.trigger.attach(sim)
        sim.mode_series.setdefault("samples_per_block", self.per_block)

    def act(self, sim: "Simulation") -> None:
        if sim.collisions <= sim.plan.equilibrate:
            return
        snap = sim.snapshot()
        a = modes.amplitudes(snap["position"], snap["velocity"], float(sim.box[1]),
                             sim.scene.shear_rate, snap["le_offset"])
        ser = sim.mode_series
        n = sim.scene.n_particles
        ser.setdefault("collisions_per_particle", []).append(_digits(2.0 * sim.collisions / n, 7))
        ser.setdefault("strain", []).append(_digits(sim.time * (sim.scene.shear_rate or 1.0), 7))
        for k, v in a.items():   # exponential noise per sample: 4 digits say all there is
            ser.setdefault(k, []).append(_digits(v, MODE_DIGITS))


#: significant digits the mode samples keep (the result document stays small)
MODE_DIGITS = 4


def _digits(x: float, digits: int) -> float:
    return float(f"{x:.{digits}g}")


class Operations:
    """The operations attached to a simulation, by kind (as HOOMD's ``sim.operations``)."""

    def __init__(self) -> None:
        self.updaters: list[Operation] = []
        self.writers: list[Operation] = []
        self.stops: list[Operation] = []

    def add(self, op: Operation) -> Operation:
        """Attach ``op`` to the list of its kind; returns it."""
        {"updater": self.updaters, "writer": self.writers, "stop": self.stops}[op.kind].append(op)
        return op

    append = add

    def remove(self, op: Operation) -> None:
        for lst in (self.updaters, self.writers, self.stops):
            if op in lst:
                lst.remove(op)

    def clear(self) -> None:
        self.updaters.clear()
        self.writers.clear()
        self.stops.clear()

    def __iter__(self) -> Iterator[Operation]:
        yield from self.updaters
        yield from self.writers
        yield from self.stops

    def __len__(self) -> int:
        return len(self.updaters) + len(self.writers) + len(self.stops)


def ordered(ops: list[Operation]) -> list[Operation]:
    """Operations in firing order: updaters, writers, stops (stable within a kind)."""
    rank = {"updater": 0, "writer": 1, "stop": 2}
    return sorted(ops, key=lambda op: rank[op.kind])


# ------------------------------------------------------------------------------- signals --
class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived (``signum``); raised between two kernel calls."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


class _Pending:
    signum: int | None = None
    depth = 0


PENDING = _Pending()


def check_interrupt() -> None:
    """Raise :class:`Interrupted` if a signal arrived (the run loop calls this between kernel
    calls, where the state is consistent and no file is half written)."""
    if PENDING.signum is not None:
        signum, PENDING.signum = PENDING.signum, None
        raise Interrupted(signum)


_DISPATCHER = str(Path("numba", "core", "dispatcher.py"))


def _compiling(frame) -> bool:
    """Whether the main thread is inside Numba's compiler or cache loader (a kernel's first call
    in this process).  The kernel has not started, so no state has changed and an interrupt may
    act at once: on a cold cache the first call of the event loop compiles for minutes."""
    while frame is not None:
        code = frame.f_code
        if code.co_name in ("_compile_for_args", "compile") and code.co_filename.endswith(_DISPATCHER):
            return True
        frame = frame.f_back
    return False


@contextlib.contextmanager
def interrupt_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted`: at once outside a run loop or while a kernel
    compiles, else at the next safe point of the run loop (within about a second: the kernel
    returns that often)."""
    def handler(signum, frame):
        if PENDING.depth > 0 and not _compiling(frame):
            PENDING.signum = signum
        else:
            raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        PENDING.signum = None


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Inside a run loop: signals handled by :func:`interrupt_signals` wait for
    :func:`check_interrupt`."""
    PENDING.depth += 1
    try:
        yield
    finally:
        PENDING.depth -= 1


__all__ = ["Trigger", "Periodic", "At", "EveryCall", "Operation", "Updater", "Writer", "Stop",
           "StopAfter", "FrameCap", "Production", "ModeSamples", "H5MDFrames", "Checkpoint", "Progress",
           "Operations", "Interrupted", "interrupt_signals", "check_interrupt", "ordered"]
