"""``hybridshear sweep`` leaves no process behind: nothing it started outlives the command."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

pytest.importorskip("distributed")


def _live_children() -> list[str]:
    """Command lines of this process's live (not zombie) children."""
    me, out = os.getpid(), []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == me and fields[0] not in ("Z", "X"):
                out.append((d / "cmdline").read_bytes().replace(b"\0", b" ").decode()[:120])
        except (OSError, ValueError, IndexError):
            continue
    return out


def test_no_child_outlives_a_sweep(tmp_path, monkeypatch, capsys):
    """``sweep … --workers 1``: when the command returns, no process it started is alive.
    Before, the ``multiprocessing`` resource tracker that the spawn start of the Dask worker
    launched kept running (it ends only when its parent's end of a pipe closes, i.e. after the
    process exits), found by the fuzz campaign as a process left in the command's group."""
    from hybridshear.cli import main
    monkeypatch.chdir(tmp_path)
    rc = main(["sweep", "--store", "store", "--phi", "0.3,0.4", "--e-n", "0.9", "--n-particles",
               "32", "--equilibrate", "2", "--produce", "10", "--n-blocks", "4", "--workers",
               "1", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    assert _live_children() == []


def test_stopping_the_resource_tracker_never_waits_for_ever():
    """The full fast suite hung in ``reap_children``: the standard library's
    ``ResourceTracker._stop`` waits for the tracker to end, and it cannot while another child of
    the process (a worker of an earlier test's cluster) holds its pipe.  The stop is now
    bounded: a tracker that does not end is left to end with its last holder."""
    import subprocess
    import sys
    import threading
    import time

    from hybridshear.sweep.runner import _stop_resource_tracker

    class Tracker:  # the attributes of multiprocessing.resource_tracker.ResourceTracker
        _lock = threading.Lock()

    r, w = os.pipe()
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        t = Tracker()
        t._fd, t._pid = w, child.pid
        t0 = time.monotonic()
        _stop_resource_tracker(t, grace=0.5)
        assert time.monotonic() - t0 < 5.0
        assert t._fd is None and t._pid is None
        assert os.read(r, 1) == b""  # our end of the pipe is closed
    finally:
        child.kill()
        child.wait()
        os.close(r)


def _blocked(pid: int) -> int:
    """The blocked-signal mask of a process (``SigBlk`` of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigBlk:"):
            return int(line.split()[1], 16)
    raise AssertionError("no SigBlk line")


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_cluster_workers_never_see_the_terminal_sigint():
    """Ctrl-C at a terminal reaches the whole process group: a Dask worker still importing
    printed its own KeyboardInterrupt traceback beside 'hybridshear sweep: interrupted' (seen with
    SIGINT to the group 4.5–5.5 s after the start).  The workers of ``local_cluster`` start with
    SIGINT blocked; the command's main thread does not (it handles the interrupt)."""
    import signal

    from distributed import Client

    from hybridshear.sweep.runner import local_cluster
    sigint = 1 << (signal.SIGINT - 1)
    before = _blocked(os.getpid())
    cluster = local_cluster(1)
    try:
        with Client(cluster) as client:
            pids = list(client.run(os.getpid).values())
        assert pids and all(_blocked(p) & sigint for p in pids)
        main_mask = signal.pthread_sigmask(signal.SIG_BLOCK, set())
        assert signal.SIGINT not in main_mask
        assert _blocked(os.getpid()) == before
    finally:
        cluster.close()
