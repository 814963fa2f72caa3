"""Failures the command-line fuzz campaign (tools/fuzz.py) found, one test each.

Each test failed before its fix: the case, what happened, and what should happen are in its
docstring.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hybridshear import cli

REPO = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_console_script_starts_light():
    """Ctrl-C in the first seconds of any ``hybridshear …`` printed a KeyboardInterrupt
    traceback: ``import hybridshear`` (run by the console script before ``main``) loaded the
    scene, hence numpy and the EDMD package, outside any handler.  The entry module must load
    nothing heavy, so that ``main`` owns the start-up."""
    code = "import sys, hybridshear.cli; print(sorted(m for m in ('numpy', 'numba', " \
           "'hybridshear.scene') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=_env(), check=True).stdout.strip()
    assert out == "[]"


def test_interrupt_while_commands_load_is_one_line(monkeypatch, capsys):
    """Ctrl-C while ``main`` imports the commands (numpy, Numba: seconds): a traceback; now one
    line and exit 130."""
    def slow_import():
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", slow_import)
    assert cli.main(["theory", "eta"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip() == "hybridshear: interrupted"


def test_scene_still_importable_from_the_package():
    import hybridshear
    from hybridshear import Scene, SceneError  # noqa: F401
    assert hybridshear.Scene(phi=0.3, e_n=0.9).phi == 0.3


def test_sigterm_of_dsmc_is_an_interrupt(tmp_path):
    """``kill -TERM`` of ``hybridshear dsmc`` ended the process by the default action (killed by
    signal 15, no line; the EDMD command alone handled it); SIGTERM now behaves as Ctrl-C for
    every command: one line, exit 143, no result document."""
    argv = ["dsmc", "--phi", "0.1", "--e-n", "0.9", "--n-particles", "2000", "--equilibrate",
            "5", "--produce", "1e6", "--max-collisions", "1e6", "--quiet", "--json", "out.json"]
    script = textwrap.dedent(f"""
        import os, signal, sys, threading
        from hybridshear import cli
        cli.build_parser()  # the commands loaded: the signal lands inside the command
        threading.Timer(3.0, os.kill, (os.getpid(), signal.SIGTERM)).start()
        sys.exit(cli.main({argv!r}))
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       env=_env(), cwd=tmp_path, timeout=120)
    assert "Traceback" not in p.stderr
    assert p.returncode == 143, (p.returncode, p.stderr)
    assert "interrupted" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out.json").exists()


def test_cooling_run_too_short_for_its_blocks_is_refused_before_running(capsys):
    """``edmd --shear-rate 0 --e-n 0.9 --produce 3 --n-blocks 2`` ran the homogeneous cooling
    state and then returned status ``failed`` with exit 1 ("allowed produce >= 4"): an input
    error found after the work.  Now it is refused first, exit 2, naming produce."""
    rc = cli.main(["edmd", "--phi", "0.3", "--e-n", "0.9", "--shear-rate", "0",
                   "--n-particles", "32", "--equilibrate", "0", "--produce", "3",
                   "--n-blocks", "2", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "produce=3 is invalid" in err and "allowed produce >= 4" in err


def test_h5md_start_of_another_box_names_plain_numbers(tmp_path, capsys):
    """``edmd --start-h5md A.h5md`` of another φ: "box (np.float64(3.22), np.float64(3.22), …)
    does not match" — numpy's repr in a user's message; now plain numbers."""
    h5 = tmp_path / "a.h5md"
    assert cli.main(["edmd", "--phi", "0.5", "--n-particles", "32", "--equilibrate", "0",
                     "--produce", "2", "--n-blocks", "2", "--h5md", str(h5), "--frame-every",
                     "0.01", "--quiet"]) == 0
    capsys.readouterr()
    rc = cli.main(["edmd", "--phi", "0.3", "--n-particles", "32", "--equilibrate", "0",
                   "--produce", "2", "--n-blocks", "2", "--start-h5md", str(h5), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "does not match" in err
    assert "np.float64" not in err and "float64" not in err
