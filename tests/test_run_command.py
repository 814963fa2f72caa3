"""hybridshear run: the planner's choice (--method auto) or a named method, run, with the plan in the
result document; bad input exits 2 with one line."""
from __future__ import annotations

import json
import math

import dataclasses
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybridshear.cli import main
from hybridshear.io.result import validate_result
from hybridshear.sweep.plan import plan
from hybridshear.sweep.run_command import run_fields
from hybridshear.theory.usf import usf_steady


def call(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err.strip().splitlines()


def _doc(path):
    doc = json.loads(path.read_text())
    validate_result(doc)
    return doc


def test_auto_picks_the_theory_where_it_is_good_enough(tmp_path, capsys):
    js = tmp_path / "r.json"
    rc, out, err = call(["run", "--phi=0.1", "--e-n=0.9", "--observable=T", "--tolerance=0.05",
                         f"--json={js}"], capsys)
    assert rc == 0, err
    doc = _doc(js)
    res = plan(0.1, 0.9, "T", 0.05)
    assert res["choice"]["method"] == "theory" and doc["method"] == "theory"
    p = doc["diagnostics"]["plan"]
    assert p["run_method"] == "theory" and p["asked_method"] == "auto"
    assert p["choice"] == res["choice"]
    # stderr says what was chosen, why, and the estimates
    text = "\n".join(err)
    assert "plan: theory" in text and "why:" in text and "estimated CPU" in text
    assert res["choice"]["reason"] in text
    # γ̇ = d = m = 1: T is θ of the reduced theory (independent call of the solver)
    assert doc["observables"]["T"] == pytest.approx(usf_steady(0.9, 0.1).theta, rel=1e-12)
    assert p["measured"]["value"] == doc["observables"]["T"]


def test_theory_scales_with_the_shear_rate(tmp_path, capsys):
    # dimensional analysis: T ∝ γ̇², stresses ∝ γ̇², rates ∝ γ̇ at fixed φ, e_n
    docs = []
    for a in ("1", "3"):
        js = tmp_path / f"r{a}.json"
        rc, _, err = call(["run", "--method=theory", "--phi=0.2", "--e-n=0.8", "--observable=p",
                           "--tolerance=0.2", f"--shear-rate={a}", f"--json={js}"], capsys)
        assert rc == 0, err
        docs.append(_doc(js)["observables"])
    assert docs[1]["T"] == pytest.approx(9 * docs[0]["T"], rel=1e-12)
    assert docs[1]["pressure"] == pytest.approx(9 * docs[0]["pressure"], rel=1e-12)
    assert docs[1]["nu"] == pytest.approx(3 * docs[0]["nu"], rel=1e-12)


def test_auto_rough_spheres_tiny_edmd_run(tmp_path, capsys):
    js = tmp_path / "r.json"
    rc, out, err = call(["run", "--phi=0.3", "--e-n=0.9", "--e-t=0.5", "--observable=p",
                         "--tolerance=0.3", "--n-particles=108", "--equilibrate=10",
                         "--produce=20", "--n-blocks=4", "--stiffness=1e5", "--no-progress",
                         f"--json={js}"], capsys)
    assert rc == 0, err
    doc = _doc(js)
    p = doc["diagnostics"]["plan"]
    assert doc["method"] == "edmd" == p["run_method"]  # DSMC and theory are smooth only
    assert p["overrides"] == {"n_particles": 108, "equilibrate": 10.0, "produce": 20.0,
                              "n_blocks": 4}
    assert p["settings_used"]["n_particles"] == 108
    assert p["ignored_flags"] == ["stiffness"] and any("ignored --stiffness" in e for e in err)
    sc = doc["scene"]
    assert (sc["n_particles"], sc["e_t"], sc["produce"]) == (108, 0.5, 20.0)
    m = p["measured"]
    assert m["value"] == doc["observables"]["pressure"] and m["standard_error"] > 0
    assert "p = " in out


def test_named_dsmc_uses_the_planner_settings_and_user_flags(tmp_path, capsys):
    js = tmp_path / "r.json"
    rc, _, err = call(["run", "--method=dsmc", "--phi=0.1", "--e-n=0.9", "--observable=eta",
                       "--tolerance=0.1", "--n-particles=300", "--produce=20", "--no-progress",
                       f"--json={js}"], capsys)
    assert rc == 0, err
    doc = _doc(js)
    assert doc["method"] == "dsmc" and doc["scene"]["drive"] == "none"
    planned = next(o for o in [plan(0.1, 0.9, "eta", 0.1)["choice"],
                               *plan(0.1, 0.9, "eta", 0.1)["alternatives"]] if o["method"] == "dsmc")
    assert doc["scene"]["dt"] == planned["settings"]["dt"]
    assert doc["scene"]["equilibrate"] == planned["settings"]["equilibrate"]
    assert doc["scene"]["n_particles"] == 300
    m = doc["diagnostics"]["plan"]["measured"]
    tot = doc["observables"]["stress"]["total"]
    assert m["value"] == pytest.approx(-tot[0][1]) and m["value"] > 0


def test_named_lammps_tiny_run_and_failed_run(tmp_path, capsys):
    base = ["run", "--method=lammps", "--phi=0.5", "--e-n=0.9", "--observable=T",
            "--tolerance=0.1", "--n-particles=32", "--equilibrate-strain=0.1",
            "--produce-strain=0.2", "--n-blocks=2", "--stiffness=1e4", "--no-progress"]
    js = tmp_path / "ok.json"
    rc, _, err = call(base + [f"--json={js}"], capsys)
    assert rc == 0, err
    doc = _doc(js)
    # the tiny soft run finishes; its checks may fail (k = 1e4 overlaps by > 0.01 d): not failed
    assert doc["method"] == "lammps" and doc["status"] in ("ok", "warning")
    assert doc["diagnostics"]["plan"]["settings_used"]["dt_fraction"] == 50.0
    js = tmp_path / "bad.json"
    rc, _, err = call(base + ["--dt-fraction=4", f"--json={js}"], capsys)
    assert rc == 1 and len(err) >= 1 and "failed" in err[-1]
    doc = _doc(js)
    assert doc["status"] == "failed" and "time step" in doc["reason"]
    assert doc["diagnostics"]["plan"]["run_method"] == "lammps"


def test_dry_run_runs_nothing(tmp_path, capsys):
    js = tmp_path / "r.json"
    rc, out, err = call(["run", "--phi=0.5", "--e-n=0.9", "--e-t=0.5", "--observable=T",
                         "--tolerance=0.05", "--dry-run", f"--json={js}"], capsys)
    assert rc == 0 and out.startswith("edmd ") and not js.exists()


def test_json_on_the_model_file_is_refused(tmp_path, capsys):
    """``run --model M --json M``: the result document replaced the model (exit 0)."""
    from hybridshear.planner.model import load_model
    m = tmp_path / "model.json"
    m.write_text(json.dumps(load_model(None)))
    before = m.read_bytes()
    rc, out, err = call(["run", "--method=theory", "--phi=0.3", "--e-n=0.9", "--observable=p",
                         "--tolerance=0.05", f"--model={m}", f"--json={m}"], capsys)
    assert rc == 2 and len(err) == 1 and "--model" in err[0]
    assert m.read_bytes() == before


@pytest.mark.parametrize("argv,names", [
    (["--method=nope"], ["method"]), (["--phi=nan"], ["phi"]), (["--phi=0.7"], ["phi"]),
    (["--phi=-0.1"], ["phi"]), (["--e-n=0"], ["e_n"]), (["--e-t=2"], ["e_t"]),
    (["--tolerance=0"], ["tolerance"]), (["--tolerance=2"], ["tolerance"]),
    (["--tolerance=x"], ["tolerance"]), (["--observable=Q"], ["observable"]),
    (["--method=dsmc", "--e-t=0.5"], ["method", "smooth"]),
    (["--method=theory", "--e-t=0.5"], ["method", "smooth"]),
    (["--method=dsmc", "--observable=D"], ["observable", "D"]),  # D: refused for every method
    (["--method=edmd", "--stiffness=1e5"], ["stiffness", "edmd"]),
    (["--method=edmd", "--phi=1e-5"], ["phi", "0.0001"]),
    (["--method=edmd", "--n-particles=400"], ["n_particles", "500"]),
    (["--method=edmd", "--produce=-1"], ["produce"]),
    (["--method=edmd", "--inertia=1e-300", "--e-t=0.5"], ["inertia", "1e-06"]),
    (["--method=theory", "--e-n=1"], ["e_n"]), (["--method=theory", "--closure=bad"], ["closure"]),
    (["--method=lammps", "--shear-rate=0"], ["shear_rate"]),
    (["--method=dsmc", "--dt=5"], ["dt"]),
    (["--max-cpu=1e-9", "--method=edmd"], ["max_cpu"]), (["--max-cpu=-1"], ["max_cpu"]),
    (["--model=/nonexistent/model.json"], ["model"]),
    (["--json={blocker}/x.json"], ["json", "a-file"]),
])
def test_invalid_input_exit_2_one_line(argv, names, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    argv = [a.format(blocker=blocker) for a in argv]
    base = {"--phi": "--phi=0.3", "--e-n": "--e-n=0.9", "--observable": "--observable=T",
            "--tolerance": "--tolerance=0.1"}
    for a in argv:
        base.pop(a.split("=")[0], None)
    rc, out, err = call(["run", *base.values(), *argv, "--no-progress"], capsys)
    assert rc == 2, (rc, err)
    errors = [e for e in err if "error" in e]
    assert len(errors) == 1 and errors[0] == err[-1] and "Traceback" not in "\n".join(err), err
    for n in names:
        assert n in errors[0], (n, errors)
    assert not out


def test_below_the_edmd_range_auto_goes_to_the_dilute_methods(capsys):
    rc, out, err = call(["run", "--phi=1e-6", "--e-n=0.9", "--observable=T", "--tolerance=0.1",
                         "--dry-run"], capsys)
    assert rc == 0, err
    assert out.split()[0] in ("theory", "dsmc")
    rc, _, err = call(["plan", "--phi=1e-6", "--e-n=0.9", "--observable=D", "--tolerance=0.1"],
                      capsys)  # D is EDMD only (and `run` refuses D for every scene)
    assert rc == 2 and "phi" in err[-1] and "0.0001" in err[-1]
    assert math.isfinite(plan(1e-6, 0.9, "T", 0.1)["choice"]["cpu_s"])


FUZZ = settings(max_examples=int(os.environ.get("HYBRIDSHEAR_FUZZ_EXAMPLES", 25)), deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
_text = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=10)


def _invalid(f: dataclasses.Field) -> st.SearchStrategy[str]:
    m = f.metadata
    if m.get("choices"):
        return _text.filter(lambda s: s not in m["choices"])
    opts = [st.sampled_from(["nan", "inf", "-inf", "", "x", "1,2"])]
    if m.get("lo") is not None:
        opts.append(st.floats(-1e300, m["lo"], exclude_max=not m["lo_open"]).map(repr)
                    if m["kind"] is float else
                    st.integers(max_value=m["lo"] - 1 + int(m["lo_open"])).map(str))
    if m.get("hi") is not None:
        opts.append(st.floats(m["hi"], 1e300, exclude_min=not m["hi_open"]).map(repr)
                    if m["kind"] is float else
                    st.integers(min_value=m["hi"] + 1 - int(m["hi_open"])).map(str))
    return st.one_of(*opts)


@FUZZ
@given(data=st.data())
def test_fuzzed_bad_run_flag_exit_2_one_line(data, capsys):
    """Any run flag with a bad value is refused, whichever method the planner picks."""
    fields = run_fields()
    name = data.draw(st.sampled_from(sorted(fields)))
    value = data.draw(_invalid(fields[name]))
    method = data.draw(st.sampled_from(["auto", "edmd", "dsmc", "lammps", "theory"]))
    rc, out, err = call(["run", f"--method={method}", "--phi=0.3", "--e-n=0.9",
                         "--observable=T", "--tolerance=0.1", "--dry-run",
                         f"--{name.replace('_', '-')}={value}"], capsys)
    assert rc == 2 and len(err) == 1 and "Traceback" not in err[0], err
    assert name in err[0] or name.replace("_", "-") in err[0], err
