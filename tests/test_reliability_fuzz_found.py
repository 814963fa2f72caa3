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
    argv = ["dsmc", "--phi", "0.1", "--e-n", "0.9", "--n-particles", "200000", "--equilibrate",
            "5", "--produce", "1e6", "--max-collisions", "1e9", "--quiet", "--json",
            "out.json"]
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


def test_dsmc_with_a_collision_cap_below_one_block_of_samples(tmp_path, capsys):
    """``dsmc --drive antidrag --max-collisions 10 --lambda-start 2`` (the cap ends the run
    before the velocity distribution is sampled): ZeroDivisionError "Weights sum to zero" from
    the replica-weighted marginal; now the run ends with a document."""
    out = tmp_path / "r.json"
    rc = cli.main(["dsmc", "--phi", "0.3", "--e-n", "0.5", "--n-particles", "333", "--drive",
                   "antidrag", "--equilibrate", "0", "--produce", "5", "--n-blocks", "2",
                   "--max-collisions", "10", "--quiet", "--json", str(out)])
    assert rc in (0, 1)
    assert out.is_file()


def test_dsmc_json_to_stdout_is_the_document_alone(capsys):
    """``dsmc --json -``: stdout is the document, the summary on stderr, and no "wrote -"."""
    import json
    rc = cli.main(["dsmc", "--phi", "0.3", "--e-n", "0.5", "--n-particles", "333", "--drive",
                   "antidrag", "--equilibrate", "0", "--produce", "5", "--n-blocks", "2",
                   "--max-collisions", "10", "--quiet", "--json", "-"])
    out, err = capsys.readouterr()
    assert rc in (0, 1) and json.loads(out)["schema"] == "hybridshear.result/1"
    assert "wrote -" not in err


def test_damaged_h5md_is_one_line_for_analyze_and_start(tmp_path, monkeypatch, capsys):
    """``analyze bad.h5md`` of an H5MD file with flipped bits (campaign seed 3, case 167): h5py
    raised RuntimeError ("Unable to synchronously check link existence (unknown symbol table
    entry cache type)") from the group lookup, a traceback; ``edmd --start-h5md`` and an
    ``--h5md`` target caught only OSError/KeyError/ValueError too.  The same error from the same
    call (h5py's ``Group.__contains__``) is now one line naming the file, exit 2."""
    import h5py
    h5 = tmp_path / "a.h5md"
    assert cli.main(["edmd", "--phi", "0.5", "--n-particles", "32", "--equilibrate", "0",
                     "--produce", "2", "--n-blocks", "2", "--h5md", str(h5), "--frame-every",
                     "0.02", "--quiet"]) == 0
    capsys.readouterr()

    def damaged(self, name):
        raise RuntimeError("Unable to synchronously check link existence (unknown symbol table "
                           "entry cache type)")
    monkeypatch.setattr(h5py.Group, "__contains__", damaged)
    base = ["--phi", "0.5", "--n-particles", "32", "--equilibrate", "0", "--produce", "2",
            "--n-blocks", "2", "--quiet"]
    for argv in (["analyze", str(h5), "--what", "msd", "--quiet"],
                 ["edmd", *base, "--start-h5md", str(h5)]):
        rc = cli.main(argv)  # before: RuntimeError raised out of main
        err = capsys.readouterr().err
        assert rc == 2, (argv[0], err)
        assert str(h5) in err and len(err.strip().splitlines()) == 1


def test_store_document_of_nul_bytes_is_named_not_a_traceback(tmp_path, capsys):
    """``table STORE`` with a document ``\\x00{]garbage``: json guesses UTF-16-BE from the NUL
    and raises LookupError (not a JSONDecodeError): a traceback; now the document is named as
    unreadable."""
    store = tmp_path / "store"
    store.mkdir()
    (store / "0123456789abcdef.json").write_bytes(b"\x00{]garbage")
    rc = cli.main(["table", str(store)])
    err = capsys.readouterr().err
    assert rc in (0, 2)
    assert "0123456789abcdef.json" in err


@pytest.mark.parametrize("text", ["null", "42", "[1]", '{"schema": "hybridshear.plan_model/1"}',
                                  "shipped-with-edmd-null"])
@pytest.mark.parametrize("command", ["plan", "run"])
def test_plan_model_file_without_a_model_is_refused(tmp_path, capsys, text, command):
    """``plan --model M`` / ``run --model M`` where M is valid JSON but not a model (null, a
    number, a list, a bare schema line, the shipped model with an entry nulled):
    AttributeError / KeyError / TypeError tracebacks; now one line naming the model, exit 2."""
    import json
    from hybridshear.planner.model import MODEL_PATH
    m = tmp_path / "model.json"
    if text == "shipped-with-edmd-null":
        doc = json.loads(Path(MODEL_PATH).read_text())
        doc["edmd"] = None
        text = json.dumps(doc)
    m.write_text(text)
    argv = [command, "--phi", "0.5", "--e-n", "0.9", "--observable", "T", "--model", str(m)]
    rc = cli.main(argv + (["--dry-run"] if command == "run" else []))
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "model" in err and "invalid" in err


def test_analyze_document_carries_the_checks_verdict(tmp_path, capsys):
    """``analyze A.h5md --json out.json`` of a barely melted FCC start (Q6 = 0.30 against the
    random-state bound 0.12 for N = 32): the document said ``status: ok`` with no checks, which
    the package's own checks reject (ordering_Q6, profile_linearity).  Now it is judged like
    every result: its status is the checks' verdict, and a warning is named on stderr."""
    import json
    from hybridshear import methods
    from hybridshear.checks import judge
    h5 = tmp_path / "a.h5md"
    assert cli.main(["edmd", "--phi", "0.5", "--n-particles", "32", "--equilibrate", "0",
                     "--produce", "40", "--n-blocks", "4", "--h5md", str(h5), "--frame-every",
                     "0.02", "--quiet"]) == 0
    out = tmp_path / "an.json"
    capsys.readouterr()
    assert cli.main(["analyze", str(h5), "--quiet", "--json", str(out)]) == 0
    err = capsys.readouterr().err
    doc = json.loads(out.read_text())
    checks, verdict = judge(doc, groups=methods.get(doc["method"]).checks)
    assert verdict == "warning"  # the state is ordered: the checks must say so …
    assert doc["status"] == verdict and doc["checks"]  # … and the document with them
    assert "warning: failed checks" in err


def test_sigterm_handler_is_restored_after_main(capsys):
    """``main`` called in-process (a test, a notebook, the fuzz harness's warm-up) left its SIGTERM
    handler installed: the caller's SIGTERM raised an interrupt ever after (the harness could
    not be stopped by ``kill``).  It is the caller's again when ``main`` returns."""
    before = signal.getsignal(signal.SIGTERM)
    assert cli.main(["theory", "eta"]) == 0
    capsys.readouterr()
    assert signal.getsignal(signal.SIGTERM) is before


def test_dsmc_tiny_time_step_still_answers_ctrl_c():
    """``dsmc --dt 1e-9`` then Ctrl-C: the kernel ran half a collision per particle (5e8 steps)
    in one call, so SIGINT waited for ever (killed at 60 s by the campaign); a call is now capped
    so that the run returns to Python about once a second.  The signal 8 s after the parser may
    also land while Numba loads the cached kernels, inside llvmlite's ctypes callbacks, where it
    was lost (campaign seed 2026, case 2884; an xfail until the interrupt was delivered again)."""
    script = textwrap.dedent("""
        import os, signal, sys, threading, time
        from hybridshear import cli
        cli.build_parser()
        threading.Timer(8.0, os.kill, (os.getpid(), signal.SIGINT)).start()
        t0 = time.monotonic()
        rc = cli.main(["dsmc", "--phi", "0.1", "--e-n", "0.7", "--n-particles", "333",
                       "--drive", "none", "--equilibrate", "0", "--produce", "0.5", "--dt",
                       "1e-9", "--quiet"])
        print(rc, time.monotonic() - t0)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       env=_env(), timeout=300, preexec_fn=_interactive_signals)
    rc, took = p.stdout.split()
    assert int(rc) == 130 and "interrupted" in p.stderr
    assert float(took) < 8.0 + 30.0  # the signal acted within seconds, not never


def test_dsmc_kernel_call_is_bounded():
    """The same case by construction: a kernel call of the replica does at most ~5e7
    particle-steps whatever dt (0.5/dt steps of 333 particles at dt = 1e-9 was 1.7e11)."""
    from hybridshear.dsmc.scene import DSMCScene
    from hybridshear.dsmc.simulation import DSMCReplica
    for dt, n in ((1e-9, 333), (1e-6, 100000), (0.1, 2)):
        s = DSMCScene(phi=0.1, e_n=0.7, n_particles=n, drive="none", equilibrate=0,
                      produce=0.5, dt=dt)
        r = DSMCReplica(s, 0)
        assert r.chunk_steps * n <= 1e8
        assert r.chunk_steps >= 1


def test_frame_interval_far_below_a_collision_is_refused(tmp_path, capsys):
    """``edmd … --h5md out.h5md --frame-every 1e-9``: frames every 1e-9 strain, ~1e8 per
    collision per particle — the run wrote frames until the campaign killed it at 60 s.  Now it
    stops at once with one line naming frame_every, exit 2."""
    rc = cli.main(["edmd", "--phi", "0.4", "--e-n", "0.7", "--n-particles", "32", "--equilibrate",
                   "0", "--produce", "5", "--n-blocks", "2", "--quiet", "--h5md",
                   str(tmp_path / "out.h5md"), "--frame-every", "1e-9"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "frame_every=1e-09 is invalid" in err and len(err.strip().splitlines()) == 1


def test_sweep_without_dask_is_one_line(tmp_path, monkeypatch, capsys):
    """``sweep --store S …`` where ``distributed`` cannot be imported (the optional [dask] extra
    missing; in the campaign, a user who cannot read the site-packages): ModuleNotFoundError
    traceback; now one line naming the extra."""
    import builtins
    real = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name == "distributed" or name.startswith("distributed."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return real(name, *args, **kwargs)
    cli.build_parser()
    monkeypatch.setattr(builtins, "__import__", no_dask)
    rc = cli.main(["sweep", "--store", str(tmp_path / "s"), "--phi", "0.3", "--e-n", "0.9",
                   "--n-particles", "32", "--equilibrate", "0", "--produce", "2", "--n-blocks",
                   "2", "--workers", "1", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "hybridshear[dask]" in err and "Traceback" not in err


def test_checkpoint_with_a_damaged_zip_header_is_refused(tmp_path, monkeypatch):
    """``edmd --resume bad.ck`` of a bit-flipped checkpoint (campaign seed 2026, case 2603):
    zipfile raised NotImplementedError("zip file version 17.3"), a traceback; now the
    checkpoint is named as corrupt."""
    import numpy as np
    from hybridshear.errors import CheckpointError
    from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint
    ck = tmp_path / "c.ck"
    save_checkpoint(ck, "edmd", {"scene": {}}, {"x": np.zeros(3)})

    def damaged(*args, **kwargs):
        raise NotImplementedError("zip file version 17.3")
    monkeypatch.setattr(np, "load", damaged)
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(ck, "edmd")


def test_checkpoint_with_a_damaged_array_header_is_refused(tmp_path):
    """A checkpoint whose zip is intact but one array's .npy header is damaged (unbalanced
    brackets; the hypothesis campaign of test_truncated_or_damaged_checkpoint_refused found it by
    a bit flip): numpy's header parser falls back to ``tokenize`` and raised TokenError, a
    traceback of ``edmd --resume``; now the checkpoint is named as corrupt."""
    import io
    import zipfile

    import numpy as np
    from hybridshear.errors import CheckpointError
    from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint
    good = tmp_path / "good.ck"
    save_checkpoint(good, "edmd", {"scene": {}}, {"x": np.arange(3.0)})
    bad = tmp_path / "bad.ck"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        for name in zin.namelist():
            raw = zin.read(name)
            if name == "a_x.npy":
                n = int.from_bytes(raw[8:10], "little")
                header = raw[10:10 + n].replace(b"(3,)", b"(3,(")
                assert len(header) == n
                raw = raw[:10] + header + raw[10 + n:]
            zout.writestr(name, raw)
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(bad, "edmd")
    assert load_checkpoint(good, "edmd")[1]["x"].tolist() == [0.0, 1.0, 2.0]


def _swallowing_parser(sig: int):
    """A stand-in for the kernels' load: ``sig`` arrives while Python runs a callback called from
    C (as llvmlite's object-cache hooks run while Numba loads a cached kernel), then the start-up
    goes on for 5 s."""
    import ctypes
    import time

    def build():
        def hook():
            os.kill(os.getpid(), sig)
            for _ in range(100000):  # the handler runs here; ctypes can only report its exception
                pass
        ctypes.CFUNCTYPE(None)(hook)()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5.0:
            pass
        return real()
    real = cli.build_parser
    return build


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupt_inside_a_callback_from_c_is_not_lost(monkeypatch, capsys, sig, code):
    """Campaign seed 2026, case 2884: SIGINT 2.5 s into a fresh ``python -m hybridshear dsmc``,
    while Numba loaded its cached kernels: the KeyboardInterrupt was raised inside llvmlite's
    ctypes callback, reported as "ignored" and dropped, and the run went on to the 60 s kill.
    Now the same signal is delivered again once the callback is over: one line, 130/143, within
    about a second (before: the start-up went on, then the command ran, exit 0)."""
    import time
    # as in an interactive shell: a test run started in the background ignores SIGINT, and
    # Python then installs no KeyboardInterrupt handler
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    monkeypatch.setattr(cli, "build_parser", _swallowing_parser(sig))
    hook = sys.unraisablehook
    t0 = time.monotonic()
    rc = cli.main(["theory", "eta", "--phi", "0.3", "--e-n", "0.9"])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    signal.signal(signal.SIGINT, old_int)
    assert rc == code and took < 1.5
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err and "Traceback" not in err
    assert sys.unraisablehook is hook


def _interactive_signals() -> None:
    """A child as started from an interactive shell (a test run in the background ignores
    SIGINT, and an ignored SIGINT stays ignored in the child)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


#: seconds after the interpreter's start-up at which the start-up test signals
START_UP_MOMENTS = (0.0, 0.1, 0.3, 0.6, 1.0, 1.5, 2.2, 3.0, 4.0)


@pytest.mark.parametrize("sig,code,moments", [
    # the default run: each signal at every other moment, the two interleaved (a process start
    # each: the full grid of both doubles the cost); the slow run takes every moment for both
    ("INT", 130, START_UP_MOMENTS[0::2]), ("TERM", 143, START_UP_MOMENTS[1::2]),
    pytest.param("INT", 130, START_UP_MOMENTS, marks=pytest.mark.slow),
    pytest.param("TERM", 143, START_UP_MOMENTS, marks=pytest.mark.slow)])
def test_signal_at_any_moment_of_start_up_is_one_line(sig, code, moments):
    """``python -m hybridshear dsmc …`` signalled at moments spread over its start-up (the
    interpreter's imports, the commands' imports, the scene, the kernels' load, the first
    kernel calls): each time one line, exit 130/143, within about a second.  Before: a
    KeyboardInterrupt traceback while ``hybridshear.cli`` was imported, death by signal 15 for
    SIGTERM before ``main``'s handler, death by SIGINT after the line (a KeyboardInterrupt that
    had left a nested ``PyRun`` during an import), and now and then a lost signal."""
    import time
    argv = [sys.executable, "-m", "hybridshear", "dsmc", "--phi", "0.3", "--e-n", "0.7",
            "--n-particles", "500", "--drive", "none", "--equilibrate", "5", "--produce", "1e6",
            "--max-collisions", "1e6", "--quiet"]
    # the interpreter's own start-up (site-packages' .pth files, before any line of the package)
    # keeps Python's defaults: the moments start after it.  Its slowest of five, doubled: on a
    # loaded machine the mean of three, × 1.5, fell inside it (death by SIGTERM at 0.4–0.5 s)
    t_py = 0.0
    for _ in range(5):
        t0 = time.monotonic()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        t_py = max(t_py, time.monotonic() - t0)
    bad = []
    for delay in (2.0 * t_py + d for d in moments):
        p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=_env(), preexec_fn=_interactive_signals)
        time.sleep(delay)
        p.send_signal(getattr(signal, "SIG" + sig))
        t0 = time.monotonic()
        try:
            _, err = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            bad.append((round(delay, 2), "lost"))
            continue
        took = time.monotonic() - t0
        lines = err.strip().splitlines()
        if p.returncode != code or len(lines) != 1 or "interrupted" not in err or took > 3.0:
            bad.append((round(delay, 2), p.returncode, round(took, 2), lines[-3:]))
    assert not bad


def test_interrupt_while_an_extension_module_initialises(monkeypatch, capsys):
    """Seed 2027, case 1644: SIGINT 2.7 s into ``python -m hybridshear edmd …`` while scipy's
    HiGHS extension module initialised: it reported ``ImportError: initialization failed``
    (caused by the KeyboardInterrupt) and the command ended in a traceback, exit 1.  Now: one
    line, exit 130."""
    def interrupted_import():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise ImportError("initialization failed") from ki
    monkeypatch.setattr(cli, "build_parser", interrupted_import)
    assert cli.main(["theory", "eta"]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "hybridshear: interrupted"


def test_an_import_error_of_its_own_is_not_an_interrupt(monkeypatch):
    def broken():
        raise ImportError("initialization failed")
    monkeypatch.setattr(cli, "build_parser", broken)
    with pytest.raises(ImportError):
        cli.main(["theory", "eta"])


def test_run_theory_below_phi_min_is_one_line(capsys):
    """Seed 2027, case 2429: ``run --method theory --phi -0.1 …``: the φ check built the
    method's scene with e_t, which the theory scene does not have: TypeError traceback.  Now the
    scene's own one-line refusal naming phi, exit 2."""
    rc = cli.main(["run", "--method", "theory", "--phi", "-0.1", "--e-n", "0.01", "--observable",
                   "pressure", "--max-cpu", "20", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "phi" in err[0], err


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_error_after_a_swallowed_interrupt_is_reported_as_the_interrupt(monkeypatch, capsys,
                                                                          sig, code):
    """SIGINT 35 s into ``hybridshear edmd`` on a cold Numba cache: the interrupt was raised inside
    llvmlite's object-cache callback (swallowed, to come again 50 ms later), and Numba, whose
    compiled object was never stored, failed at once with ``RuntimeError: no compiled object
    yet``: a traceback and exit 1.  Now: the interrupt, one line, 130/143."""
    import ctypes
    import time

    from hybridshear.theory import command as tc

    def run_eta(ns):
        def hook():
            os.kill(os.getpid(), sig)
            for _ in range(100000):
                pass
        ctypes.CFUNCTYPE(None)(hook)()
        raise RuntimeError("no compiled object yet for <Library 'predict_all'>")
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    monkeypatch.setattr(tc, "run_eta", run_eta)
    try:
        rc = cli.main(["theory", "eta", "--phi", "0.3", "--e-n", "0.9"])
    finally:
        signal.signal(signal.SIGINT, old_int)
    err = capsys.readouterr().err
    assert rc == code
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err and "Traceback" not in err
    time.sleep(0.1)  # the redelivery was cancelled: no second interrupt arrives
