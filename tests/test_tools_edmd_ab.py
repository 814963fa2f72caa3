"""``tools/edmd_ab.py``: bad arguments are one line and exit 2 before any engine is built
(they were tracebacks: ModuleNotFoundError, KeyError, StatisticsError, ZeroDivisionError)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "edmd_ab.py"


@pytest.mark.parametrize("args, words", [
    (["--base", "MISSING", "sheared", "256", "2", "100"], "--base"),
    (["--base", "BASE", "sheared", "256", "0", "100"], "rounds=0"),
    (["--null", "sheared", "256", "2", "0"], "chunk=0"),
    (["--null", "sheared"], "required"),
])
def test_bad_arguments_are_one_line(args, words, tmp_path):
    (tmp_path / "hybridshear_base").mkdir()
    (tmp_path / "hybridshear_base" / "__init__.py").write_text("")
    args = [a.replace("MISSING", str(tmp_path / "no")).replace("BASE", str(tmp_path))
            for a in args]
    env = dict(os.environ, PYTHONPATH=str(TOOL.parents[1]))
    r = subprocess.run([sys.executable, str(TOOL), *args], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode == 2, r.stderr
    err = r.stderr.strip().splitlines()
    assert words in err[-1] and "allowed" in err[-1] and "Traceback" not in r.stderr


def test_help_shows_how_to_make_the_old_version():
    # docs/howto.md sends the reader to --help, which listed bare argument names
    r = subprocess.run([sys.executable, str(TOOL), "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "git archive main hybridshear" in r.stdout
    assert "hybridshear_base" in r.stdout and "collisions per stretch" in r.stdout
