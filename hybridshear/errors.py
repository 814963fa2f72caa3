"""Every exception hybridshear raises on purpose, in one module that imports nothing of the package.

The command line (:mod:`hybridshear.cli`) turns :class:`SceneError` and :class:`InputError` (and
their subclasses) into one line on stderr and exit code 2; the others are run failures.

====================  ===========================  ================================================
class                 base                         raised when
====================  ===========================  ================================================
SceneError            ValueError                   a scene value is out of range (names it)
InputError            Exception                    bad user input outside a scene (file, flags)
CheckpointError       SceneError                   a checkpoint is missing, corrupt or foreign
OverlapError          SceneError                   an initial configuration has overlapping spheres
TrajectoryError       InputError, ValueError       a trajectory file cannot be read
LammpsRunError        RuntimeError                 a LAMMPS run failed (lost atoms, NaN, …)
LammpsUnavailable     ImportError                  the LAMMPS wheel is missing or will not load
Terminated            KeyboardInterrupt            SIGTERM arrived inside :func:`sigterm_raises`
====================  ===========================  ================================================

The old import places (``hybridshear.scene.SceneError``, ``hybridshear.cli.InputError``,
``hybridshear.io.checkpoint.CheckpointError`` …) re-export these classes.
"""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Iterator

__all__ = ["SceneError", "InputError", "CheckpointError", "OverlapError", "TrajectoryError",
           "LammpsRunError", "LammpsUnavailable"]


class SceneError(ValueError):
    """An invalid scene value; the message names the parameter and its allowed range."""


class InputError(Exception):
    """Bad user input detected outside the Scene (a file, a flag combination)."""


class CheckpointError(SceneError):
    """A checkpoint that cannot be used (missing, corrupt, foreign or incompatible)."""


class OverlapError(SceneError):
    """The initial configuration has overlapping spheres."""


class TrajectoryError(InputError, ValueError):
    """A trajectory file that cannot be read; the message names the file."""


class LammpsRunError(RuntimeError):
    """A LAMMPS run that failed (lost atoms, NaN, time step too large, …)."""


class LammpsUnavailable(ImportError):
    """The LAMMPS wheel (``pip install "hybridshear[lammps]"``) is missing or cannot be loaded."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an interrupt so that it ends a command as Ctrl-C does (children and
    temporary files cleaned up, one line, exit 128 + ``signum``)."""

    def __init__(self, signum: int) -> None:
        super().__init__("SIGTERM")
        self.signum = int(signum)


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """While the block runs, SIGTERM raises :class:`Terminated` in the main thread (by default it
    would end Python at once, leaving children and temporary folders behind). A handler someone
    else installed, an ignored SIGTERM and a call from another thread are left alone; the default
    handler is back afterwards."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL):
        yield
        return

    def handler(signum, frame):
        raise Terminated(signum)
    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


#: seconds after an interrupt was swallowed (raised inside a callback from C, where Python can
#: only report it) before it is delivered again to the main thread
REDELIVER_S = 0.05


@contextlib.contextmanager
def interrupts_not_lost() -> Iterator[None]:
    """While the block runs, an interrupt that Python could only report as "ignored" is
    delivered again, so that Ctrl-C and SIGTERM always end a command.

    A signal's handler runs in the main thread at the next bytecode, wherever that is.  When
    that is a Python callback called from C (llvmlite's object-cache hooks run so while Numba
    loads a cached kernel), the KeyboardInterrupt cannot propagate: ctypes reports it through
    :data:`sys.unraisablehook` and drops it, and the run went on (to the fuzz campaign's 60 s
    kill).  Here such an interrupt is not printed; the same signal is raised again in the main
    thread :data:`REDELIVER_S` later (:func:`_thread.interrupt_main`), once the callback is over.
    """
    import _thread
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = sys.unraisablehook
    timers: list[threading.Timer] = []

    def hook(unraisable) -> None:
        exc = unraisable.exc_value
        if isinstance(exc, KeyboardInterrupt):
            signum = int(getattr(exc, "signum", 0) or signal.SIGINT)
            SWALLOWED.append(signum)
            t = threading.Timer(REDELIVER_S, _thread.interrupt_main, (signum,))
            t.daemon = True
            timers.append(t)
            _TIMERS.append(t)
            t.start()
            return
        old(unraisable)
    sys.unraisablehook = hook
    SWALLOWED.clear()
    _TIMERS.clear()
    try:
        yield
    finally:
        for t in timers:
            t.cancel()
        if sys.unraisablehook is hook:
            sys.unraisablehook = old


#: signal numbers of the interrupts swallowed (raised inside a callback from C) in the current
#: :func:`interrupts_not_lost` block.  The code around such a callback may fail afterwards in its
#: own way (Numba's cache hook: ``RuntimeError: no compiled object yet``, before the interrupt
#: comes again): the command line then reports the interrupt, not that error
SWALLOWED: list[int] = []
_TIMERS: list[threading.Timer] = []


def take_swallowed() -> int | None:
    """The signal number of the first interrupt swallowed in the current
    :func:`interrupts_not_lost` block (None: none), its pending redelivery cancelled: the caller
    reports it."""
    for t in _TIMERS:
        t.cancel()
    _TIMERS.clear()
    signum = SWALLOWED[0] if SWALLOWED else None
    SWALLOWED.clear()
    return signum


def clear_unhandled_interrupt_flag() -> None:
    """Forget that a KeyboardInterrupt once left a nested ``PyRun_*`` call (C code running Python
    source during an import): CPython 3.11 then ends the process by SIGINT at exit whatever
    :func:`sys.exit` asked, although the interrupt was handled and reported.  Called by the
    command line when it returns 130/143; a no-op where the flag is not an exported symbol."""
    with contextlib.suppress(Exception):
        import ctypes
        ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt").value = 0
