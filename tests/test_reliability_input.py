"""Bad input, fuzzed: every invalid scene value or combination, over the Scene classes and the
command line (``edmd``, ``dsmc``, ``lammps``, ``ladder``, ``theory``, ``analyze``), exits with code 2
and one stderr line naming the parameter and its allowed range, never a traceback; valid extremes
run; corrupt, truncated or foreign checkpoints, H5MD and TOML files are refused naming the file.

The CLI is called in-process (``hybridshear.cli.main``) for speed; a few subprocess checks make
sure nothing differs when it runs as a program.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hybridshear.cli import main
from hybridshear.dsmc.scene import DSMCScene
from hybridshear.edmd.scene import EDMDScene
from hybridshear.lammps.command import EDMD_ONLY as LAMMPS_EDMD_ONLY
from hybridshear.lammps.scene import LammpsScene
from hybridshear.scene import Scene, SceneError
from hybridshear.theory.command import TheoryScene

#: examples per fuzzed test (HYBRIDSHEAR_FUZZ_EXAMPLES=500 for a long fuzzing session)
FUZZ = settings(max_examples=int(os.environ.get("HYBRIDSHEAR_FUZZ_EXAMPLES", 25)), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

#: flags of each command that are scene fields (validated by that command's scene class)
COMMANDS = {
    "edmd": (Scene, [f.name for f in dataclasses.fields(Scene)]),
    "dsmc": (DSMCScene, ["phi", "e_n", "n_particles", "shear_rate", "seed", "equilibrate",
                         "produce", "n_blocks", "drive", "dt", "lambda_start", "lambda_window",
                         "lambda_end", "n_replicas", "max_collisions"]),
    "lammps": (LammpsScene, [f.name for f in dataclasses.fields(LammpsScene)
                             if f.name not in LAMMPS_EDMD_ONLY]),
    "ladder": (LammpsScene, [f.name for f in dataclasses.fields(LammpsScene)
                             if f.name != "stiffness"]),
    "theory eta": (TheoryScene, ["e_n", "phi", "drive"]),
    "theory thresholds": (TheoryScene, ["e_n", "drive"]),
    "theory usf": (TheoryScene, ["e_n", "phi", "closure"]),
}


def _field(cls, name):
    return next(f for f in dataclasses.fields(cls) if f.name == name)


def _not_a_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return True
    return False


_text = st.text(st.characters(blacklist_categories=("Cs", "Cc")), min_size=0, max_size=12)


@st.composite
def invalid_value(draw, f: dataclasses.Field) -> str:
    """A command-line string that field ``f`` must refuse."""
    m = f.metadata
    if m.get("choices"):
        return draw(_text.filter(lambda s: s not in m["choices"]))
    opts = [st.sampled_from(["nan", "NaN", "inf", "-inf", "+Infinity", "", " ", "1,5", "0x10",
                             "1e400", "--", "None", "True"]),
            _text.filter(_not_a_number)]
    lo, hi = m.get("lo"), m.get("hi")
    if m["kind"] is int:
        if lo is not None:
            opts.append(st.integers(max_value=lo if m["lo_open"] else lo - 1).map(str))
        if hi is not None:
            opts.append(st.integers(min_value=hi if m["hi_open"] else hi + 1).map(str))
        opts.append(st.floats(-1e6, 1e6).filter(lambda x: not x.is_integer()).map(repr))
    else:
        if lo is not None:
            opts.append(st.floats(max_value=lo, exclude_max=not m["lo_open"], min_value=-1e300)
                        .map(repr))
        if hi is not None:
            opts.append(st.floats(min_value=hi, exclude_min=not m["hi_open"], max_value=1e300)
                        .map(repr))
    return draw(st.one_of(*opts))


def call(argv: list[str], capsys) -> tuple[int, list[str], str]:
    """Run the CLI in-process; return (exit code, stderr lines, stdout)."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, err.strip().splitlines(), out


def assert_refused(rc, lines, *names):
    assert rc == 2, (rc, lines)
    assert len(lines) == 1, lines
    assert "Traceback" not in lines[0]
    for name in names:
        assert name in lines[0], (name, lines)


# ------------------------------------------------------------------------------ Scene classes --
_any_value = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                       st.floats(allow_nan=True, allow_infinity=True), _text,
                       st.lists(st.integers(), max_size=2), st.binary(max_size=4))


@pytest.mark.parametrize("cls", [Scene, DSMCScene, LammpsScene, TheoryScene])
@FUZZ
@given(data=st.data())
def test_scene_accepts_in_range_or_refuses_naming_field(cls, data):
    """Any value of any field: either the scene is built with every field inside its range, or
    SceneError names that field (a cross-field check may name another one) in one line."""
    names = [f.name for f in dataclasses.fields(cls)]
    name = data.draw(st.sampled_from(names))
    value = data.draw(_any_value)
    try:
        sc = cls(**{name: value})
    except SceneError as exc:
        msg = str(exc)
        assert "\n" not in msg and ("allowed" in msg or "nearest valid values" in msg)
        assert any(n in msg for n in names), msg
        return
    v = getattr(sc, name)
    f = _field(cls, name)
    m = f.metadata
    assert isinstance(v, m["kind"]) and not isinstance(v, bool)
    if m["kind"] is float:
        assert math.isfinite(v)
    if m.get("choices"):
        assert v in m["choices"]
    if m.get("lo") is not None:
        assert v > m["lo"] if m["lo_open"] else v >= m["lo"]
    if m.get("hi") is not None:
        assert v < m["hi"] if m["hi_open"] else v <= m["hi"]


def test_phi_at_or_above_random_close_packing_refused():
    for cls in (Scene, DSMCScene, LammpsScene, TheoryScene):
        for phi in (0.64, 0.6400001, 0.7, 1.0, 74.0):
            with pytest.raises(SceneError, match=r"phi=.*0\.64"):
                cls(phi=phi)


# ------------------------------------------------------------------------------- command line --
@pytest.mark.parametrize("command", list(COMMANDS))
@FUZZ
@given(data=st.data())
def test_cli_invalid_value_exit_2_one_line(command, data, capsys):
    cls, names = COMMANDS[command]
    name = data.draw(st.sampled_from(names))
    value = data.draw(invalid_value(_field(cls, name)))
    flag = "--" + name.replace("_", "-")
    rc, lines, _ = call(command.split() + [f"{flag}={value}"], capsys)
    assert_refused(rc, lines, name)
    assert "allowed" in lines[0]


@pytest.mark.parametrize("argv,names", [
    # run lengths
    (["edmd", "--produce=-1"], ["produce"]), (["edmd", "--equilibrate=-1e-9"], ["equilibrate"]),
    (["edmd", "--produce=0"], ["produce"]), (["edmd", "--produce=0.01"], ["produce", "n_blocks"]),
    (["dsmc", "--produce=-3"], ["produce"]), (["lammps", "--produce-strain=-1"], ["produce"]),
    (["lammps", "--equilibrate-strain=nan"], ["equilibrate_strain"]),
    (["edmd", "--checkpoint-every=-5"], ["checkpoint_every"]),
    (["edmd", "--frame-every=nan", "--h5md=x.h5"], ["frame_every"]),
    (["edmd", "--h5md=/tmp/never-written.h5"], ["frame_every"]),
    # combinations
    (["edmd", "--n-particles=400"], ["n_particles", "256", "500"]),
    (["edmd", "--phi=0.63", "--n-particles=32"], ["n_particles", "phi"]),
    (["dsmc", "--e-n=0.9", "--lambda-window=0.5"], ["lambda_window"]),
    (["lammps", "--shear-rate=0"], ["shear_rate"]), (["lammps", "--inertia=0.2"], ["inertia"]),
    (["theory", "usf", "--e-n=1"], ["e_n"]), (["theory", "usf", "--phi=0"], ["phi"]),
    # unknown method / drive / guard
    (["dsmc", "--drive=antidrug"], ["drive"]), (["theory", "eta", "--drive=none"], ["drive"]),
    (["edmd", "--collapse-guard=magic"], ["collapse_guard"]),
    (["theory", "usf", "--closure=grad2"], ["closure"]),
    (["nosuchmethod"], ["nosuchmethod"]), (["theory", "nope"], ["nope"]),
    (["bench", "nope"], ["nope"]),
    # other flags
    (["lammps", "--mpi=0"], ["mpi"]), (["lammps", "--dump-strain=nan"], ["dump-strain"]),
    (["ladder", "--stiffness=1e3,abc"], ["stiffness"]), (["ladder", "--stiffness=0.5"], ["stiffness"]),
    (["ladder", "--fit-points=0"], ["fit-points"]),
    (["edmd", "--start-frame=x", "--start-h5md=y.h5"], ["start-frame"]),
])
def test_cli_invalid_combinations(argv, names, capsys):
    rc, lines, _ = call(argv, capsys)
    assert_refused(rc, lines, *names)


@pytest.fixture(scope="module")
def small_h5md(tmp_path_factory):
    d = tmp_path_factory.mktemp("traj")
    h5 = d / "t.h5"
    rc = main(["edmd", "--phi=0.45", "--n-particles=108", "--equilibrate=20", "--produce=60",
               "--n-blocks=4", "--quiet", f"--h5md={h5}", "--frame-every=0.25"])
    assert rc == 0
    return h5


_ANALYZE_FLAGS = {
    "--cutoff": st.one_of(st.sampled_from(["nan", "inf", "-inf", "0", "-1", "x"]),
                          st.floats(max_value=0).map(repr)),
    "--isf-multiples": st.one_of(st.sampled_from(["0", "-1", "1,x", "", "nan", "1.5"]),
                                 st.integers(max_value=0).map(str)),
    "--bins": st.one_of(st.sampled_from(["0", "x", "1.5"]), st.integers(max_value=0).map(str)),
    "--n-blocks": st.one_of(st.sampled_from(["1", "0", "x", "10000"]),
                            st.integers(max_value=1).map(str)),
    "--step": st.one_of(st.sampled_from(["0", "x"]), st.integers(max_value=0).map(str)),
    "--order-frames": st.one_of(st.sampled_from(["0", "x"]), st.integers(max_value=0).map(str)),
    "--fit-range": st.sampled_from(["nan,1", "3,1", "1", "a,b", "1,inf", "-1,2", "1,1"]),
    "--dt": st.sampled_from(["nan", "-1", "0", "inf", "x"]),
    "--shear-rate": st.sampled_from(["nan", "-inf", "inf", "x"]),
    "--what": st.sampled_from(["foo", "msd,foo", ",", "MSD"]),
}


@FUZZ
@given(data=st.data())
def test_analyze_invalid_flags(small_h5md, data, capsys):
    flag = data.draw(st.sampled_from(sorted(_ANALYZE_FLAGS)))
    value = data.draw(_ANALYZE_FLAGS[flag])
    rc, lines, _ = call(["analyze", str(small_h5md), f"{flag}={value}", "--quiet"], capsys)
    if rc == 0:  # the H5MD file carries its own dt and shear rate: these flags may be ignored
        assert flag in ("--dt", "--shear-rate"), (flag, value)
        return
    assert_refused(rc, lines)
    name = flag.lstrip("-")
    assert any(n in lines[0] for n in (name, name.replace("-", "_"), name.split("-")[-1],
                                       "fit window", "frames")), lines


# ----------------------------------------------------------------------- valid extremes run --
TINY = ["--n-particles=108", "--equilibrate=0", "--produce=4", "--n-blocks=2", "--quiet"]


@pytest.mark.parametrize("extra", [
    # (sheared e_n = 1 with e_t = ±1 has no steady state and is refused: test_edmd_command.py)
    ["--e-n=1", "--e-t=0.5", "--phi=0.62"], ["--e-n=1", "--e-t=-1", "--phi=0.62", "--shear-rate=0"],
    ["--e-n=1", "--e-t=1", "--phi=0.62", "--shear-rate=0"],
    ["--e-n=0.5", "--e-t=-1", "--phi=0.62", "--collapse-guard=tc"],
    ["--e-n=0.9", "--e-t=0", "--inertia=0.25", "--phi=0.3"],
    ["--phi=0.001", "--n-particles=32"], ["--shear-rate=1e6"],
    ["--seed=9223372036854775807"],
])
def test_valid_extremes_run(extra, tmp_path, capsys):
    js = tmp_path / "r.json"
    rc, lines, out = call(["edmd", *TINY, *extra, f"--json={js}"], capsys)
    assert rc == 0, lines
    doc = json.loads(js.read_text())
    assert doc["status"] != "failed" and doc["diagnostics"]["overlaps"] == 0
    assert np.isfinite(doc["observables"]["T"])
    # tiny runs from the FCC start keep its order: ok or warning (named checks), never failed
    assert f"status={doc['status']}" in out


def test_valid_extremes_other_methods(tmp_path, capsys):
    rc, lines, out = call(["theory", "eta", "--e-n=1", "--phi=0"], capsys)
    assert rc == 0, lines
    rc, lines, out = call(["theory", "eta", "--e-n=1e-9", "--phi=0.6399"], capsys)
    assert rc == 0, lines
    rc, lines, out = call(["dsmc", "--e-n=1", "--shear-rate=0", "--n-particles=200",
                           "--equilibrate=0", "--produce=2", "--n-blocks=2", "--no-progress",
                           f"--json={tmp_path / 'd.json'}"], capsys)
    assert rc == 0, lines
    assert json.loads((tmp_path / "d.json").read_text())["status"] != "failed"


# ------------------------------------------------------------------------------ bad files --
@pytest.fixture(scope="module")
def good_checkpoint(tmp_path_factory):
    d = tmp_path_factory.mktemp("ck")
    ck = d / "good.ck"
    rc = main(["edmd", "--phi=0.45", "--n-particles=108", "--equilibrate=10", "--produce=20",
               "--n-blocks=2", "--quiet", f"--checkpoint={ck}"])
    assert rc == 0
    return ck.read_bytes()


_serial = iter(range(10**9))


def _refused_naming(argv, path, capsys):
    rc, lines, _ = call(argv, capsys)
    assert_refused(rc, lines, path.name)


@FUZZ
@given(data=st.data())
def test_truncated_or_damaged_checkpoint_refused(good_checkpoint, tmp_path, data, capsys):
    raw = bytearray(good_checkpoint)
    how = data.draw(st.sampled_from(["truncate", "flip", "garbage"]))
    if how == "truncate":
        raw = raw[:data.draw(st.integers(0, len(raw) - 1))]
    elif how == "flip":
        # change bytes anywhere: the zip CRCs and directory catch every change
        for k in data.draw(st.sets(st.integers(0, len(raw) - 1), min_size=1, max_size=4)):
            raw[k] ^= data.draw(st.integers(1, 255))
    else:
        raw = bytearray(data.draw(st.binary(max_size=200)))
    p = tmp_path / f"damaged-{how}.ck"
    p.write_bytes(bytes(raw))
    js = tmp_path / "r.json"
    js.unlink(missing_ok=True)
    rc, lines, _ = call(["edmd", f"--resume={p}", "--quiet", f"--json={js}"], capsys)
    if rc == 0:
        # a change the format ignores (e.g. a zip header's "version made by"): then the resumed
        # result must be exactly that of the intact checkpoint, never silently different
        ref = tmp_path / "ref.ck"
        ref.write_bytes(good_checkpoint)
        jr = tmp_path / "ref.json"
        assert call(["edmd", f"--resume={ref}", "--quiet", f"--json={jr}"], capsys)[0] == 0
        a, b = json.loads(js.read_text()), json.loads(jr.read_text())
        assert a["observables"] == b["observables"] and a["scene"] == b["scene"]
        assert a["diagnostics"]["time"] == b["diagnostics"]["time"]
        return
    assert_refused(rc, lines, p.name)


def test_foreign_checkpoints_refused(tmp_path, good_checkpoint, capsys):
    from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint
    good = tmp_path / "good.ck"
    good.write_bytes(good_checkpoint)
    header, arrays = load_checkpoint(good, "edmd")
    header = {k: v for k, v in header.items() if k not in ("format", "method")}
    cases = {}
    p = tmp_path / "plain.npz"
    np.savez(p, x=np.arange(3))
    cases["plain.npz"] = p
    p = tmp_path / "dsmc.ck"
    save_checkpoint(p, "dsmc", header, arrays)
    cases["dsmc"] = p
    p = tmp_path / "lacks.ck"
    save_checkpoint(p, "edmd", header, {k: v for k, v in arrays.items() if k != "heap"})
    cases["lacks"] = p
    p = tmp_path / "noscene.ck"
    save_checkpoint(p, "edmd", {k: v for k, v in header.items() if k != "scene"}, arrays)
    cases["noscene"] = p
    p = tmp_path / "badscene.ck"
    save_checkpoint(p, "edmd", {**header, "scene": {**header["scene"], "phi": 0.9}}, arrays)
    cases["badscene"] = p
    p = tmp_path / "wrongsize.ck"
    save_checkpoint(p, "edmd", {**header, "scene": {**header["scene"], "n_particles": 256}},
                    arrays)
    cases["wrongsize"] = p
    p = tmp_path / "shortarray.ck"
    save_checkpoint(p, "edmd", header, {**arrays, "heap": arrays["heap"][:-5],
                                        "hkey": arrays["hkey"][:3]})
    cases["shortarray"] = p
    p = tmp_path / "json.ck"
    p.write_text(json.dumps({"format": "hybridshear.checkpoint/1"}))
    cases["json"] = p
    p = tmp_path / "folder.ck"
    p.mkdir()
    cases["folder"] = p
    for key, path in cases.items():
        _refused_naming(["edmd", f"--resume={path}", "--quiet"], path, capsys)
    # a scene change other than the run lengths is refused, naming the file and the parameter
    rc, lines, _ = call(["edmd", f"--resume={good}", "--phi=0.5", "--quiet"], capsys)
    assert_refused(rc, lines, "good.ck", "phi")


@FUZZ
@given(data=st.data())
def test_truncated_or_foreign_h5md_refused(small_h5md, tmp_path, data, capsys):
    import h5py
    raw = small_h5md.read_bytes()
    how = data.draw(st.sampled_from(["truncate", "garbage", "foreign", "partial"]))
    p = tmp_path / f"bad-{how}-{next(_serial)}.h5"
    if how == "truncate":
        p.write_bytes(raw[:data.draw(st.integers(0, len(raw) - 1))])
    elif how == "garbage":
        p.write_bytes(b"\x89HDF\r\n\x1a\n" * data.draw(st.integers(0, 3))
                      + data.draw(st.binary(max_size=300)))
    elif how == "foreign":
        with h5py.File(p, "w") as f:
            f.create_dataset(data.draw(st.sampled_from(["data", "particles/x", "h5md"])),
                             data=np.arange(5.0))
    else:  # a valid file whose last frame lost some datasets (an interrupted writer)
        p.write_bytes(raw)
        with h5py.File(p, "a") as f:
            del f["particles/trajectory/velocity"]
    argv = data.draw(st.sampled_from([["analyze", str(p), "--quiet"],
                                      ["edmd", f"--start-h5md={p}", "--phi=0.45",
                                       "--n-particles=108", "--quiet"]]))
    _refused_naming(argv, p, capsys)


@FUZZ
@given(text=st.one_of(
    st.text(max_size=80),
    st.sampled_from(['phi = nan', 'phi = inf', 'phi = "0.5x"', 'phi = [0.5]', 'phi = {a = 1}',
                     'phi = 1979-05-27', 'phi = true', 'n_particles = 1e400',
                     'n_particles = 99999999999999999999999', 'e_n = -0.0', 'seed = -1',
                     '[scene]\nphi = 0.7', '[scene]\nwhat = 1', 'drive = "bgk"',
                     'phi = 0.5\nphi = 0.4', '\x00', 'method = "dsmc"\nn_particles = 400'])))
def test_bad_toml_refused_naming_file(tmp_path, text, capsys):
    p = tmp_path / "scene.toml"
    p.write_bytes(text.encode())
    try:
        EDMDScene.from_toml(p)  # the scene class of ``hybridshear edmd``
    except SceneError:
        pass
    else:
        assume(False)  # a valid scene: nothing to refuse (it would run)
    _refused_naming(["edmd", f"--scene={p}", "--quiet"], p, capsys)


def test_missing_files_named(tmp_path, capsys):
    for argv, name in ((["edmd", f"--resume={tmp_path / 'no.ck'}"], "no.ck"),
                       (["edmd", f"--scene={tmp_path / 'no.toml'}"], "no.toml"),
                       (["edmd", f"--start-h5md={tmp_path / 'no.h5'}"], "no.h5"),
                       (["analyze", str(tmp_path / "no.h5")], "no.h5"),
                       (["ladder", f"--reference={tmp_path / 'no.json'}",
                         f"--out={tmp_path}"], "no.json")):
        rc, lines, _ = call(argv, capsys)
        assert_refused(rc, lines, name)


def test_unwritable_output_refused_before_running(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    for flag in ("json", "h5md", "checkpoint"):
        extra = ["--frame-every=1"] if flag == "h5md" else []
        rc, lines, out = call(["edmd", *TINY, f"--{flag}={blocker / 'x'}", *extra], capsys)
        assert_refused(rc, lines, flag, "a-file")
        assert "status=" not in out  # refused before the run, not after it


# ------------------------------------------------------------------------- as a program --
@pytest.mark.parametrize("argv,name", [
    (["edmd", "--phi=nan"], "phi"), (["analyze", "/nonexistent/t.h5"], "t.h5"),
])
def test_subprocess_one_line_no_traceback(argv, name):
    r = subprocess.run([sys.executable, "-m", "hybridshear", *argv], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in r.stderr
