"""``hybridshear …``: the command line.

Each subcommand lives beside the code it drives, in a module with a ``register(subparsers)``
function that adds its parser and sets ``func`` (called with the parsed namespace, returning an
exit code).  This file only collects them and turns input errors into one line and exit code 2.
"""
from __future__ import annotations

import argparse
import difflib
import importlib
import os
import signal
import sys

from hybridshear.errors import (InputError, LammpsUnavailable, SceneError,  # noqa: F401
                                Terminated, clear_unhandled_interrupt_flag, interrupts_not_lost,
                                sigterm_raises, take_swallowed)

#: modules that register subcommands; a module not yet present is skipped
COMMAND_MODULES = (
    "hybridshear.edmd.command",
    "hybridshear.dsmc.command",
    "hybridshear.theory.command",
    "hybridshear.lammps.command",
    "hybridshear.analysis.command",
    "hybridshear.sweep.command",
    "hybridshear.planner.command",
    "hybridshear.planner.run_command",
    "hybridshear.io.observables",
    "hybridshear.bench",
)


#: exit status after the reader of stdout went away (``hybridshear … | head``): 128 + SIGPIPE, what
#: a process killed by SIGPIPE reports in the shell, so that ``set -o pipefail`` scripts still see
#: that the output was cut short, as they do for ``cat`` or ``grep``
EXIT_BROKEN_PIPE = 141


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors in one line (and exits 2, as argparse does), never expands an
    abbreviated flag (``--ph`` is not ``--phi``) and suggests the nearest flag for an unknown one."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # noqa: D102
        self.exit(2, f"{self.prog}: error: {message}\n")

    def suggest(self, flag: str) -> str | None:
        """The option of this parser nearest to ``flag`` (difflib), if any is close."""
        name = flag.split("=", 1)[0]
        options = [o for a in self._actions for o in a.option_strings if o.startswith("--")]
        near = difflib.get_close_matches(name, options, n=1, cutoff=0.6)
        if not near:  # a prefix (what abbreviation used to accept) is a good hint too
            near = [o for o in options if o.startswith(name)][:1] if len(name) > 2 else []
        return near[0] if near else None

    def parse_known_args(self, args=None, namespace=None):  # noqa: D102
        ns, extras = super().parse_known_args(args, namespace)
        if extras:
            # a subcommand's parser runs (and fails) first: each reports its own unknown flags
            hints = [(e.split("=", 1)[0], s) for e in extras
                     if e.startswith("--") and (s := self.suggest(e))]
            msg = f"unrecognized arguments: {' '.join(extras)}"
            if len(hints) == 1:
                msg += f" (did you mean {hints[0][1]}?)"
            elif hints:
                msg += " (" + "; ".join(f"{a}: did you mean {b}?" for a, b in hints) + ")"
            self.error(msg)
        return ns, extras


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hybridshear",
                     description="Sheared granular flows of inelastic hard spheres.")
    from hybridshear import __version__
    parser.add_argument("--version", action="version", version=f"hybridshear {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        mod.register(sub)
    return parser


def _stdout_reader_gone() -> bool:
    """True if stdout is a pipe whose reading end is closed (the BrokenPipeError is ours)."""
    import select
    try:
        fd = sys.__stdout__.fileno()
        p = select.poll()
        p.register(fd, select.POLLOUT)
        return any(ev & select.POLLERR for _, ev in p.poll(0))
    except (OSError, ValueError, AttributeError):
        return False


def _quiet_broken_pipe() -> int:
    """Leave quietly after the reader of stdout went away: no message, no flush error at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.__stdout__.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
    return EXIT_BROKEN_PIPE


def _json_to_stdout(ns: argparse.Namespace) -> bool:
    return any(getattr(ns, k, None) == "-" for k in ("json", "json_path"))


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code (0 ok or warning, 1 run failure, 2 refused, 130/143
    interrupted by SIGINT/SIGTERM at any moment, 141 stdout closed)."""
    try:
        with sigterm_raises(), interrupts_not_lost():
            rc = _main(argv)
    except KeyboardInterrupt as exc:  # arrived as the command ended (after its own handling)
        rc = _interrupted(exc, None)
    if rc in (130, 143):
        clear_unhandled_interrupt_flag()
    return rc


def _interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The interrupt an error was raised from, if any: Ctrl-C while a compiled extension module
    initialises comes out as ``ImportError: initialization failed`` (seed 2027, case 1644:
    scipy's HiGHS module, a traceback), its cause the KeyboardInterrupt."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _interrupted(exc: KeyboardInterrupt, command: str | None) -> int:
    signum = getattr(exc, "signum", None)  # SIGTERM turned into an interrupt
    how = f" (signal {signum})" if signum else ""
    print(f"hybridshear{' ' + command if command else ''}: interrupted{how}", file=sys.stderr)
    return 128 + (signum or 2)


def _main(argv: list[str] | None) -> int:
    try:
        parser = build_parser()  # imports numpy, Numba, … (seconds): Ctrl-C may come here
        ns = parser.parse_args(argv)
    except BrokenPipeError:  # --help into a closed pipe
        return _quiet_broken_pipe() if _stdout_reader_gone() else 1
    except KeyboardInterrupt as exc:
        return _interrupted(exc, None)
    except ImportError as exc:
        if (ki := _interrupt_behind(exc)) is None:
            raise
        return _interrupted(ki, None)
    if not getattr(ns, "func", None):
        parser.print_help()
        return 2
    from hybridshear.io import atomic
    real_stdout = sys.stdout
    if _json_to_stdout(ns):
        # ``--json -``: the document is the only thing on stdout; the summary goes to stderr
        atomic.stdout, sys.stdout = real_stdout, sys.stderr
    try:
        try:
            rc = int(ns.func(ns) or 0)
            real_stdout.flush()
            return rc
        finally:
            sys.stdout = real_stdout
            atomic.stdout = None
    except BrokenPipeError:
        if _stdout_reader_gone():
            return _quiet_broken_pipe()
        print(f"hybridshear {ns.command}: error: broken pipe", file=sys.stderr)
        return 1
    except (SceneError, InputError) as exc:
        print(f"hybridshear {ns.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file that cannot be read or written (full disk, bad folder)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"hybridshear {ns.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except LammpsUnavailable as exc:  # e.g. run --method lammps without the lammps wheel's lmp
        print(f"hybridshear {ns.command}: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"hybridshear {ns.command}: error: out of memory (reduce n_particles)",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        return _interrupted(exc, ns.command)
    except ImportError as exc:  # a module the command imports on first use
        if (ki := _interrupt_behind(exc)) is None:
            if (ki := _swallowed()) is None:
                raise
        return _interrupted(ki, ns.command)
    except Exception:
        # an interrupt swallowed inside a callback from C left the code around it broken (Numba
        # compiling: "no compiled object yet"): the interrupt is what happened, not a failure
        if (ki := _swallowed()) is None:
            raise
        return _interrupted(ki, ns.command)


def _swallowed() -> KeyboardInterrupt | None:
    """The interrupt swallowed earlier in this command, if any (:func:`take_swallowed`)."""
    signum = take_swallowed()
    if signum is None:
        return None
    exc = KeyboardInterrupt()
    if signum != signal.SIGINT:
        exc.signum = signum
    return exc


if __name__ == "__main__":
    sys.exit(main())
