"""Output files: atomic replace only for regular files, per-writer temporaries, pre-run path checks.

Each test is a case of issue 15 ("Files and store"); before the fix each failed (see the case
table of the issue's closing note).
"""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hybridshear.cli import main
from hybridshear.io.atomic import atomic_path, clean_stale_temps, write_text_atomic

#: a tiny EDMD run: refusals must come before it, so it is never actually needed to finish
TINY = ["--n-particles", "32", "--phi", "0.3", "--equilibrate", "5", "--produce", "10",
        "--n-blocks", "2", "--quiet"]
THEORY = ["theory", "eta", "--e-n", "0.8", "--phi", "0.3"]


def _temps(folder: Path) -> list[str]:
    return sorted(f for f in os.listdir(folder) if f.endswith(".tmp"))


def _one_line(err: str) -> str:
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# ------------------------------------------------------------------------ special files
def test_fifo_is_written_in_place_not_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[str] = []

    def reader():
        fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # does not wait for a writer
        deadline = time.monotonic() + 10
        buf = b""
        while time.monotonic() < deadline:
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                chunk = None
            if chunk:
                buf += chunk
            elif chunk == b"" and buf:
                break
            time.sleep(0.01)
        os.close(fd)
        got.append(buf.decode())

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    time.sleep(0.1)
    write_text_atomic(fifo, "hello\n")
    t.join(15)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode), "the FIFO was replaced by a regular file"
    assert got == ["hello\n"]
    assert not _temps(tmp_path)


def test_device_is_written_in_place_and_its_error_names_it(tmp_path, capsys):
    """A copy of /dev/full (same device numbers) stands in for it: the real node is not put at
    risk by a writer that would replace it."""
    dev = tmp_path / "full"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 7))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot create a device node here ({exc})")
    rc = main(THEORY + ["--json", str(dev)])
    line = _one_line(capsys.readouterr().err)
    assert stat.S_ISCHR(os.stat(dev).st_mode), "the device node was replaced by a regular file"
    assert rc != 0 and str(dev) in line and "No space left on device" in line
    assert ".tmp" not in line


def test_dev_stdout_is_written_in_place():
    """``--json /dev/stdout`` writes the document to stdout; it does not rename over the link."""
    if not (os.path.islink("/dev/stdout") or stat.S_ISCHR(os.stat("/dev/stdout").st_mode)):
        pytest.skip("this machine's /dev/stdout is a regular file (replaced by an old writer)")
    before = os.readlink("/dev/stdout") if os.path.islink("/dev/stdout") else None
    r = subprocess.run([sys.executable, "-m", "hybridshear", *THEORY, "--json", "/dev/stdout"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout[: r.stdout.rindex("}") + 1])
    assert doc["method"] == "theory"
    after = os.readlink("/dev/stdout") if os.path.islink("/dev/stdout") else None
    assert after == before


def test_dash_means_stdout_for_json(tmp_path, monkeypatch, capsys):
    from hybridshear.analysis.synthetic import sheared_brownian_frames, write_h5md
    traj = tmp_path / "t.h5"
    write_h5md(traj, sheared_brownian_frames(40, 12, box=(5.0, 5.0, 5.0), dt=0.1, seed=1), 1.0)
    monkeypatch.chdir(tmp_path)
    rc = main(["analyze", str(traj), "--what", "profiles", "--json", "-", "--quiet",
               "--n-blocks", "2"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert not (tmp_path / "-").exists(), "--json - wrote a file named '-'"
    doc = json.loads(out.out)  # the document alone: the summary line went to stderr
    assert doc["schema"] == "hybridshear.result/1" and "frames=" in out.err


# ------------------------------------------------------------------------ temporaries
def test_two_writers_of_one_path_do_not_delete_each_others_temporary(tmp_path):
    p = tmp_path / "run.ck"
    with atomic_path(p) as mine:
        mine.write_text("first writer")
        write_text_atomic(p, "second writer")  # finishes while the first is still writing
        assert mine.exists(), "the second writer deleted the first writer's temporary"
    assert p.read_text() == "first writer"
    assert not _temps(tmp_path)


def test_two_processes_checkpointing_to_one_path(tmp_path):
    """Two processes writing one checkpoint path as fast as they can: neither fails."""
    p = tmp_path / "c.ck"
    code = ("import sys\nfrom hybridshear.io.atomic import write_text_atomic\n"
            "for i in range(300):\n    write_text_atomic(sys.argv[1], 'x' * 20000)\n")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(p)], stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    errs = [pr.communicate(timeout=300)[1] for pr in procs]
    assert [pr.returncode for pr in procs] == [0, 0], errs
    assert not _temps(tmp_path)


def test_only_dead_writers_temporaries_are_cleaned(tmp_path):
    from hybridshear.io.atomic import _host
    p = tmp_path / "doc.json"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".doc.json.{_host()}.{dead.pid}.0badcafe.tmp"
    live = tmp_path / f".doc.json.{_host()}.{os.getppid()}.0123abcd.tmp"
    other_host = tmp_path / f".doc.json.elsewhere.{dead.pid}.00000000.tmp"
    for f in (stale, live, other_host):
        f.write_text("partial")
    write_text_atomic(p, "{}")
    assert not stale.exists()
    assert live.exists() and other_host.exists()
    assert clean_stale_temps(p) == []


# ------------------------------------------------------------------------ modes
@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_new_files_follow_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        write_text_atomic(tmp_path / "a.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "a.json").st_mode) == 0o666 & ~mask


def test_a_replaced_file_keeps_its_mode_and_its_symlink(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_text_atomic(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o640


# ------------------------------------------------------------------------ refused before the run
def _edmd(args, capsys):
    t0 = time.perf_counter()
    rc = main(["edmd", *TINY, *args])
    return rc, _one_line(capsys.readouterr().err), time.perf_counter() - t0


def test_json_and_checkpoint_on_one_file_are_refused_before_the_run(tmp_path, capsys):
    x = tmp_path / "x"
    rc, line, _ = _edmd(["--json", str(x), "--checkpoint", str(x)], capsys)
    assert rc == 2 and "--json" in line and "--checkpoint" in line and "same file" in line
    assert not x.exists()


def test_json_into_a_directory_is_refused_before_the_run(tmp_path, capsys):
    rc, line, _ = _edmd(["--json", str(tmp_path)], capsys)
    assert rc == 2 and "is a directory" in line and str(tmp_path) in line


def test_h5md_and_json_through_a_symlink_to_the_same_file(tmp_path, capsys):
    a = tmp_path / "a.h5"
    (tmp_path / "b.json").symlink_to(a)
    rc, line, _ = _edmd(["--h5md", str(a), "--frame-every", "1", "--json",
                         str(tmp_path / "b.json")], capsys)
    assert rc == 2 and "same file" in line


def test_symlink_loop_is_one_line(tmp_path, capsys):
    loop = tmp_path / "loop.json"
    loop.symlink_to(tmp_path / "loop.json")
    rc, line, _ = _edmd(["--json", str(loop)], capsys)
    assert rc == 2 and str(loop) in line and "symlink loop" in line


def test_missing_start_h5md_is_one_line_without_h5py_errno(tmp_path, capsys):
    missing = tmp_path / "nope.h5"
    rc, line, _ = _edmd(["--start-h5md", str(missing)], capsys)
    assert rc == 2 and str(missing) in line and "no such file" in line
    assert "errno" not in line.lower() and "unable to" not in line.lower()


def test_h5md_of_another_scene_is_refused_unless_overwrite(tmp_path, capsys):
    from hybridshear.edmd.scene import EDMDScene
    from hybridshear.io.h5md import H5MDWriter
    import numpy as np
    h5 = tmp_path / "other.h5"
    other = EDMDScene(phi=0.5, n_particles=32, equilibrate=5, produce=10, n_blocks=2)
    with H5MDWriter(h5, 32, (3.0, 3.0, 3.0), 1.0, scene=other.to_dict()) as w:
        z = np.zeros((32, 3))
        w.append(0, 0.0, z, z, z, np.zeros((32, 3), int), 0.0, z)
    size = h5.stat().st_size
    rc, line, _ = _edmd(["--h5md", str(h5), "--frame-every", "5"], capsys)
    assert rc == 2 and "another scene" in line and "phi" in line and "--overwrite" in line
    assert h5.stat().st_size == size
    rc = main(["edmd", *TINY, "--h5md", str(h5), "--frame-every", "5", "--overwrite"])
    assert rc in (0, 1)  # ran (a tiny run may warn)
    from hybridshear.io.trajectory import open_trajectory
    _, meta = open_trajectory(h5)
    assert meta.scene["phi"] == 0.3
    meta.close()
    capsys.readouterr()
    # the same scene again (another run length): no --overwrite needed
    rc = main(["edmd", *TINY[:-3], "--produce", "12", "--n-blocks", "2", "--quiet",
               "--h5md", str(h5), "--frame-every", "5"])
    assert rc in (0, 1), capsys.readouterr().err


def test_a_foreign_file_at_the_h5md_path_is_refused(tmp_path, capsys):
    f = tmp_path / "notes.txt"
    f.write_text("my notes")
    rc, line, _ = _edmd(["--h5md", str(f), "--frame-every", "5"], capsys)
    assert rc == 2 and "not a hybridshear H5MD" in line
    assert f.read_text() == "my notes"


# ------------------------------------------------------------------------ read-only folders
@pytest.fixture()
def readonly(tmp_path):
    """A folder that cannot be written, even by root (immutable), else by mode."""
    d = tmp_path / "ro"
    d.mkdir()
    if os.geteuid() == 0:
        r = subprocess.run(["chattr", "+i", str(d)], capture_output=True)
        if r.returncode != 0:
            pytest.skip("root cannot make a read-only folder here (no chattr)")
        yield d
        subprocess.run(["chattr", "-i", str(d)])
    else:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)


def test_analyze_json_into_a_readonly_folder_fails_before_the_analysis(tmp_path, readonly,
                                                                       monkeypatch, capsys):
    from hybridshear.analysis import command as ac
    from hybridshear.analysis.synthetic import sheared_brownian_frames, write_h5md
    traj = tmp_path / "t.h5"
    write_h5md(traj, sheared_brownian_frames(40, 12, box=(5.0, 5.0, 5.0), dt=0.1, seed=1), 1.0)
    ran = []
    real = ac.run_analysis
    monkeypatch.setattr(ac, "run_analysis", lambda *a, **k: ran.append(1) or real(*a, **k))
    out = readonly / "a.json"
    rc = main(["analyze", str(traj), "--json", str(out), "--quiet"])
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and not ran, "the analysis ran before the output path was checked"
    assert str(out) in line and ".tmp" not in line


def test_table_out_into_a_readonly_folder_names_the_csv(tmp_path, readonly, capsys):
    store = tmp_path / "store"
    store.mkdir()
    out = readonly / "t.csv"
    rc = main(["table", str(store), "-o", str(out)])
    line = _one_line(capsys.readouterr().err)
    assert rc == 2 and str(out) in line and ".tmp" not in line


def test_write_error_names_the_file_not_its_temporary(tmp_path, readonly):
    with pytest.raises(OSError) as ei:
        write_text_atomic(readonly / "x.json", "{}")
    assert ei.value.filename == str(readonly / "x.json")


# ------------------------------------------------ a refused run leaves its outputs as it found them
def _tree(d):
    """(size, mtime_ns) of every file under ``d``."""
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(d.rglob("*")) if p.is_file()}


def test_run_refused_for_its_frame_interval_leaves_no_trajectory(tmp_path, capsys):
    """``edmd … --h5md out.h5md --frame-every 1e-9`` is refused once the run passes 100 frames
    per collision per particle; before, its 101-frame out.h5md (622 kB) stayed on disk.  Now the
    file the refused run made is gone: the folder is as before the command."""
    from hybridshear.cli import main
    before = _tree(tmp_path)
    rc = main(["edmd", "--phi", "0.4", "--e-n", "0.7", "--n-particles", "32", "--equilibrate",
               "0", "--produce", "5", "--n-blocks", "2", "--quiet", "--h5md",
               str(tmp_path / "out.h5md"), "--frame-every", "1e-9"])
    assert rc == 2 and "frame_every=1e-09 is invalid" in capsys.readouterr().err
    assert _tree(tmp_path) == before


def _checkpointed_run(main, ck, h5, phi: str, e_n: str, frame_every: str):
    """A short EDMD run (N 32) that keeps a checkpoint and an H5MD trajectory; returns ``ck``."""
    assert main(["edmd", "--phi", phi, "--e-n", e_n, "--n-particles", "32", "--equilibrate",
                 "0", "--produce", "4", "--n-blocks", "2", "--quiet", "--checkpoint", str(ck),
                 "--checkpoint-every", "1", "--h5md", str(h5), "--frame-every", frame_every]) == 0
    return ck


def test_refused_resume_touches_no_output(tmp_path, capsys):
    """A resume refused for another frame interval or another H5MD path (or a run refused for a
    --json colliding with its checkpoint) creates and touches no file."""
    from hybridshear.cli import main
    ck = _checkpointed_run(main, tmp_path / "a.ck", tmp_path / "a.h5md", "0.4", "0.8", "0.05")
    capsys.readouterr()
    before = _tree(tmp_path)
    for extra in (["--frame-every", "0.1"], ["--h5md", str(tmp_path / "b.h5md")],
                  ["--json", str(ck)], ["--produce", "1"]):
        rc = main(["edmd", "--resume", str(ck), "--quiet", *extra])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1, (extra, err)
        assert _tree(tmp_path) == before, extra


def test_resume_refuses_outputs_on_its_remembered_trajectory(tmp_path, capsys):
    """``--resume run.ck --checkpoint traj.h5md`` (or ``--json traj.h5md``), the trajectory the
    checkpoint remembers: the checkpoint (or the result document) replaced the trajectory, since
    only the flags given were checked against each other.  Now refused, nothing touched."""
    from hybridshear.cli import main
    ck = _checkpointed_run(main, tmp_path / "run.ck", tmp_path / "traj.h5md", "0.4", "0.8", "1")
    capsys.readouterr()
    before = _tree(tmp_path)
    for flag in ("--checkpoint", "--json"):
        rc = main(["edmd", "--resume", str(ck), "--quiet", flag, str(tmp_path / "traj.h5md")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "trajectory of --resume" in err[0], err
        assert _tree(tmp_path) == before, flag


def test_resume_refused_by_its_trajectory_leaves_it_untouched(tmp_path, capsys):
    """Seed 2027, case 1573: a run with --h5md interrupted, then ``--resume run.ck --tc-time
    1e-6`` (the trajectory's scene has 1e-7): refused, exit 2, but the H5MD file had been opened
    read-write to find that out, and was rewritten.  Now the checks read it read-only first."""
    from hybridshear.cli import main
    ck = _checkpointed_run(main, tmp_path / "run.ck", tmp_path / "traj.h5md", "0.3", "0.7", "0.5")
    capsys.readouterr()
    before = _tree(tmp_path)
    rc = main(["edmd", "--resume", str(ck), "--quiet", "--tc-time", "1e-6"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "tc_time" in err[0], err
    assert _tree(tmp_path) == before


def test_a_checkpoint_that_is_a_device_or_fifo_is_not_called_missing(tmp_path):
    """``--resume /dev/null`` said "checkpoint /dev/null: not found"."""
    from hybridshear.io.checkpoint import CheckpointError, load_checkpoint
    fifo = tmp_path / "ck.fifo"
    os.mkfifo(fifo)
    for p in ("/dev/null", fifo, tmp_path):
        with pytest.raises(CheckpointError, match="is not a regular file; allowed a checkpoint"):
            load_checkpoint(p, "edmd")
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "none.ck", "edmd")
