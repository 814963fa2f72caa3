"""A LAMMPS deck: a folder that runs one scene with plain ``lmp`` (a cluster, no Python), and the
import of its outputs into the same result document as a driver run.

``write_deck(run, DIR)`` writes::

    DIR/usf_granular.lmp   the input script (a copy of lammps_inputs/usf_granular.lmp)
    DIR/run.sh             the exact serial line ``lmp -in usf_granular.lmp -var … -log usf.log …``
                           (paths relative to DIR) and the ``mpirun`` line
    DIR/job.sbatch         a SLURM template running the same line under ``srun``
    DIR/deck.json          the scene, the run settings, the variables, the LAMMPS it needs
    DIR/start.restart      the restart file to continue from (only when the run has one)

The driver (:class:`~hybridshear.lammps.runner.LammpsRun`) runs every scene through such a deck in
its working folder, so a driver run and ``cd DIR && sh run.sh`` execute the same command.
``import_deck(DIR)`` reads ``usf.ave``, ``usf.samples``, ``usf.histo`` and ``usf.log`` written
there and returns the result document the driver would have returned (cost from the log).
"""
from __future__ import annotations

import json
import re
import shlex
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hybridshear.lammps.contact import input_dir

if TYPE_CHECKING:  # pragma: no cover
    from hybridshear.lammps.runner import LammpsRun

SCHEMA = "hybridshear.lammps-deck/1"
SCRIPT = "usf_granular.lmp"
PREFIX = "usf"
DECK_FILE = "deck.json"
RESTART_IN = "start.restart"
DUMP_FILE = "usf.dump"
#: what the input script needs from a LAMMPS build
REQUIRES = {
    "packages": ["GRANULAR"],
    "styles": ["pair_style granular (hooke, damping coeff_restitution, linear_history/nohistory)",
               "compute contact/atom", "fix nve/sphere", "atom_style sphere"],
    "tested_with": "LAMMPS 22 Jul 2025 - Update 4 (PyPI wheel lammps 2025.7.22.4.0)",
}
#: the command-line switches after the variables (log next to the outputs, no screen output)
TAIL = ["-log", f"{PREFIX}.log", "-screen", "none", "-nocite"]


class DeckError(ValueError):
    """A deck folder that cannot be written or imported; the message names the folder."""


def deck_variables(run: "LammpsRun") -> dict[str, str]:
    """The ``-var`` settings of ``run``; every path in them is relative to the deck folder
    (outputs ``usf.*``, dump ``usf.dump``, restart to continue from ``start.restart``)."""
    return run.variables()


def lmp_arguments(variables: dict[str, str]) -> list[str]:
    """``-in usf_granular.lmp -var k v … -log usf.log -screen none -nocite`` (no executable)."""
    args = ["-in", SCRIPT]
    for k, val in variables.items():
        args += ["-var", k, val]
    return args + TAIL


def command_text(variables: dict[str, str], lmp: str = "lmp") -> str:
    """The shell line that runs the deck from its folder."""
    return shlex.join([lmp] + lmp_arguments(variables))


def write_deck(run: "LammpsRun", directory: str | Path) -> dict[str, Any]:
    """Write the deck of ``run`` into ``directory`` (created) and return the content of deck.json.

    Raises
    ------
    DeckError
        When the folder cannot be written or the restart file to continue from is missing.
    """
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(input_dir() / SCRIPT, d / SCRIPT)
        if run.restart_in is not None:
            if not run.restart_in.is_file():
                raise DeckError(f"restart file {run.restart_in}: no such file")
            if run.restart_in.resolve() != (d / RESTART_IN).resolve():
                shutil.copyfile(run.restart_in, d / RESTART_IN)
    except OSError as exc:
        raise DeckError(f"deck folder {d}: cannot be written ({exc})") from None
    v = deck_variables(run)
    serial = command_text(v)
    ranks = int(run.mpi or 4)
    mpirun = f"mpirun -np {ranks} " + serial
    spec = {
        "schema": SCHEMA,
        "scene": run._scene_dict(),
        "settings": {"block_strain": run.block_strain, "sample_every": run.sample_every,
                     "overlap_every": run.overlap_every, "dump_strain": run.dump_strain,
                     "dump": DUMP_FILE if "dump_file" in v else None,
                     "restart_in": RESTART_IN if run.restart_in is not None else None},
        "variables": v,
        "command": serial,
        "mpirun": mpirun,
        "outputs": {k: f"{PREFIX}.{k}" for k in ("ave", "samples", "histo", "log", "restart")},
        "requires": REQUIRES,
    }
    s = run.scene
    header = (f"# hybridshear LAMMPS deck: phi={s.phi} e_n={s.e_n} e_t={s.e_t} "
              f"N={s.n_particles} k_n={s.stiffness:g} seed={s.seed}\n"
              f"# needs LAMMPS with the {', '.join(REQUIRES['packages'])} package "
              f"(pair_style granular); tested with {REQUIRES['tested_with']}\n"
              "# outputs in this folder: usf.ave usf.samples usf.histo usf.log usf.restart"
              + (" usf.dump" if "dump_file" in v else "") + "\n"
              "# afterwards: hybridshear lammps --import THIS_FOLDER --json result.json\n")
    run_sh = ("#!/bin/sh\n" + header + 'cd "$(dirname "$0")"\n'
              "# serial (LMP overrides the executable, e.g. LMP=lmp_mpi):\n"
              + command_text(v, "${LMP:-lmp}").replace("'${LMP:-lmp}'", "${LMP:-lmp}") + "\n"
              f"# MPI ({ranks} ranks; results agree with serial within errors, not bit for bit):\n"
              f"# {mpirun}\n")
    sbatch = ("#!/bin/bash\n"
              f"#SBATCH --job-name=usf-k{s.stiffness:g}-s{s.seed}\n"
              f"#SBATCH --ntasks={ranks}\n#SBATCH --cpus-per-task=1\n#SBATCH --time=04:00:00\n"
              "#SBATCH --output=slurm-%j.out\n" + header +
              "# load a LAMMPS built with GRANULAR first, e.g.: module load lammps\n"
              'cd "$SLURM_SUBMIT_DIR"\n'
              "srun " + serial + "\n")
    try:
        (d / "run.sh").write_text(run_sh)
        from hybridshear.io.atomic import _umask
        (d / "run.sh").chmod(0o777 & ~_umask())  # executable, as the umask allows
        (d / "job.sbatch").write_text(sbatch)
        (d / DECK_FILE).write_text(json.dumps(spec, indent=1) + "\n")
    except OSError as exc:
        raise DeckError(f"deck folder {d}: cannot be written ({exc})") from None
    return spec


def read_deck(directory: str | Path) -> dict[str, Any]:
    """The content of ``directory/deck.json``; :class:`DeckError` if absent or foreign."""
    p = Path(directory) / DECK_FILE
    try:
        spec = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise DeckError(f"deck {p}: cannot be read ({exc}); write one with "
                        "hybridshear lammps --write-deck DIR") from None
    if not isinstance(spec, dict) or spec.get("schema") != SCHEMA:
        raise DeckError(f"deck {p}: not a {SCHEMA} document")
    return spec


def run_from_deck(spec: dict[str, Any], mpi: int | None = None) -> "LammpsRun":
    """The :class:`LammpsRun` a deck was written from."""
    from hybridshear.lammps.runner import LammpsRun
    from hybridshear.lammps.scene import LammpsScene
    names = set(LammpsScene.field_names())
    scene = LammpsScene(**{k: v for k, v in spec["scene"].items() if k in names})
    st = spec["settings"]
    return LammpsRun(scene, mpi=mpi, block_strain=st["block_strain"],
                     sample_every=st["sample_every"], overlap_every=st["overlap_every"],
                     dump_strain=st["dump_strain"], progress=False)


def _log_cost(log: Path) -> dict[str, Any]:
    """Ranks, loop wall time, CPU use, LAMMPS version and NaNs from a LAMMPS log."""
    out: dict[str, Any] = {"ranks": 1, "wall": 0.0, "cpu": 0.0, "version": None, "nan": False,
                           "cpu_source": "no log"}
    if not log.exists():
        return out
    loop_t = None
    in_thermo = False
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("LAMMPS (") and out["version"] is None:
            out["version"] = line.strip()[8:-1]
        tok = line.split()
        if tok[:1] == ["Step"]:
            in_thermo = True
            continue
        m = re.match(r"Loop time of ([0-9.eE+-]+) on (\d+) procs", line)
        if m:
            in_thermo = False
            loop_t = float(m.group(1))
            out["ranks"] = int(m.group(2))
            out["wall"] += loop_t
            continue
        m = re.match(r"\s*([0-9.]+)% CPU use with (\d+) MPI tasks", line)
        if m and loop_t is not None:
            out["cpu"] += loop_t * float(m.group(1)) / 100.0 * int(m.group(2))
            loop_t = None
        if in_thermo and tok and tok[0].isdigit():
            if any(x.lower() in ("nan", "-nan", "inf", "-inf") for x in tok):
                out["nan"] = True
    if out["cpu"] > 0:
        out["cpu_source"] = "log: loop time x CPU use x ranks"
    else:  # "run … post no" prints no CPU use: count every rank busy for the whole loop
        out["cpu"] = out["wall"] * out["ranks"]
        out["cpu_source"] = "log: loop time x ranks (no CPU use in the log; an upper bound)"
    return out


def import_deck(directory: str | Path) -> dict[str, Any]:
    """The result document of a deck run by plain ``lmp`` in ``directory``.

    The observables, errors and diagnostics are computed as in a driver run (the same code reads the
    same files); ``cost`` comes from the log: ``wall_s`` is the summed loop time, ``cpu_s`` the loop
    times × ranks (× CPU use where the log gives it; ``cost.cpu_s_source`` says which).  A run
    that did not finish gives a ``failed`` document with the reason; a deck never run (no log)
    raises :class:`DeckError`.
    """
    from hybridshear.lammps.runner import LammpsRunError, RunFiles, _log_info
    d = Path(directory).resolve()
    spec = read_deck(d)
    files = RunFiles(d)
    if not files.log.exists():  # never run: nothing to build a document from (not a run failure)
        raise DeckError(f"deck {d}: {files.log.name} missing: the deck has not been run "
                        f"(cd {d} && sh run.sh)")
    cost = _log_cost(files.log)
    run = run_from_deck(spec, mpi=cost["ranks"] if cost["ranks"] > 1 else None)
    started = files.log.stat().st_mtime if files.log.exists() else time.time()
    missing = [p.name for p in (files.ave, files.samples, files.histo, files.log)
               if not p.exists()]
    try:
        if missing:
            raise LammpsRunError(f"deck {d}: {', '.join(missing)} missing (has the deck run? "
                                 f"cd {d} && sh run.sh)")
        err = _log_info(files.log).get("error")
        if err:
            raise LammpsRunError(err)
        doc = run._analyse(files, started, cost["wall"], cost["cpu"], cost["nan"])
    except LammpsRunError as exc:
        doc = run._failed(started, str(exc), wall=cost["wall"], cpu=cost["cpu"])
    doc["cost"]["cpu_s_source"] = cost["cpu_source"]
    doc["diagnostics"]["imported_from"] = str(d)
    doc["diagnostics"]["lammps_version"] = cost["version"]
    return doc
