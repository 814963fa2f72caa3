"""A deck written for plain ``lmp``, run by it, imported: the same result document as the driver's."""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from hybridshear.cli import main
from hybridshear.io.result import read_result, validate_result
from hybridshear.lammps import LammpsRun, LammpsScene

TINY = dict(phi=0.5, e_n=0.9, n_particles=32, stiffness=1e4, equilibrate_strain=0.05,
            produce_strain=0.2, n_blocks=2, seed=7)
FLAGS = ["--phi", "0.5", "--e-n", "0.9", "--n-particles", "32", "--stiffness", "1e4",
         "--equilibrate-strain", "0.05", "--produce-strain", "0.2", "--n-blocks", "2",
         "--seed", "7"]


def _plain_lmp_env():
    """The environment a cluster user has: the wheel's ``lmp`` on PATH, nothing from hybridshear."""
    if shutil.which("lmp") is None:
        pytest.skip("no lmp on PATH")
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}


def test_deck_run_by_plain_lmp_imports_to_the_driver_document(tmp_path, capsys):
    deck = tmp_path / "deck"
    assert main(["lammps", "--write-deck", str(deck), *FLAGS]) == 0
    printed = capsys.readouterr().out
    spec = json.loads((deck / "deck.json").read_text())
    assert f"cd {deck} && {spec['command']}" in printed
    # the deck is self-contained: no absolute path anywhere in its command lines
    for name in ("run.sh", "job.sbatch"):
        text = (deck / name).read_text()
        assert str(tmp_path) not in text and "site-packages" not in text
        assert "GRANULAR" in text
    assert spec["command"].startswith("lmp -in usf_granular.lmp -var phi 0.5 ")
    assert spec["mpirun"].startswith("mpirun -np ") and "srun lmp -in" in (
        deck / "job.sbatch").read_text()
    assert spec["requires"]["packages"] == ["GRANULAR"]
    r = subprocess.run(["sh", "run.sh"], cwd=deck, env=_plain_lmp_env(), capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    for ext in ("ave", "samples", "histo", "log", "restart"):
        assert (deck / f"usf.{ext}").exists()
    out = tmp_path / "imported.json"
    assert main(["lammps", "--import", str(deck), "--json", str(out)]) == 0
    imported = read_result(out)
    validate_result(imported)
    driver = LammpsRun(LammpsScene(**TINY), progress=False).run()
    assert driver["status"] == imported["status"] != "failed", driver.get("reason")
    assert imported["scene"] == driver["scene"]
    # same binary, same variables, same files read by the same code: equal to the last bit
    assert imported["observables"] == driver["observables"]
    assert imported["errors"] == driver["errors"]
    extra = {"imported_from", "lammps_version"}
    assert {k: v for k, v in imported["diagnostics"].items() if k not in extra} == \
        driver["diagnostics"]
    assert imported["diagnostics"]["lammps_version"].startswith("22 Jul 2025")
    assert imported["cost"]["wall_s"] > 0 and imported["cost"]["steps"] == driver["cost"]["steps"]


def test_import_refuses_folders_without_a_deck_or_outputs(tmp_path, capsys):
    assert main(["lammps", "--import", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "deck.json" in err[0]
    # a deck never run is a refusal (exit 2, one line naming the missing log), not a failed run;
    # before: exit 1 and a ``failed`` document
    d = tmp_path / "never-run"
    assert main(["lammps", "--write-deck", str(d), *FLAGS]) == 0
    capsys.readouterr()
    assert main(["lammps", "--import", str(d), "--json", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "usf.log missing" in err[0] and "has not been run" in err[0]
    assert not (tmp_path / "r.json").exists()


def test_import_of_a_run_cut_short_is_a_failed_document(tmp_path, capsys):
    """A deck whose run started (a log) but left no averages: that run failed, and says why."""
    d = tmp_path / "cut-short"
    assert main(["lammps", "--write-deck", str(d), *FLAGS]) == 0
    (d / "usf.log").write_text("LAMMPS (22 Jul 2025)\n")
    assert main(["lammps", "--import", str(d), "--json", str(tmp_path / "r.json")]) == 1
    doc = read_result(tmp_path / "r.json")
    assert doc["status"] == "failed" and "usf.ave" in doc["reason"]


def test_help_lists_only_lammps_flags(capsys):
    with pytest.raises(SystemExit):
        main(["lammps", "--help"])
    text = capsys.readouterr().out
    for flag in ("--collapse-guard", "--tc-time", "--v0", "--equilibrate ", "--produce ",
                 "--inertia", "collisions per particle"):
        assert flag not in text
    for flag in ("--stiffness", "--produce-strain", "--write-deck", "--import", "--mpi"):
        assert flag in text


@pytest.mark.parametrize("flag,why", [("--inertia=0.1", "atom_style sphere"),
                                      ("--produce=100", "--produce-strain"),
                                      ("--collapse-guard=tc", "collapse")])
def test_edmd_only_flags_refused_with_the_reason(flag, why, capsys):
    assert main(["lammps", flag]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not apply to a LAMMPS run" in err[0] and why in err[0]


def test_mpi_beyond_idle_cores_warns(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(os, "getloadavg", lambda: (64.0, 64.0, 64.0))
    assert main(["lammps", "--write-deck", str(tmp_path / "d"), *FLAGS, "--mpi", "2"]) == 0
    assert "warning" not in capsys.readouterr().err  # a deck for elsewhere: no local check
    from hybridshear.lammps.command import _warn_busy_cores
    _warn_busy_cores(2)
    err = capsys.readouterr().err
    assert "--mpi 2" in err and "slower than serial" in err
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    _warn_busy_cores(len(os.sched_getaffinity(0)))
    assert capsys.readouterr().err == ""


def test_driver_runs_its_deck_and_keeps_it(tmp_path):
    work = tmp_path / "w"
    doc = LammpsRun(LammpsScene(**TINY), workdir=work, progress=False).run()
    assert doc["status"] != "failed", doc.get("reason")
    spec = json.loads((work / "deck.json").read_text())
    assert doc["diagnostics"]["lammps_command"] == spec["command"]
    assert np.isfinite(doc["observables"]["T"])


def test_deck_continuing_from_a_restart_copies_it(tmp_path):
    restart = tmp_path / "old" / "usf.restart"
    restart.parent.mkdir()
    restart.write_bytes(b"LammpS RestartT\0 rest not read when writing the deck")
    d = tmp_path / "cont"
    assert main(["lammps", "--write-deck", str(d), *FLAGS, "--restart", str(restart)]) == 0
    spec = json.loads((d / "deck.json").read_text())
    assert (d / "start.restart").read_bytes() == restart.read_bytes()
    assert spec["variables"]["restart"] == "1" and spec["variables"]["restart_in"] == "start.restart"
    assert str(tmp_path) not in spec["command"]


def test_write_deck_onto_a_file_names_the_flag(tmp_path, capsys):
    from hybridshear.cli import main
    f = tmp_path / "afile"
    f.write_text("")
    assert main(["lammps", "--n-particles", "32", "--write-deck", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"--write-deck {f}: is a file" in err and "--write_deck" not in err


def test_a_deck_that_has_run_keeps_its_deck(tmp_path, capsys):
    """Another scene's deck written into a folder that holds a run's outputs replaced deck.json,
    and --import then built the new scene's document from the old run.  Refused now; the same
    deck again (a rewrite) is still allowed."""
    d = tmp_path / "d"
    assert main(["lammps", "--write-deck", str(d), *FLAGS]) == 0
    (d / "usf.log").write_text("LAMMPS (22 Jul 2025)\n")
    before = (d / "deck.json").read_text()
    assert main(["lammps", "--write-deck", str(d), *FLAGS]) == 0
    capsys.readouterr()
    other = [x if x != "1e4" else "1e5" for x in FLAGS]
    assert main(["lammps", "--write-deck", str(d), *other]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds the outputs of another run (usf.log)" in err[0]
    assert (d / "deck.json").read_text() == before


@pytest.mark.parametrize("e_t", ["-1", "1"])
def test_sheared_elastic_contacts_are_refused_as_by_edmd(tmp_path, capsys, e_t):
    """``lammps --e-n 1`` under shear ran (and wrote decks) whose T grows without bound; the
    document was a warning of failed checks.  ``edmd`` refuses the scene; so does ``lammps``."""
    flags = [x if x != "0.9" else "1" for x in FLAGS] + ["--e-t", e_t]
    assert main(["lammps", "--write-deck", str(tmp_path / "d"), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no steady state" in err[0] and not (tmp_path / "d").exists()


def test_sheared_elastic_ladder_is_refused_as_lammps(tmp_path, capsys):
    """``ladder --e-n 1`` under shear ran every rung through ``run_scene`` (not the ``lammps``
    command, which refuses the scene): refused in one line with the same message, nothing run."""
    flags = [x if x != "0.9" else "1" for x in FLAGS]
    out = tmp_path / "lad"
    assert main(["ladder", "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "e_n=1.0 is invalid" in err[0] and "no steady state" in err[0]
    assert not out.exists()
