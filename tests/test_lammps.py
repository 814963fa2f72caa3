"""LAMMPS soft-sphere driver: contact model, sheared run, failures, command line, ladder algebra."""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybridshear.io.result import read_result, validate_result
from hybridshear.lammps import LammpsRun, LammpsScene, contact_time, two_sphere_collision
from hybridshear.lammps.contact import input_dir, kt_ratio_for
from hybridshear.lammps.ladder import analyse, stiffness_for_tc, weighted_line
from hybridshear.scene import SceneError

REPO = Path(__file__).resolve().parents[1]


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("LD_", "MPI", "I_MPI"))}
    return env


def test_import_needs_no_ld_library_path():
    code = ("from hybridshear.lammps import lammps_instance; L = lammps_instance(); "
            "print(L.version(), L.has_style('pair', 'granular'), L.has_style('fix', 'deform'), "
            "L.has_style('compute', 'temp/deform'), L.has_style('fix', 'nve/sphere'))")
    out = subprocess.run([sys.executable, "-c", code], env=_clean_env(), cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[1:] == ["True"] * 4


@pytest.mark.parametrize("e_n", [0.95, 0.9, 0.8, 0.7])
def test_head_on_collision_restitution_and_duration(e_n):
    r = two_sphere_collision(1e5, e_n)
    assert abs(r["e_n"] / e_n - 1.0) < 0.005
    # contact lasts t_c = π/(ω₀√(1−ζ²)) = 50 steps by default
    assert abs(r["contact_steps"] - 50) <= 1
    assert r["tc"] == pytest.approx(contact_time(1e5, e_n), rel=1e-12)


def test_strong_damping_needs_a_finer_step():
    # the e_n error is first order in dt and grows with the damping: 1.5 % at e_n = 0.5 with
    # t_c/50 (measured), within 0.5 % with t_c/200
    r = two_sphere_collision(1e5, 0.5, dt_fraction=200)
    assert abs(r["e_n"] / 0.5 - 1.0) < 0.005
    assert abs(r["contact_steps"] - 200) <= 1


def test_contact_time_closed_form():
    # undamped limit: half period of a mass m/2 on a spring k: π √(m_eff/k)
    assert contact_time(1e6, 1.0) == pytest.approx(math.pi * math.sqrt(0.5 / 1e6), rel=1e-12)
    assert stiffness_for_tc(contact_time(3e5, 0.8), 0.8) == pytest.approx(3e5, rel=1e-12)


def test_oblique_smooth_collision_keeps_tangential_velocity():
    r = two_sphere_collision(1e5, 0.9, b=0.6)
    assert r["e_t"] == pytest.approx(-1.0, abs=1e-3)
    assert abs(r["e_n"] / 0.9 - 1.0) < 0.005


@pytest.mark.parametrize("e_t", [0.0, 0.5, 1.0])
def test_rough_collision_tangential_restitution(e_t):
    # k_t/k_n from kt_ratio_for: undamped sticking spring for ω_t (t_c + dt/2) = arccos(−e_t)
    for b in (0.3, 0.7):
        r = two_sphere_collision(1e6, 0.9, b=b, e_t=e_t)
        assert r["e_t"] == pytest.approx(e_t, abs=0.01), (b, r)
        assert abs(r["e_n"] / 0.9 - 1.0) < 0.005
    assert kt_ratio_for(1.0, 0.9, None) == pytest.approx(2.0 / 7.0, rel=2e-3)


def test_input_scripts_share_the_contact_model():
    lines = [[ln.strip() for ln in (input_dir() / f).read_text().splitlines()
              if "pair_coeff" in ln and not ln.startswith("#")] for f in ("usf_granular.lmp", "two_spheres.lmp")]
    assert lines[0] == lines[1] and len(lines[0]) == 2


def test_sheared_run_result_document(tmp_path):
    scene = LammpsScene(phi=0.5, e_n=0.9, n_particles=500, stiffness=1e4,
                        equilibrate_strain=0.5, produce_strain=1.5, n_blocks=5, seed=3)
    doc = LammpsRun(scene, workdir=tmp_path, progress=False, dump=tmp_path / "t.dump",
                    dump_strain=0.5).run()
    validate_result(doc)
    assert doc["status"] != "failed", doc.get("reason")
    assert doc["method"] == "lammps"
    o, d = doc["observables"], doc["diagnostics"]
    tot, kin, col = (np.array(o["stress"][k]) for k in ("total", "kinetic", "collisional"))
    np.testing.assert_allclose(tot, kin + col, rtol=1e-4, atol=1e-6)
    assert tot[0, 1] < 0 and o["shear_stress"] == pytest.approx(-tot[0, 1])
    # the kinetic pressure is n T with 3T = <|v − γ̇ y x̂|²> (3N degrees of freedom)
    n = scene.n_particles / d["volume"]
    assert np.trace(kin) / 3 == pytest.approx(n * o["T"], rel=1e-3)
    # Lees–Edwards conserves the peculiar momentum, which starts at zero
    assert abs(d["mean_peculiar_vx"]) < 1e-8
    assert 0 < d["max_overlap"] < 0.1 and o["coordination"] > 0
    assert o["collision_rate"] > 0 and o["nu"] == pytest.approx(
        o["collision_rate"] * scene.n_particles / 2 / d["volume"], rel=1e-9)
    assert doc["cost"]["wall_s_per_strain"] > 0
    frames = (tmp_path / "t.dump").read_text().count("ITEM: TIMESTEP")
    assert frames >= 3
    # the dashpot's dissipation, measured from the pair forces, and the per-block series of the
    # steady-state checks (which now run instead of being skipped)
    assert o["dissipation"] > 0 and doc["errors"]["dissipation"] > 0
    assert {len(v) for v in d["blocks"].values()} == {scene.n_blocks}
    assert np.mean(d["blocks"]["T"]) == pytest.approx(o["T"], rel=1e-9)
    assert np.mean(d["blocks"]["shear_stress"]) == pytest.approx(o["shear_stress"], rel=1e-9)
    names = {c["name"]: c for c in doc["checks"]}
    for name in ("energy_balance", "steady_state_T", "decorrelation_shear_stress"):
        assert names[name]["passed"] is not None, names[name]
    header = (tmp_path / "t.dump").read_text().split("ITEM: ATOMS", 1)[1].splitlines()[0].split()
    assert header == "id type x y z ix iy iz vx vy vz omegax omegay omegaz radius".split()


def _damped_contact_pairs(path, e_n, k, v0, samples):
    """``usf.pairs`` of one head-on Hooke–dashpot contact, solved in closed form: overlap
    δ(t) = (v0/ω) e^{−ζω0 t} sin ωt, normal force k δ + η δ' (m_eff = 1/2)."""
    zeta = -math.log(e_n) / math.sqrt(math.pi ** 2 + math.log(e_n) ** 2)
    w0 = math.sqrt(k / 0.5)
    w = w0 * math.sqrt(1 - zeta ** 2)
    eta = 2 * zeta * math.sqrt(0.5 * k)
    tc = math.pi / w
    dt = tc / samples
    with open(path, "w") as fh:
        for i in range(samples):
            t = (i + 0.5) * dt
            d = v0 / w * math.exp(-zeta * w0 * t) * math.sin(w * t)
            dd = v0 * math.exp(-zeta * w0 * t) * (math.cos(w * t)
                                                  - zeta * w0 / w * math.sin(w * t))
            fh.write(f"ITEM: TIMESTEP\n{i}\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS pp pp pp\n"
                     f"0 1\n0 1\n0 1\nITEM: ENTRIES c_pf[1] c_pf[2]\n"
                     f"{1 - d!r} {k * d + eta * dd!r}\n")
    return dt


@pytest.mark.parametrize("e_n", [0.5, 0.9, 0.99])
def test_dashpot_power_integrates_to_the_energy_the_restitution_removes(tmp_path, e_n):
    """Σ (F − k δ)²/η_n over a contact, times the sampling interval, is the kinetic energy a
    head-on collision of restitution e loses: ½ m_eff v0² (1 − e²)."""
    from hybridshear.lammps.runner import _read_pair_dissipation, dashpot_coefficient
    k, v0 = 1e4, 1.3
    dt = _damped_contact_pairs(tmp_path / "usf.pairs", e_n, k, v0, 4000)
    steps, power = _read_pair_dissipation(tmp_path / "usf.pairs", k, dashpot_coefficient(e_n, k))
    assert steps.tolist() == list(range(4000))
    assert power.sum() * dt == pytest.approx(0.5 * 0.5 * v0 ** 2 * (1 - e_n ** 2), rel=1e-4)
    assert dashpot_coefficient(1.0, k) == 0.0


def test_time_step_too_large_is_a_failed_document():
    doc = LammpsRun(LammpsScene(dt_fraction=4.0), progress=False).run()
    validate_result(doc)
    assert doc["status"] == "failed" and "time step" in doc["reason"]


def test_lammps_error_is_a_failed_document(tmp_path):
    doc = LammpsRun(LammpsScene(produce_strain=0.5), restart_in=tmp_path / "missing.restart",
                    progress=False).run()
    validate_result(doc)
    assert doc["status"] == "failed" and "restart" in doc["reason"]


def test_scene_rejects_what_lammps_cannot_do():
    with pytest.raises(SceneError, match="inertia"):
        LammpsScene(inertia=0.2)
    with pytest.raises(SceneError, match="shear_rate"):
        LammpsScene(shear_rate=0.0)
    with pytest.raises(SceneError, match="stiffness"):
        LammpsScene(stiffness=0.0)


def test_command_line(tmp_path, capsys):
    from hybridshear.cli import main
    out = tmp_path / "r.json"
    rc = main(["lammps", "--n-particles", "108", "--stiffness", "1e4", "--equilibrate-strain",
               "0.2", "--produce-strain", "0.5", "--n-blocks", "4", "--json", str(out),
               "--no-progress"])
    assert rc == 0
    assert read_result(out)["status"] != "failed"
    assert main(["lammps", "--n-particles", "100"]) == 2
    assert main(["lammps", "--mpi", "0"]) == 2
    assert main(["ladder", "--stiffness", "1e4,x"]) == 2
    err = capsys.readouterr().err
    assert "n_particles=100 is invalid" in err and "--mpi" in err and "--stiffness" in err


def test_weighted_line_recovers_an_exact_line():
    x = np.array([0.1, 0.03, 0.01])
    f = weighted_line(x, 2.0 - 3.0 * x, np.full(3, 0.01))
    assert f["intercept"] == pytest.approx(2.0, abs=1e-12)
    assert f["slope"] == pytest.approx(-3.0, abs=1e-12)
    # intercept error of an unweighted 3-point line with σ = 0.01
    X = np.vstack([np.ones(3), x]).T
    assert f["intercept_err"] == pytest.approx(0.01 * math.sqrt(np.linalg.inv(X.T @ X)[0, 0]))


def _fake_doc(k: float, T: float, eT: float) -> dict:
    from hybridshear.io.result import make_result
    sc = LammpsScene(stiffness=k)
    st = [[-0.0, -1.0, 0.0], [-1.0, 3.0, 0.0], [0.0, 0.0, 3.0]]
    return make_result("lammps", sc.to_dict(),
                       {"T": T, "stress": {"total": st}, "nu": 1.0, "collision_rate": 1.0,
                        "coordination": 0.1},
                       {"T": eT, "stress": {"total": [[0.01] * 3] * 3}, "nu": 0.01,
                        "collision_rate": 0.01, "coordination": 0.001},
                       {"tc": sc.tc, "dt": sc.time_step,
                        "contact_time_fraction": sc.contact_time_fraction}, {})


def test_ladder_extrapolates_a_linear_approach():
    # T(k) = 1 − 2 t_c γ̇ exactly: the fit gives 1 at k → ∞ and 1 % at t_c γ̇ = 0.005
    ks = [1e4, 1e5, 1e6]
    docs = [_fake_doc(k, 1.0 - 2.0 * LammpsScene(stiffness=k).contact_time_fraction, 1e-3)
            for k in ks]
    ref = _fake_doc(1e12, 1.0, 1e-3)
    ref["method"] = "edmd"
    rep = analyse(docs, ref)
    f = rep["fits"]["T"]
    assert f["intercept"] == pytest.approx(1.0, abs=1e-9)
    assert f["k_1pct"] == pytest.approx(stiffness_for_tc(0.005, 0.9), rel=1e-6)
    within = [k for k in ks if 2.0 * LammpsScene(stiffness=k).contact_time_fraction < 0.01]
    assert rep["k_agree_measured"]["T"] == min(within)


@pytest.mark.slow
def test_import_in_a_fresh_venv(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", f"{REPO}[lammps]"], check=True,
                   timeout=1800, env=_clean_env())
    code = ("from hybridshear.lammps import lammps_instance; "
            "L = lammps_instance(); print(L.has_style('pair', 'granular'))")
    out = subprocess.run([str(py), "-c", code], env=_clean_env(), cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"


@pytest.mark.slow
def test_mpi_run_agrees_with_serial(tmp_path):
    scene = LammpsScene(n_particles=500, stiffness=1e4, equilibrate_strain=0.2,
                        produce_strain=1.0, n_blocks=5)
    d1 = LammpsRun(scene, progress=False).run()
    d2 = LammpsRun(scene, mpi=2, progress=False).run()
    assert d1["status"] == d2["status"] != "failed", (d1.get("reason"), d2.get("reason"))
    # same initial state, chaotic dynamics: agreement within the combined block errors
    for k in ("T", "shear_stress"):
        comb = math.hypot(d1["errors"][k], d2["errors"][k])
        assert abs(d1["observables"][k] - d2["observables"][k]) < 4 * comb


def _dump_frames(path: Path):
    """(step, tilt, Lx, Ly, unwrapped x, unwrapped y) of each frame of a triclinic dump."""
    out = []
    for blk in path.read_text().split("ITEM: TIMESTEP\n")[1:]:
        ln = blk.splitlines()
        n = int(ln[2])
        (xlo_b, xhi_b, xy), (ylo, yhi, _), _ = (list(map(float, r.split())) for r in ln[4:7])
        lx = (xhi_b - max(0.0, xy)) - (xlo_b - min(0.0, xy))
        a = np.array([list(map(float, r.split())) for r in ln[8:8 + n]])
        a = a[np.argsort(a[:, 0])]
        out.append((int(ln[0]), xy, lx, yhi - ylo, a[:, 2] + a[:, 5] * lx + a[:, 6] * xy,
                    a[:, 3] + a[:, 6] * (yhi - ylo)))
    return out


def test_box_flips_keep_peculiar_momentum_and_unwrapped_paths(tmp_path):
    # fix deform's own flip left a sphere with a peculiar velocity γ̇L_y at ~1/3 of the flips
    # (mean peculiar v_x jumping by γ̇L_y/N); the hand-made flip must keep it at zero and keep
    # x + i_x L_x + i_y xy continuous
    scene = LammpsScene(n_particles=500, stiffness=1e4, equilibrate_strain=0.2,
                        produce_strain=5.8, n_blocks=4)
    dump = tmp_path / "f.dump"
    doc = LammpsRun(scene, workdir=tmp_path, dump=dump, dump_strain=0.05, progress=False).run()
    assert doc["status"] != "failed", doc.get("reason")
    assert abs(doc["diagnostics"]["mean_peculiar_vx"]) < 1e-8
    smp = np.loadtxt(tmp_path / "usf.samples")
    assert np.abs(smp[:, 3]).max() < 1e-8
    frames = _dump_frames(dump)
    flips = 0
    dt = doc["diagnostics"]["dt"]
    for (s0, xy0, _, _, x0, y0), (s1, xy1, _, _, x1, y1) in zip(frames, frames[1:]):
        flips += xy1 < xy0
        nonaffine = x1 - x0 - 0.5 * (y0 + y1) * (s1 - s0) * dt   # u_x = γ̇ y, γ̇ = 1
        assert np.abs(nonaffine).max() < 1.0 and np.abs(y1 - y0).max() < 1.0
    assert flips == 6


def test_rough_spheres_spin_with_half_the_vorticity():
    # steady homogeneous shear of rough spheres: no antisymmetric stress, so <ω> = ½∇×u = −γ̇/2 ẑ
    scene = LammpsScene(n_particles=500, stiffness=1e4, e_t=1.0, equilibrate_strain=1.0,
                        produce_strain=1.0, n_blocks=4)
    doc = LammpsRun(scene, progress=False).run()
    assert doc["status"] != "failed", doc.get("reason")
    w = doc["observables"]["omega_mean"]
    assert w[2] == pytest.approx(-0.5, abs=0.05) and abs(w[0]) < 0.05 and abs(w[1]) < 0.05
    assert 0 < doc["observables"]["T_rot"] and doc["diagnostics"]["kt_ratio"] > 0
