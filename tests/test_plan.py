"""hybridshear plan: the fitted cost/error model against its data, and the choices it makes."""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from hybridshear.cli import InputError, main
from hybridshear.scene import SceneError
from hybridshear.sweep import plan as P

DATA = Path(__file__).parent / "data"
SA, XC = DATA / "plan_speed_accuracy.csv", DATA / "plan_crosscheck.csv"
ROUGH, DIFF = DATA / "plan_rough.csv", DATA / "plan_diffusion.csv"


@pytest.fixture(scope="module")
def model():
    return P.fit_model(SA, XC, ROUGH, DIFF)


def _close(a, b, path="model"):
    """Equal structure and strings; numbers equal to 1e-12 relative (a refit on another BLAS or
    NumPy build differs in the last bits of its least-squares solutions)."""
    if isinstance(a, dict) and isinstance(b, dict):
        assert sorted(a) == sorted(b), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-300), path
    else:
        assert a == b, path


def test_shipped_model_is_the_fit_of_the_data(model):
    shipped = P.load_model()
    for key in ("edmd", "dsmc", "theory", "lammps"):
        _close(json.loads(json.dumps(shipped[key])), json.loads(json.dumps(model[key])), key)


def _row_ok(model, r, ob):
    """|measured error| within the model's systematic + 3 combined sigma (model noise, ref)."""
    phi, n = r["phi"], int(r["N"])
    if r["method"] == "edmd":
        sig = P._stat_a(model, "edmd", ob, phi) / math.sqrt(n * r["c"])
        sys = P.finite_n_bias(model, phi, P.E_N_DATA, n)
    else:
        sig = P._stat_a(model, "dsmc", ob, phi) / math.sqrt(n * P.DSMC_CMIN)
        sys = P.enskog_error(model, ob, phi, P.E_N_DATA)
    return abs(r["rel_" + ob]) <= sys + 3.0 * math.hypot(sig, r["seref_" + ob])


def test_model_reproduces_its_data_within_scatter(model):
    rows = [r for r in P.read_rows(SA) if r["status"] == "ok" and not r["reference"]
            and r["method"] in ("edmd", "dsmc")
            and r["N"] >= (P.smallest_disordered_n(r["phi"], P.E_N_DATA)
                           if r["method"] == "edmd" else 0)]
    checks = [(r["phi"], r["method"], r["setting"], ob, _row_ok(model, r, ob))
              for r in rows for ob in P.COLUMN]
    bad = {c[:3] for c in checks if not c[-1]}
    assert len(checks) > 100
    # the one known miss: the short N = 108 run at φ = 0.1 is 12–16 % off, the model's finite-N
    # bias (a power law through the mean of its c = 200 and c = 1000 runs) gives ~4 %
    assert bad <= {(0.1, "edmd", "N=108 c=200")}, bad


def test_cost_model_reproduces_cpu(model):
    for r in P.read_rows(SA):
        if r["status"] != "ok" or r["reference"]:
            continue
        if r["method"] == "edmd":
            est = (P._interp(model["edmd"]["kappa_cpu_per_particle_collision"], r["phi"])
                   * r["N"] * (P.EDMD_EQ + r["c"]))
        elif r["method"] == "dsmc":
            est = (model["dsmc"]["cpu_a"] + model["dsmc"]["cpu_b"] / r["dt"]) * r["N"] * (
                P.DSMC_EQ + P.DSMC_CMIN)
        else:
            continue
        assert 0.5 < est / r["cpu_s"] < 2.0, (r["phi"], r["setting"], est, r["cpu_s"])


@pytest.mark.parametrize("phi", [0.5, 0.58])
@pytest.mark.parametrize("ob", ["T", "p", "eta"])
@pytest.mark.parametrize("tol", [0.01, 0.03])
def test_dense_picks_edmd(phi, ob, tol):
    res = P.plan(phi, 0.9, ob, tol)
    assert res["met"] and res["choice"]["method"] == "edmd"
    assert res["choice"]["settings"]["n_particles"] >= 500  # N = 256 orders at φ > 0.49


@pytest.mark.parametrize("phi", [0.05, 0.1])
@pytest.mark.parametrize("ob", ["T", "p", "eta"])
def test_dilute_picks_enskog_route(phi, ob):
    res = P.plan(phi, 0.9, ob, 0.03)
    assert res["met"] and res["choice"]["method"] in ("dsmc", "theory")
    assert res["choice"]["error_bound"] <= 0.03


def test_dsmc_where_theory_misses():
    res = P.plan(0.1, 0.9, "T", 0.03)
    assert res["choice"]["method"] == "dsmc"
    assert "Enskog error" in res["choice"]["reason"]


def test_tolerance_tighter_than_achievable():
    res = P.plan(0.58, 0.9, "p", 1e-4)
    assert not res["met"]
    assert "no method meets" in res["choice"]["reason"]
    assert res["choice"]["error_bound"] > 1e-4


def test_smooth_unless_e_t():
    smooth = P.plan(0.1, 0.9, "T", 0.05)
    rough = P.plan(0.1, 0.9, "T", 0.05, e_t=0.5)
    methods = {a["method"] for a in smooth["alternatives"]} | {smooth["choice"]["method"]}
    assert {"dsmc", "theory"} <= methods
    rmethods = {a["method"] for a in rough["alternatives"]} | {rough["choice"]["method"]}
    assert not {"dsmc", "theory"} & rmethods
    assert any("rough" in n for n in rough["notes"])


def test_bad_input():
    with pytest.raises(SceneError):
        P.plan(0.9, 0.9, "T", 0.01)
    with pytest.raises(InputError):
        P.plan(0.3, 0.9, "T", 0.0)


@pytest.mark.parametrize("argv", [
    ["plan", "--phi", "0.3", "--e-n", "1.5", "--observable", "T"],
    ["plan", "--phi", "0.3", "--e-n", "0.9", "--observable", "T", "--tolerance", "2"],
    ["plan", "--phi", "0.3", "--e-n", "0.9", "--observable", "x"],
    ["plan", "--phi", "nan", "--e-n", "0.9", "--observable", "T"],
    ["plan", "--phi", "0.3", "--e-n", "0.9", "--observable", "T", "--refit", "/nonexistent"],
])
def test_cli_bad_input_one_line(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "error" in err


def test_cli_json_and_text(capsys, tmp_path):
    assert main(["plan", "--phi", "0.3", "--e-n", "0.9", "--observable", "p", "--tolerance",
                 "0.02", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["schema"] == "hybridshear.plan/1" and doc["choice"]["cpu_s"] > 0
    out = tmp_path / "m.json"
    assert main(["plan", "--phi", "0.3", "--e-n", "0.9", "--observable", "p", "--refit", str(SA),
                 "--crosscheck", str(XC), "--write-model", str(out)]) == 0
    text = capsys.readouterr().out
    assert "estimated CPU" in text and "why:" in text
    assert P.load_model(out)["schema"] == P.MODEL_SCHEMA


def test_write_model_never_replaces_an_input_nor_makes_a_file_named_dash(tmp_path, monkeypatch,
                                                                         capsys):
    """``--write-model`` on the ``--refit`` CSV replaced the CSV with the model; ``-`` wrote a
    file named '-'.  Both refused in one line, nothing written."""
    import shutil
    monkeypatch.chdir(tmp_path)
    sa = tmp_path / "sa.csv"
    shutil.copy(SA, sa)
    before = sa.read_bytes()
    for target in (str(sa), "-", str(tmp_path)):
        rc = main(["plan", "--phi", "0.3", "--e-n", "0.9", "--observable", "p", "--refit",
                   str(sa), "--write-model", target])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "--write-model" in err[0], (target, err)
    assert sa.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["sa.csv"]


def _ref(phi, column):
    r = next(r for r in P.read_rows(SA) if r["phi"] == phi and r["reference"])
    return float(r[column]), float(r[column + "_err"])


def _run(command, tmp_path):
    import shlex
    out = tmp_path / "run.json"
    argv = shlex.split(command)[1:] + ["--json", str(out)]
    assert main(argv) == 0
    return json.loads(out.read_text())


#: seeds of the recommended run, and how many of them may miss a 95 % bound: with the bound
#: right, 3 or more of 8 outside has probability 0.6 % (binomial, p = 0.05)
PLAN_SEEDS, PLAN_MAY_MISS = 8, 2


@pytest.mark.slow
@pytest.mark.parametrize("phi, ob, tol, column", [
    (0.5, "p", 0.05, "pressure"),     # EDMD, N = 500
    (0.1, "T", 0.03, "T"),            # DSMC (Enskog)
])
def test_recommended_run_meets_its_bound(phi, ob, tol, column, tmp_path):
    """Run what the planner recommends, with 8 seeds; its error against the data's reference (the
    longest EDMD run) is within the planner's bound (|sys| + 2 σ, the reference's own error added
    in quadrature to σ) in at least 6 of them.  The bound is a 95 % statement, so one run misses
    it now and then with the model right: a single-seed version failed at φ 0.1 (−3.38 % against
    3.29 %) when the DSMC random streams changed, while 6 seeds of the old and the new kernel
    agreed (6.069 ± 0.016, 6.054 ± 0.017)."""
    res = P.plan(phi, 0.9, ob, tol)
    c = res["choice"]
    key = "theta" if c["method"] == "dsmc" and column == "T" else column
    ref, ref_err = _ref(phi, column)
    bound = c["error_sys"] + 2.0 * math.hypot(c["error_stat"], ref_err / ref)
    errs = []
    for seed in range(1, PLAN_SEEDS + 1):
        doc = _run(f"{c['command']} --seed {seed}", tmp_path)
        errs.append(float(doc["observables"][key]) / ref - 1.0)
        assert doc["cost"]["cpu_s"] < 3.0 * c["cpu_s"] + 1.0
    outside = [e for e in errs if abs(e) > bound]
    print(f"{c['method']} φ {phi} {ob}: bound {bound:.4f}, errors", [round(e, 4) for e in errs])
    assert len(outside) <= PLAN_MAY_MISS, (bound, errs)


# ---- issue "Every run judges itself", item 9: the planner's four cases -------------------------
def test_sheared_elastic_is_not_planned():
    """e_n = 1 with e_t = ±1 conserves energy: no sheared steady state, so nothing is recommended
    (it was planned as an EDMD run); a rough e_t in (-1, 1) still dissipates and is planned."""
    for e_t in (-1.0, 1.0):
        with pytest.raises(SceneError, match="no steady state"):
            P.plan(0.5, 1.0, "T", 0.05, e_t=e_t)
    assert P.plan(0.5, 1.0, "T", 0.05, e_t=0.5)["choice"]["method"] == "edmd"


def test_rough_spheres_cost_more_than_smooth(model):
    """At equal tolerance a rough scene is dearer (its noise per collision is larger in the
    Table 2 pairs), and the plan names the measured factors."""
    for ob in ("T", "p", "eta", "nu"):
        sm = P.plan(0.5, 0.9, ob, 0.02, e_t=-1.0, model=model)
        ro = P.plan(0.5, 0.9, ob, 0.02, e_t=1.0, model=model)
        assert sm["choice"]["method"] == ro["choice"]["method"] == "edmd"
        assert ro["choice"]["cpu_s"] > 1.2 * sm["choice"]["cpu_s"], ob
        assert any("rough/smooth pairs" in n for n in ro["notes"])


def test_rough_factors_against_their_pairs(model):
    """The noise factors are typical of the pairs they come from: the rough run's relative error
    is above the smooth one's in most pairs, and the factor lies inside the pairs' middle half."""
    import csv
    rows = list(csv.DictReader(open(ROUGH)))
    for ob, f in model["edmd"]["rough"]["stat_factor"].items():
        ratios = sorted(float(r[f"{ob}_ratio"]) for r in rows)
        assert sum(x > 1.0 for x in ratios) > 0.6 * len(ratios), ob
        assert ratios[len(ratios) // 4] <= f <= ratios[(3 * len(ratios)) // 4], ob


def test_model_without_rough_data_says_so():
    m = P.fit_model(SA, XC)
    res = P.plan(0.5, 0.9, "T", 0.05, e_t=1.0, model=m)
    assert any("no rough-sphere data" in n for n in res["notes"])


def test_d_noise_model_against_the_measured_runs(model):
    """D is planned from the sheared dynamics runs: the model's σ_D = A_D/√(N c) is within a
    factor 2.5 of each run's measured relative error (block errors of a few-% quantity)."""
    import csv
    for r in csv.DictReader(open(DIFF)):
        pred = P._stat_a(model, "edmd", "D", float(r["phi"])) / math.sqrt(float(r["N"])
                                                                           * float(r["c"]))
        assert 1 / 2.5 <= pred / float(r["rel_D"]) <= 2.5, r


def test_model_without_d_data_refuses_d():
    with pytest.raises(InputError, match="no edmd noise data for D"):
        P.plan(0.5, 0.9, "D", 0.05, model=P.fit_model(SA, XC))


def test_run_refuses_d_before_any_work(capsys, tmp_path):
    js = tmp_path / "r.json"
    rc = main(["run", "--phi", "0.5", "--e-n", "0.9", "--observable", "D", "--json", str(js)])
    err = capsys.readouterr().err
    assert rc == 2 and "observable='D'" in err and "analyze" in err and not js.exists()


def test_max_cpu_is_honoured_with_run_flags(capsys, tmp_path):
    """A run flag used to skip --max-cpu: the estimate is now rescaled to the flags (here the
    seed changes nothing, and N ×8 with a longer production multiplies it)."""
    js = tmp_path / "r.json"
    rc = main(["run", "--phi", "0.5", "--e-n", "0.9", "--observable", "T", "--tolerance", "0.05",
               "--seed", "2", "--max-cpu", "0.01", "--json", str(js)])
    err = capsys.readouterr().err
    assert rc == 2 and "max_cpu=0.01 is too small" in err and not js.exists()
    res = P.plan(0.5, 0.9, "T", 0.05)
    est = res["choice"]["cpu_s"]
    st = res["choice"]["settings"]
    n, prod = 8 * st["n_particles"], 10 * st["produce"]
    rc = main(["run", "--phi", "0.5", "--e-n", "0.9", "--observable", "T", "--tolerance", "0.05",
               "--n-particles", str(n), "--produce", str(prod), "--max-cpu", str(10 * est)])
    err = capsys.readouterr().err
    want = est * n * (st["equilibrate"] + prod) / (st["n_particles"]
                                                   * (st["equilibrate"] + st["produce"]))
    assert rc == 2 and f"estimated at {want:.3g} CPU s with your flags" in err


def test_observables_by_their_document_names(capsys):
    """One name per quantity: the planner takes the result document's names; the short p and eta
    (the model's keys) mean the same (eta is -P_xy/γ̇, not the reduced η* of `theory eta`)."""
    for name, key in (("pressure", "p"), ("shear_stress", "eta")):
        assert P.plan(0.5, 0.9, name, 0.05) == P.plan(0.5, 0.9, key, 0.05)
        assert main(["plan", "--phi", "0.5", "--e-n", "0.9", "--observable", name]) == 0
        assert f"estimated error of {name}:" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["plan", "--phi", "0.5", "--e-n", "0.9", "--observable", "eta_star"])
    assert "allowed T, pressure, shear_stress, nu, D" in capsys.readouterr().err
