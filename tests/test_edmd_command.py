"""``hybridshear edmd`` / ``demo`` from the command line: errors, outputs, kill and resume."""
import json
import math
import re
import os
import signal
import subprocess
import sys
import time

import pytest

from hybridshear.io.checkpoint import load_checkpoint
from hybridshear.io.result import read_result

SMALL = ["--phi", "0.45", "--e-n", "0.9", "--n-particles", "108", "--equilibrate", "20",
         "--produce", "60", "--n-blocks", "4", "--quiet"]


def _run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "hybridshear", *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize("flags,name", [
    (["--phi", "0.7"], "phi"), (["--phi", "abc"], "phi"), (["--e-n", "0"], "e_n"),
    (["--e-t", "-2"], "e_t"), (["--inertia", "0.3"], "inertia"), (["--n-particles", "400"],
                                                                   "n_particles"),
    (["--produce", "-1"], "produce"), (["--shear-rate", "nan"], "shear_rate"),
    (["--collapse-guard", "maybe"], "collapse_guard"), (["--frame-every", "0"], "frame_every"),
])
def test_bad_input_one_line_exit_2(flags, name):
    r = _run("edmd", *flags)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in r.stderr


def test_missing_and_corrupt_checkpoint(tmp_path):
    r = _run("edmd", "--resume", str(tmp_path / "nope.ck"))
    assert r.returncode == 2 and "nope.ck" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    bad = tmp_path / "bad.ck"
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    r = _run("edmd", "--resume", str(bad))
    assert r.returncode == 2 and "bad.ck" in r.stderr and "Traceback" not in r.stderr


def test_run_writes_result_and_h5md(tmp_path):
    js, h5 = tmp_path / "r.json", tmp_path / "t.h5"
    r = _run("edmd", *SMALL, "--json", str(js), "--h5md", str(h5), "--frame-every", "0.5")
    assert r.returncode == 0, r.stderr
    assert re.search(r"^  T +[0-9.]+ ± [0-9.e-]+  \[", r.stdout, re.M), r.stdout  # Result.summary()
    doc = read_result(js)
    assert doc["method"] == "edmd" and doc["status"] == "ok"
    assert doc["scene"]["phi"] == 0.45 and doc["scene"]["n_particles"] == 108
    from hybridshear.io import open_trajectory
    u, meta = open_trajectory(h5)
    assert len(u.trajectory) == doc["diagnostics"]["frames_written"] > 2
    assert meta.shear_rate == 1.0


def test_kill_and_resume_identical(tmp_path):
    args = ["edmd", "--phi", "0.5", "--e-n", "0.9", "--e-t", "1", "--n-particles", "256",
            "--equilibrate", "50", "--produce", "1500", "--n-blocks", "5", "--quiet"]
    ref = tmp_path / "ref.json"
    r = _run(*args, "--json", str(ref))
    assert r.returncode == 0, r.stderr
    ck, out = tmp_path / "run.ck", tmp_path / "out.json"
    p = subprocess.Popen([sys.executable, "-m", "hybridshear", *args, "--checkpoint", str(ck),
                          "--checkpoint-every", "100", "--json", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while not ck.exists() and time.time() - t0 < 120 and p.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    if p.poll() is not None:
        pytest.skip("run finished before it could be killed (machine too fast for this size)")
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert not out.exists()
    # a SIGKILL during a checkpoint write may leave that writer's temp file (nothing can remove it
    # but a later writer); what must hold is that the checkpoint itself is complete
    load_checkpoint(ck, "edmd")
    r = _run("edmd", "--resume", str(ck), "--json", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    a, b = json.loads(ref.read_text()), json.loads(out.read_text())
    assert a["observables"] == b["observables"]
    assert a["diagnostics"]["time"] == b["diagnostics"]["time"]


@pytest.mark.slow
def test_demo(tmp_path):
    r = _run("demo", "--out", str(tmp_path / "demo"), timeout=900)
    assert r.returncode == 0, r.stderr
    doc = read_result(tmp_path / "demo" / "result.json")
    assert doc["status"] == "ok" and (tmp_path / "demo" / "profiles.png").stat().st_size > 1000


def test_start_from_h5md_frame(tmp_path):
    h5 = tmp_path / "t.h5"
    r = _run("edmd", *SMALL, "--h5md", str(h5), "--frame-every", "1")
    assert r.returncode == 0, r.stderr
    js = tmp_path / "b.json"
    r = _run("edmd", *SMALL, "--start-h5md", str(h5), "--json", str(js))
    assert r.returncode == 0, r.stderr
    assert read_result(js)["diagnostics"]["overlaps"] == 0
    r = _run("edmd", *SMALL, "--phi", "0.3", "--start-h5md", str(h5))
    assert r.returncode == 2 and "does not match" in r.stderr


# ------------------------------------------------------------------------- resume contract --
import numpy as np  # noqa: E402

from hybridshear.cli import main  # noqa: E402
from hybridshear.edmd import Simulation  # noqa: E402
from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from hybridshear.scene import Scene  # noqa: E402

RESUME = dict(phi=0.45, e_n=0.9, n_particles=108, equilibrate=20, produce=60, n_blocks=4, seed=9)
FRAME = 0.5


def _stopped(tmp_path, stop, **kw):
    """A run with a checkpoint, H5MD frames and a JSON path, stopped after ``stop`` pair
    collisions (as an interruption would); returns the checkpoint, trajectory and JSON paths."""
    ck, h5, js = tmp_path / "run.ck", tmp_path / "run.h5", tmp_path / "run.json"
    sim = Simulation(Scene(**{**RESUME, **kw}))
    sim.outputs["json"] = str(js)
    stop = stop(sim.plan) if callable(stop) else stop
    sim.run(checkpoint=ck, checkpoint_every=5, h5md=h5, frame_every=FRAME, progress=False,
            stop_after=stop)
    return ck, h5, js


def _one_line_refusal(capsys, argv, *words):
    t0 = time.perf_counter()
    rc = main(argv)
    took = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    for w in words:
        assert w in err[0], err[0]
    assert took < 10  # refused before any work (a run of this scene takes longer)
    return err[0]


@pytest.fixture
def mid_production(tmp_path):
    """Stopped with 2 of 4 blocks closed, 100 pair collisions into the third."""
    return _stopped(tmp_path, lambda plan: plan.blocks[1] + 100)


@pytest.mark.parametrize("flags,words", [
    (["--n-blocks", "6"], ["n_blocks=6", "production started"]),   # was: endless loop
    (["--n-blocks", "2"], ["n_blocks=2", "production started"]),   # was: ok with half the run
    (["--produce", "30"], ["produce=30", "are done", "allowed produce >="]),  # was: endless loop
    (["--equilibrate", "10"], ["equilibrate=10", "production"]),
    (["--frame-every", "0.25"], ["frame_every=0.25", "allowed 0.5"]),  # was: ValueError traceback
    (["--frame-every", "1"], ["frame_every=1", "allowed 0.5"]),        # was: no frames, silently
    (["--phi", "0.5"], ["phi"]),
])
def test_resume_refuses_what_it_cannot_honour(mid_production, capsys, flags, words):
    ck, h5, js = mid_production
    before = ck.read_bytes()
    _one_line_refusal(capsys, ["edmd", "--resume", str(ck), "--quiet", *flags], *words)
    assert not js.exists() and ck.read_bytes() == before


def test_resume_refuses_scene_file_and_other_h5md(mid_production, tmp_path, capsys):
    ck, h5, js = mid_production
    toml = tmp_path / "other.toml"
    toml.write_text("phi = 0.3\n")
    _one_line_refusal(capsys, ["edmd", "--resume", str(ck), "--scene", str(toml)],
                      "--scene", "invalid with --resume")  # was: silently ignored
    _one_line_refusal(capsys, ["edmd", "--resume", str(ck), "--h5md", str(tmp_path / "x.h5")],
                      "--h5md", "continues its trajectory")


def _frames(path):
    import h5py
    with h5py.File(path, "r") as f:
        from hybridshear.io.h5md import particles_group
        part = particles_group(f)
        return {g: part[g]["value"][:] for g in ("position", "velocity", "image")} | {
            "time": part["position/time"][:],
            "le": f["observables/lees_edwards_offset/value"][:]}


def _reference(tmp_path, **kw):
    ref = Simulation(Scene(**{**RESUME, **kw}))
    doc = ref.run(h5md=tmp_path / "ref.h5", frame_every=FRAME, progress=False)
    return doc, _frames(tmp_path / "ref.h5")


def test_readme_resume_line_continues_the_trajectory(mid_production, tmp_path, capsys):
    ck, h5, js = mid_production
    doc, frames = _reference(tmp_path)
    n_before = _frames(h5)["time"].size
    # the README's line: no --h5md, no --frame-every (was: the trajectory stopped here)
    assert main(["edmd", "--resume", str(ck), "--json", str(js), "--quiet"]) == 0
    got = json.loads(js.read_text())
    assert got["observables"] == doc["observables"] and got["errors"] == doc["errors"]
    new = _frames(h5)
    assert new["time"].size == frames["time"].size > n_before
    for k in frames:
        np.testing.assert_array_equal(new[k], frames[k])
    assert got["diagnostics"]["frames_written"] == frames["time"].size


def test_resume_reuses_the_remembered_json(mid_production, capsys):
    ck, h5, js = mid_production
    assert main(["edmd", "--resume", str(ck), "--quiet"]) == 0
    assert read_result(js)["status"] == "ok"


@pytest.mark.parametrize("produce", [50.0, 80.0])
def test_resume_with_other_produce_is_honoured_exactly(mid_production, tmp_path, capsys,
                                                       produce):
    # 51.9 collisions per particle are done: produce 50 (lowered) still ends block 3 later,
    # produce 80 is longer; either way the run produces exactly that much
    ck, h5, js = mid_production
    assert main(["edmd", "--resume", str(ck), "--produce", str(produce), "--quiet"]) == 0
    got = read_result(js)
    assert got["status"] == "ok"
    assert got["cost"]["collisions_per_particle"] == pytest.approx(20 + produce, abs=0.02)
    # the same trajectory as a fresh run of that length: the whole-run observables agree (the
    # block boundaries before the resume differ, so only to rounding)
    ref = Simulation(Scene(**{**RESUME, "produce": produce})).run(progress=False)
    for k in ("T", "pressure", "shear_stress", "collision_rate"):
        assert got["observables"][k] == pytest.approx(ref["observables"][k], rel=1e-9)


def test_resume_during_equilibration_with_other_equilibrate(tmp_path, capsys):
    ck, h5, js = _stopped(tmp_path, 500)  # 9.3 of 20 equilibration collisions per particle
    _one_line_refusal(capsys, ["edmd", "--resume", str(ck), "--equilibrate", "5"],
                      "equilibrate=5", "are done")
    assert main(["edmd", "--resume", str(ck), "--equilibrate", "10", "--n-blocks", "3",
                 "--quiet"]) == 0
    # production not started yet: both are honoured, identically to a fresh run of that scene
    ref = Simulation(Scene(**{**RESUME, "equilibrate": 10, "n_blocks": 3})).run(progress=False)
    got = read_result(js)
    assert got["observables"] == ref["observables"] and got["errors"] == ref["errors"]


def test_checkpoint_of_an_earlier_version(mid_production, tmp_path, capsys):
    """A checkpoint without the remembered outputs (format of a2b938e): with frames written it
    needs --h5md/--frame-every (one line says so); given them, it resumes bit-identically."""
    ck, h5, js = mid_production
    header, arrays = load_checkpoint(ck, "edmd")
    for k in ("outputs", "plan"):
        header.pop(k)
    header.pop("format")
    header.pop("method")
    old = tmp_path / "old.ck"
    save_checkpoint(old, "edmd", header, arrays)
    _one_line_refusal(capsys, ["edmd", "--resume", str(old), "--json", str(js)],
                      "earlier version", "--h5md")
    doc, frames = _reference(tmp_path)
    assert main(["edmd", "--resume", str(old), "--json", str(js), "--h5md", str(h5),
                 "--frame-every", str(FRAME), "--quiet"]) == 0
    assert json.loads(js.read_text())["observables"] == doc["observables"]
    np.testing.assert_array_equal(_frames(h5)["position"], frames["position"])


# ----------------------------------------------------------------- scenes refused or HCS --
@pytest.mark.parametrize("e_t", ["-1", "1"])
def test_sheared_elastic_refused(capsys, e_t):
    _one_line_refusal(capsys, ["edmd", "--e-n", "1", "--e-t", e_t, "--n-particles", "108",
                               "--quiet"], "e_n=1.0", "no steady state")


def test_huge_n_refused_at_once(capsys):
    line = _one_line_refusal(capsys, ["edmd", "--n-particles", "4000000000", "--quiet"],
                             "n_particles=4000000000", "GiB")
    assert "available" in line


def test_hcs_from_the_command_line(tmp_path, capsys):
    # the case that hung in the kernel: γ̇ = 0, e_n = 0.9 without equilibration (N = 108 here)
    js = tmp_path / "hcs.json"
    rc = main(["edmd", "--shear-rate", "0", "--e-n", "0.9", "--phi", "0.3", "--n-particles",
               "108", "--equilibrate", "0", "--produce", "200", "--json", str(js), "--quiet"])
    assert rc == 0
    doc = read_result(js)
    o, e = doc["observables"], doc["errors"]
    assert o["kind"] == "hcs" and doc["status"] == "ok"
    assert math.isfinite(o["cumulant"]) and e["cumulant"] > 0
    assert "cumulant" in capsys.readouterr().out


def test_demo_out_that_is_a_file_is_one_line_exit_2(tmp_path, capsys):
    # it was "hybridshear demo: error: FILE: File exists", exit 1
    from hybridshear.cli import main
    f = tmp_path / "existing.txt"
    f.write_text("x")
    assert main(["demo", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "allowed a folder" in err[0]
