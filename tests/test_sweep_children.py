"""``hybridshear sweep`` leaves no process behind: nothing of its process group outlives it."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
ROOT = Path(__file__).resolve().parents[1]


def _alive_in_group(pgid: int) -> list[str]:
    """Command lines of the live (not zombie) processes of process group ``pgid``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
                out.append((d / "cmdline").read_bytes().replace(b"\0", b" ").decode()[:120])
        except (OSError, ValueError, IndexError):
            continue
    return out


def test_no_child_outlives_a_sweep(tmp_path):
    """``sweep … --workers 1``: the moment the command has exited, its process group is empty.
    Before, the ``multiprocessing`` resource tracker that the spawn start of the Dask worker
    launched was still running (it ends only when it sees its parent's pipe close), found by
    the fuzz campaign as a process left in the group."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.Popen([sys.executable, "-m", "hybridshear", "sweep", "--store",
                          str(tmp_path / "store"), "--phi", "0.3,0.4", "--e-n", "0.9",
                          "--n-particles", "32", "--equilibrate", "2", "--produce", "10",
                          "--n-blocks", "4", "--workers", "1", "--quiet"],
                         cwd=tmp_path, env=env, start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, err = p.communicate(timeout=300)
        left = _alive_in_group(p.pid)
    finally:
        if _alive_in_group(p.pid):
            os.killpg(p.pid, 9)
    assert p.returncode == 0, err
    assert left == []
