"""LAMMPS driver under bad input and failing runs (issue 7), fuzzed with hypothesis.

* Bad input to :class:`LammpsScene` and to ``hybridshear lammps`` / ``ladder`` (several fields at
  once, the driver's own flags, unwritable outputs) is refused before running: exit 2, one line
  naming the parameter (and its range).
* Any valid scene, however extreme (stiffness, time step, restitution, shear rate), run with tiny
  N and a few thousand steps, ends in a valid result document: ``ok`` with finite observables, or
  ``failed`` with a one-line reason — never an exception.  Half of the fuzzed runs switch off the
  driver's steps-per-contact guard so that the blow-ups (lost atoms, NaN) reach LAMMPS itself.
* Deliberately failing runs (dt ≥ t_c: lost atoms; NaN in the output; spheres far too soft) give
  ``status: failed`` and the reason, from Python, under MPI and on the command line.

Example counts follow ``HYBRIDSHEAR_FUZZ_EXAMPLES`` (default 25 per test; the LAMMPS runs a third
of it), as in ``test_reliability_input.py``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hybridshear.lammps.runner as R
from hybridshear.cli import main
from hybridshear.io.result import validate_result
from hybridshear.lammps import LammpsRun, LammpsScene
from hybridshear.scene import SceneError

N_FUZZ = int(os.environ.get("HYBRIDSHEAR_FUZZ_EXAMPLES", 25))
_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                     HealthCheck.too_slow])
FUZZ = settings(max_examples=N_FUZZ, **_COMMON)
#: fuzzed LAMMPS runs: ~0.2 s each
FUZZ_RUNS = settings(max_examples=max(4, N_FUZZ // 3), **_COMMON)
#: the cap on the time steps of one fuzzed run (strains are shortened to fit)
MAX_STEPS = 3000

FIELDS = {f.name: f for f in dataclasses.fields(LammpsScene)}
_text = st.text(st.characters(blacklist_categories=("Cs", "Cc")), min_size=0, max_size=10)
_any_value = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20),
                       st.floats(allow_nan=True, allow_infinity=True), _text)


def call(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, err.strip().splitlines(), out


def assert_refused(rc, lines, *names):
    assert rc == 2, (rc, lines)
    assert len(lines) == 1 and "Traceback" not in lines[0], lines
    for n in names:
        assert n in lines[0], (n, lines)


def _bad_number(f) -> st.SearchStrategy[str]:
    """Command-line text that field ``f`` must refuse."""
    m = f.metadata
    if m.get("choices"):
        return _text.filter(lambda s: s not in m["choices"])
    opts = [st.sampled_from(["nan", "inf", "-inf", "", "x", "1,2", "--"])]
    if m.get("lo") is not None:
        lo = m["lo"]
        opts.append(st.floats(min_value=-1e300, max_value=lo, exclude_max=not m["lo_open"])
                    .map(repr) if m["kind"] is float else
                    st.integers(max_value=lo - 1 + int(m["lo_open"])).map(str))
    if m.get("hi") is not None:
        hi = m["hi"]
        opts.append(st.floats(min_value=hi, max_value=1e300, exclude_min=not m["hi_open"])
                    .map(repr) if m["kind"] is float else
                    st.integers(min_value=hi + 1 - int(m["hi_open"])).map(str))
    return st.one_of(*opts)


# ------------------------------------------------------------------------- scene, fuzzed --
@FUZZ
@given(data=st.data())
def test_scene_several_fields_valid_or_one_line(data):
    """Several fields at once: either SceneError naming one of the scene's fields in one line, or a
    scene whose contact quantities are finite and positive (nothing later divides by zero)."""
    names = data.draw(st.lists(st.sampled_from(sorted(FIELDS)), min_size=1, max_size=5,
                               unique=True))
    kw = {n: data.draw(st.one_of(_any_value, _in_range(FIELDS[n]))) for n in names}
    try:
        sc = LammpsScene(**kw)
    except SceneError as exc:
        msg = str(exc)
        assert "\n" not in msg and "allowed" in msg or "nearest valid values" in msg, msg
        assert any(n in msg for n in FIELDS), msg
        return
    for q in (sc.tc, sc.time_step, sc.steps_per_contact, sc.contact_time_fraction):
        assert math.isfinite(q) and q > 0, (kw, q)
    assert math.isfinite(sc.kt_ratio) and sc.kt_ratio >= 0
    assert sc.steps(sc.produce_strain) >= 1 and sc.cells ** 3 * 4 == sc.n_particles


def _in_range(f) -> st.SearchStrategy:
    m = f.metadata
    if m.get("choices"):
        return st.sampled_from(m["choices"])
    if m["kind"] is int:
        lo = m["lo"] if m.get("lo") is not None else 0
        hi = m["hi"] if m.get("hi") is not None else lo + 10**6
        return st.integers(lo, hi)
    lo = m["lo"] if m.get("lo") is not None else -1e6
    hi = m["hi"] if m.get("hi") is not None else 1e6
    return st.floats(lo, hi, exclude_min=m["lo_open"], exclude_max=m["hi_open"])


# ---------------------------------------------------------------- command line, fuzzed --
@FUZZ
@given(data=st.data())
def test_cli_two_bad_flags_one_line(data, capsys):
    names = data.draw(st.lists(st.sampled_from(sorted(FIELDS)), min_size=2, max_size=2,
                               unique=True))
    argv = ["lammps"] + [f"--{n.replace('_', '-')}={data.draw(_bad_number(FIELDS[n]))}"
                         for n in names]
    rc, lines, out = call(argv, capsys)
    assert_refused(rc, lines)
    assert any(n in lines[0] or n.replace("_", "-") in lines[0] for n in names), (argv, lines)
    assert not out


@FUZZ
@given(flag=st.sampled_from(["mpi", "dump-strain"]), data=st.data())
def test_cli_driver_flags_refused(flag, data, capsys):
    if flag == "mpi":
        value = data.draw(st.one_of(st.integers(max_value=0).map(str),
                                    st.integers(min_value=4097).map(str),
                                    st.floats(0.5, 100).filter(lambda x: not x.is_integer())
                                    .map(repr), _text.filter(lambda s: not s.strip().isdigit())))
    else:
        value = data.draw(st.one_of(st.floats(max_value=0).map(repr),
                                    st.sampled_from(["nan", "inf", "x", ""])))
    rc, lines, _ = call(["lammps", f"--{flag}={value}"], capsys)
    assert_refused(rc, lines, flag)


@FUZZ
@given(items=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                                _text.filter(lambda s: "," not in s)), min_size=1, max_size=4))
def test_ladder_bad_stiffness_lists(items, tmp_path, capsys):
    def ok(s):
        try:
            return 1.0 <= float(s) <= 1e12
        except ValueError:
            return False
    # blank entries are skipped ("1e4,1e5," is a valid ladder): a valid ladder would run, so
    # make one rung bad
    if all(ok(s) for s in items if s.strip()) and any(s.strip() for s in items):
        items = items + ["0.5"]
    rc, lines, _ = call(["ladder", f"--stiffness={','.join(items)}", f"--out={tmp_path}"],
                        capsys)
    assert_refused(rc, lines, "stiffness")


def test_cli_unwritable_outputs_refused_before_running(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    foreign = tmp_path / "plot.png"
    foreign.write_bytes(b"\x89PNG\r\n\x1a\n not a restart file")
    tiny = ["--n-particles=32", "--equilibrate-strain=0.1", "--produce-strain=0.2",
            "--n-blocks=2", "--no-progress"]
    for argv, flag in (([f"--json={blocker}/r.json"], "json"), ([f"--json={tmp_path}"], "json"),
                       ([f"--dump={blocker}/t.dump"], "dump"), ([f"--workdir={blocker}"], "workdir"),
                       ([f"--workdir={blocker}/sub"], "workdir"),
                       ([f"--restart={tmp_path}/none.restart"], "restart"),
                       ([f"--restart={foreign}"], "restart"), ([f"--restart={tmp_path}"], "restart")):
        rc, lines, out = call(["lammps", *tiny, *argv], capsys)
        assert_refused(rc, lines, flag)
        assert not out  # refused before the run
    rc, lines, _ = call(["ladder", f"--out={blocker}", *tiny], capsys)
    assert_refused(rc, lines, "out", "a-file")


# -------------------------------------------------------------------- runs, fuzzed --
def _loguniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0 ** x)


@st.composite
def extreme_scene(draw) -> LammpsScene:
    kw = dict(
        phi=draw(st.floats(0.001, 0.63)), e_n=draw(st.one_of(st.just(1.0), _loguniform(1e-6, 1))),
        e_t=draw(st.one_of(st.just(-1.0), st.floats(-1.0, 1.0))),
        n_particles=draw(st.sampled_from([32, 108])),
        shear_rate=draw(_loguniform(1e-3, 1e6)), stiffness=draw(_loguniform(1.0, 1e12)),
        dt_fraction=draw(_loguniform(1.0, 1e5)),
        dt=draw(st.one_of(st.just(0.0), _loguniform(1e-9, 1.0))),
        friction=draw(_loguniform(1e-6, 1e8)), n_blocks=draw(st.integers(2, 40)),
        seed=draw(st.integers(0, 2**63 - 1)),
        equilibrate_strain=draw(st.floats(0.0, 2.0)), produce_strain=draw(st.floats(0.01, 5.0)))
    sc = LammpsScene(**kw)
    steps = sc.steps(sc.equilibrate_strain) + sc.steps(sc.produce_strain)
    if steps > MAX_STEPS:  # keep the run short: the same scene, shorter strains
        f = MAX_STEPS / steps
        sc = sc.replace(equilibrate_strain=sc.equilibrate_strain * f,
                        produce_strain=max(sc.produce_strain * f, 1e-300))
    return sc


def _assert_document(doc):
    validate_result(doc)
    assert doc["method"] == "lammps"
    if doc["status"] == "failed":
        assert doc["reason"] and "\n" not in doc["reason"] and "Traceback" not in doc["reason"]
        return "failed"
    o = doc["observables"]
    for k in ("T", "pressure", "shear_stress", "collision_rate", "coordination"):
        assert o[k] is not None and math.isfinite(o[k]), (k, o[k])
    assert o["T"] >= 0 and doc["diagnostics"]["max_overlap"] <= R.MAX_OVERLAP
    return "ok"


_outcomes: dict[str, int] = {}


@FUZZ_RUNS
@given(sc=extreme_scene(), guard=st.booleans())
def test_fuzzed_runs_end_in_a_result_document(sc, guard):
    limit = R.MIN_STEPS_PER_CONTACT if guard else 0.0
    with mock.patch.object(R, "MIN_STEPS_PER_CONTACT", limit):
        doc = LammpsRun(sc, progress=False).run()
    out = _assert_document(doc)
    _outcomes[out] = _outcomes.get(out, 0) + 1
    if guard and sc.steps_per_contact < R.MIN_STEPS_PER_CONTACT:
        assert out == "failed" and "time step" in doc["reason"]


# ------------------------------------------------------------- deliberate failures --
TINY = dict(phi=0.5, e_n=0.9, n_particles=32, stiffness=1e4, equilibrate_strain=0.05,
            produce_strain=0.2, n_blocks=2)


@pytest.mark.parametrize("mpi", [None, 1])
@pytest.mark.parametrize("dt_fraction", [1.0, 0.5])
def test_time_step_beyond_the_contact_loses_atoms(mpi, dt_fraction):
    # dt ≥ t_c: spheres pass through each other and fly out of the box (guard switched off)
    kw = dict(TINY, dt_fraction=1.0)
    if dt_fraction < 1.0:
        kw["dt"] = LammpsScene(**TINY).tc / dt_fraction
    with mock.patch.object(R, "MIN_STEPS_PER_CONTACT", 0.0):
        doc = LammpsRun(LammpsScene(**kw), progress=False, mpi=mpi).run()
    assert _assert_document(doc) == "failed"
    assert "Lost atoms" in doc["reason"], doc["reason"]
    assert doc["diagnostics"]["steps_per_contact"] == pytest.approx(dt_fraction)


def test_nan_in_the_output_is_a_failed_document():
    real = R._read_columns

    def with_nan(path):
        a = real(path)
        if path.name.endswith(".ave"):
            a[-1, 1] = np.nan
        return a
    with mock.patch.object(R, "_read_columns", with_nan):
        doc = LammpsRun(LammpsScene(**TINY), progress=False).run()
    assert _assert_document(doc) == "failed" and "NaN" in doc["reason"]


def test_spheres_far_too_soft_is_a_failed_document():
    sc = LammpsScene(**dict(TINY, phi=0.6, stiffness=1.0, equilibrate_strain=0.5,
                            produce_strain=3.0))
    doc = LammpsRun(sc, progress=False).run()
    assert _assert_document(doc) == "failed"
    assert "too soft" in doc["reason"] or "overlap" in doc["reason"], doc["reason"]


@pytest.mark.parametrize("extra,why", [(["--dt-fraction=2"], "time step"),
                                       (["--dt=1", "--stiffness=1e12"], "time step"),
                                       (["--produce-strain=1e-6"], "block")])
def test_cli_failed_run_exit_1_document_and_one_line(extra, why, tmp_path, capsys):
    js = tmp_path / "r.json"
    rc, lines, out = call(["lammps", "--n-particles=32", "--equilibrate-strain=0.05",
                           "--produce-strain=0.2", "--n-blocks=2", "--stiffness=1e4",
                           "--no-progress", f"--json={js}", *extra], capsys)
    assert rc == 1 and len(lines) == 1 and "failed" in lines[0] and why in lines[0], lines
    doc = json.loads(js.read_text())
    assert _assert_document(doc) == "failed" and why in doc["reason"]


# ------------------------------------------------------------- signals --
def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            if ppid == pid:
                out.append(int(d))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _interactive_signals() -> None:
    """The child as started from an interactive shell (a test run in the background ignores
    SIGINT, and an ignored SIGINT stays ignored in the child)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_stops_lmp_and_removes_its_temporary_folder(sig, tmp_path):
    """`hybridshear lammps` on SIGTERM left `lmp` running and its temporary folder behind; on
    SIGINT the folder.  Now both: one line, exit 128 + signal, no child, no folder."""
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-m", "hybridshear", "lammps", "--n-particles=500",
                             "--equilibrate-strain=0", "--produce-strain=200", "--n-blocks=2",
                             "--stiffness=1e5", "--no-progress"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_interactive_signals)
    try:
        deadline = time.monotonic() + 120
        kids = []
        while time.monotonic() < deadline:
            folders = list(tmp_path.glob("hybridshear-lammps-*"))
            kids = _children(proc.pid)
            if folders and kids and any((f / "usf.log").exists() for f in folders):
                break
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)
        assert kids, "lmp never started"
        time.sleep(1.0)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0], err
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)], "lmp outlived hybridshear"
    assert not list(tmp_path.glob("hybridshear-lammps-*")), "temporary folder left behind"
