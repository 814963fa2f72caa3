"""``hybridshear lammps`` (one soft-sphere run) and ``hybridshear ladder`` (the stiffness ladder)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hybridshear.checks import warn
from hybridshear.io.result import Result, read_result, write_result
from hybridshear.lammps.scene import LammpsScene
from hybridshear.progress import add_progress_flags

DEFAULT_LADDER = "1e4,1e5,1e6,1e7"
#: scene fields that do not apply to a LAMMPS run (event-driven run lengths and collapse guard;
#: the inertia is fixed by atom_style sphere)
EDMD_ONLY = ("collapse_guard", "tc_time", "v0", "equilibrate", "produce", "inertia")
_WHY_NOT = {
    "collapse_guard": "soft spheres cannot collapse inelastically; the guard is event-driven MD's",
    "tc_time": "soft spheres cannot collapse inelastically; the guard is event-driven MD's",
    "v0": "soft spheres cannot collapse inelastically; the guard is event-driven MD's",
    "equilibrate": "LAMMPS run lengths are strains: use --equilibrate-strain",
    "produce": "LAMMPS run lengths are strains: use --produce-strain",
    "inertia": "atom_style sphere fixes the inertia of a uniform sphere, 0.1 m d^2",
}


def _input_error(msg: str) -> Exception:
    from hybridshear.errors import InputError
    return InputError(msg)


def _ranks(ns) -> int | None:
    if ns.mpi is None:
        return None
    try:
        r = int(ns.mpi)
    except ValueError:
        r = 0
    if r < 1 or r > 4096:
        raise _input_error(f"--mpi={ns.mpi!r} is invalid: allowed an integer number of MPI ranks "
                           "with 1 <= RANKS <= 4096")
    if not getattr(ns, "write_deck", None):
        _warn_busy_cores(r)
    return r


def free_cores() -> tuple[int, float]:
    """(cores this process may use, how many of them are idle: cores − 1-minute load average)."""
    import os
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        n = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover
        load = 0.0
    return n, max(0.0, n - load)


def _warn_busy_cores(ranks: int) -> None:
    n, idle = free_cores()
    if ranks > 1 and ranks > idle + 0.5:
        print(f"hybridshear lammps: warning: --mpi {ranks} on {n} cores of which about {idle:.1f} "
              "are idle (load average): ranks that share a busy core wait for each other, and "
              "the run can be slower than serial", file=sys.stderr)


def _stiffnesses(text: str) -> list[float]:
    try:
        ks = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        ks = []
    if not ks or any(not (1.0 <= k <= 1e12) for k in ks):
        raise _input_error(f"--stiffness={text!r} is invalid: allowed comma-separated numbers with "
                           "1.0 <= stiffness <= 1e12, e.g. 1e4,1e5,1e6,1e7")
    return sorted(set(ks))


def _check_outputs(ns, files: tuple[str, ...], folders: tuple[str, ...] = ()) -> None:
    """Refuse output paths that cannot be written before running, not after."""
    from hybridshear.io.paths import check_paths
    def flag(dest: str) -> str:  # the flag as the user typed it (--write-deck, not --write_deck)
        return "--" + dest.replace("_", "-")
    check_paths({flag(f): getattr(ns, f, None) for f in files}, text=("--json",),
                stdout=("--json",), dirs={flag(f): getattr(ns, f, None) for f in folders})


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mpi", metavar="RANKS", default=None,
                   help="run under the mpich wheel's mpiexec with this many ranks "
                        "(pair_style granular has no OpenMP variant: one thread per rank)")
    add_progress_flags(p)


def _print_summary(doc: dict) -> None:
    d = doc["diagnostics"]
    print(Result.from_dict(doc, validate=False).summary())
    print(f"  contact time t_c={d['tc']:.4g}, dt={d['dt']:.4g}, deepest overlap "
          f"{d['max_overlap']:.3g} d, T drift {d['T_drift_sigma']:+.1f}σ")


def _report(ns, doc) -> int:
    """Write ``--json``, then print the failure (exit 1) or the summary and any failed checks."""
    if ns.json:
        write_result(ns.json, doc)
    if doc["status"] == "failed":
        print(f"hybridshear lammps: failed: {doc['reason']}", file=sys.stderr)
        return 1
    _print_summary(doc)
    warn(doc, "hybridshear lammps")
    return 0


def _cmd_import(ns) -> int:
    from hybridshear.lammps.deck import DeckError, import_deck
    try:
        doc = import_deck(ns.import_dir)
    except DeckError as exc:
        raise _input_error(str(exc)) from None
    _check_outputs(ns, ("json",))
    return _report(ns, doc)


def _refuse_deck_over_a_run(run, directory: str) -> None:
    """A folder that holds the outputs of a run (``usf.log`` …) keeps its deck: another deck
    written there replaced deck.json, and ``--import`` then read the old run as the new scene."""
    import json

    from hybridshear.lammps.deck import DECK_FILE, PREFIX, deck_variables
    d = Path(directory)
    ran = [f"{PREFIX}.{k}" for k in ("log", "ave", "samples", "histo")
           if (d / f"{PREFIX}.{k}").exists()]
    if not ran:
        return
    try:
        old = json.loads((d / DECK_FILE).read_text()).get("variables")
    except (OSError, ValueError, AttributeError):
        old = None
    if old != deck_variables(run):
        raise _input_error(f"--write-deck {directory}: holds the outputs of another run "
                           f"({', '.join(ran)}); allowed a new or empty folder (or --import "
                           f"{directory} to read that run)")


def _cmd_write_deck(ns, run) -> int:
    from hybridshear.lammps.deck import DeckError, write_deck
    _check_outputs(ns, (), ("write_deck",))
    _refuse_deck_over_a_run(run, ns.write_deck)
    try:
        spec = write_deck(run, ns.write_deck)
    except DeckError as exc:
        raise _input_error(str(exc)) from None
    d = Path(ns.write_deck)
    print(f"deck written to {d}/ (run.sh, job.sbatch, deck.json, usf_granular.lmp); "
          f"needs LAMMPS with {', '.join(spec['requires']['packages'])}")
    print(f"cd {d} && {spec['command']}")
    print(f"# MPI: cd {d} && {spec['mpirun']}")
    print(f"# then: hybridshear lammps --import {d} --json result.json")
    return 0


def _refuse_edmd_flags(ns) -> None:
    for name in EDMD_ONLY:
        if getattr(ns, name, None) is not None:
            raise _input_error(f"--{name.replace('_', '-')} does not apply to a LAMMPS run: "
                               f"{_WHY_NOT[name]}")


def _refuse_sheared_elastic(scene: LammpsScene) -> None:
    """Elastic contacts (e_n = 1, smooth or e_t = 1) conserve energy: refused under shear, as by
    ``edmd``."""
    if scene.shear_rate > 0 and scene.e_n == 1.0 and scene.e_t in (-1.0, 1.0):
        kind = "smooth" if scene.e_t == -1.0 else "perfectly rough (e_t = 1)"
        raise _input_error(f"e_n={scene.e_n!r} is invalid with shear_rate={scene.shear_rate!r} "
                           f"for {kind} spheres: elastic collisions under shear have no steady "
                           "state (the shear work heats the system without bound); allowed "
                           "e_n < 1, a rough -1 < e_t < 1, or shear_rate=0 (equilibrium)")


def cmd_lammps(ns) -> int:
    from hybridshear.lammps.runner import LammpsRun, run_scene
    _refuse_edmd_flags(ns)
    if ns.import_dir:
        if ns.write_deck:
            raise _input_error("--import and --write-deck are exclusive: write a deck, run it, "
                               "then import it")
        return _cmd_import(ns)
    scene = LammpsScene.from_args(ns)
    _refuse_sheared_elastic(scene)
    ranks = _ranks(ns)
    if not ns.dump_strain > 0 or ns.dump_strain == float("inf"):
        raise _input_error(f"--dump-strain={ns.dump_strain!r} is invalid: allowed a number > 0")
    if ns.restart and not _is_restart_file(Path(ns.restart)):
        raise _input_error(f"--restart={ns.restart!r} is invalid: allowed an existing LAMMPS "
                           "restart file (usf.restart in a --workdir)")
    if ns.write_deck:
        return _cmd_write_deck(ns, LammpsRun(scene, mpi=ranks, dump=ns.dump or None,
                                             dump_strain=ns.dump_strain,
                                             restart_in=ns.restart, progress=False))
    _check_outputs(ns, ("json", "dump"), ("workdir",))
    doc = run_scene(scene, mpi=ranks, workdir=ns.workdir, dump=ns.dump,
                    dump_strain=ns.dump_strain, progress=ns.progress,
                    restart_in=ns.restart)
    return _report(ns, doc)


#: The first bytes of every binary LAMMPS restart file (``MAGIC_STRING`` of read_restart.cpp).
RESTART_MAGIC = b"LammpS RestartT"


def _is_restart_file(path: Path) -> bool:
    """True when ``path`` is a regular file that starts as a binary LAMMPS restart file does."""
    try:
        if not path.is_file():
            return False
        with open(path, "rb") as fh:
            return fh.read(len(RESTART_MAGIC)) == RESTART_MAGIC
    except OSError:
        return False


def _edmd_reference(base: LammpsScene, outdir: Path, progress: bool) -> dict:
    """Run the event-driven engine on the hard-sphere version of ``base`` (saved as edmd.json)."""
    from hybridshear.scene import Scene
    try:
        from hybridshear.edmd import Simulation
    except ImportError as exc:
        raise _input_error(f"--edmd needs the event-driven engine ({exc}); "
                           "give --reference PATH instead") from None
    names = set(Scene.field_names())
    scene = Scene(**{k: v for k, v in base.to_dict().items() if k in names})
    path = outdir / "edmd.json"
    if path.exists():
        try:
            doc = read_result(path)
            if doc["status"] == "ok" and all(doc["scene"].get(k) == v
                                             for k, v in scene.to_dict().items() if k != "method"):
                return doc
        except ValueError:
            pass
    doc = Simulation(scene).run()
    write_result(path, doc)
    return doc


def cmd_ladder(ns) -> int:
    from hybridshear.lammps import ladder as L
    ks = _stiffnesses(ns.stiffness)
    ns.stiffness = None
    base = LammpsScene.from_args(ns)
    _refuse_sheared_elastic(base)
    ranks = _ranks(ns)
    if ns.fit_points < 1:
        raise _input_error(f"--fit-points={ns.fit_points} is invalid: allowed an integer >= 1")
    if ns.reference and ns.edmd:
        raise _input_error("--reference and --edmd are exclusive: give one hard-sphere reference")
    _check_outputs(ns, ("json",), ("out",))
    outdir = Path(ns.out)
    ref = None
    if ns.reference:
        try:
            ref = read_result(ns.reference)
        except ValueError as exc:
            raise _input_error(str(exc)) from None
    docs = L.run_ladder(base, ks, outdir, reuse=not ns.no_reuse, mpi=ranks,
                        progress=ns.progress)
    if ns.edmd:
        ref = _edmd_reference(base, outdir, ns.progress)
    rep = L.analyse(docs, ref, fit_points=ns.fit_points, fit_against=ns.fit_against)
    L.write_report(ns.json or outdir / "ladder.json", rep)
    print(L.format_report(rep))
    failed = [r for r in rep["rows"] if r["status"] != "ok"]
    for r in failed:
        print(f"hybridshear ladder: k={r['k']:.3g} failed: {r['reason']}", file=sys.stderr)
    return 1 if failed else 0


def register(sub) -> None:
    p = sub.add_parser("lammps", help="one LAMMPS soft-sphere run of a scene (result document)",
                       description="Soft-sphere (pair_style granular, Hooke + coeff_restitution) "
                                   "uniform shear flow in LAMMPS; run lengths in strain. "
                                   "--write-deck DIR writes the run for plain lmp (a cluster) "
                                   "instead of running it; --import DIR reads its outputs back.")
    LammpsScene.add_arguments(p, names=[n for n in LammpsScene.field_names()
                                        if n not in EDMD_ONLY])
    for name in EDMD_ONLY:  # accepted only to be refused with the reason (not in --help)
        p.add_argument("--" + name.replace("_", "-"), dest=name, default=None,
                       help=argparse.SUPPRESS)
    p.add_argument("--dump", metavar="PATH", default=None,
                   help="write a dump custom trajectory of the production run")
    p.add_argument("--dump-strain", type=float, default=0.1, metavar="STRAIN",
                   help="strain between dump frames (default 0.1)")
    p.add_argument("--json", metavar="PATH", default=None, help="write the result document")
    p.add_argument("--workdir", metavar="DIR", default=None,
                   help="keep LAMMPS' own files (log, block averages, restart) here")
    p.add_argument("--restart", metavar="PATH", default=None,
                   help="continue from a LAMMPS restart file (WORKDIR/usf.restart of a run) "
                        "instead of the FCC start")
    p.add_argument("--write-deck", metavar="DIR", default=None,
                   help="do not run: write the input script, the exact lmp command line "
                        "(run.sh, relative paths), an sbatch template and deck.json into DIR")
    p.add_argument("--import", dest="import_dir", metavar="DIR", default=None,
                   help="do not run: build the result document from the outputs of a deck run "
                        "by plain lmp in DIR (with --json PATH to write it)")
    _common(p)
    p.set_defaults(func=cmd_lammps)

    q = sub.add_parser("ladder", help="stiffness ladder towards the hard-sphere limit vs EDMD",
                       description="Run a scene in LAMMPS at several stiffnesses, extrapolate to "
                                   "infinite stiffness and compare with an event-driven reference.")
    LammpsScene.add_arguments(q, names=[n for n in LammpsScene.field_names() if n != "stiffness"])
    q.add_argument("--stiffness", default=DEFAULT_LADDER, metavar="K1,K2,...",
                   help=f"comma-separated contact stiffnesses (default {DEFAULT_LADDER})")
    q.add_argument("--reference", metavar="PATH", default=None,
                   help="hard-sphere reference: an EDMD result document")
    q.add_argument("--edmd", action="store_true",
                   help="run the EDMD reference of the same scene (its run lengths: "
                        "--equilibrate/--produce in collisions per particle)")
    q.add_argument("--fit-points", type=int, default=3, help="stiffest rungs in the fit (3)")
    q.add_argument("--fit-against", choices=("tc", "coordination"), default="tc",
                   help="abscissa of the extrapolation: t_c γ̇ or the mean coordination number")
    q.add_argument("--out", metavar="DIR", default="hybridshear-ladder",
                   help="directory of the rung result documents (reused when present)")
    q.add_argument("--no-reuse", action="store_true", help="rerun rungs already in --out")
    q.add_argument("--json", metavar="PATH", default=None,
                   help="write the ladder report (default OUT/ladder.json)")
    _common(q)
    q.set_defaults(func=cmd_ladder)
