"""Analysis input guards (issue 15, "Analysis"): an unresolved Green–Kubo integral is refused with
its reason; non-finite coordinates, 0-atom frames, decreasing times and duplicate ids are one-line
errors, not tracebacks or silent results."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hybridshear.analysis.synthetic import sheared_brownian_frames, to_lammps_frame, write_h5md
from hybridshear.cli import main
from hybridshear.io.h5md import H5MDWriter
from hybridshear.io.trajectory import write_lammps_dump

TAU, T_OU, L_OU = 1.0, 0.5, 10.0


def _ou_h5md(path, dt: float, n_frames: int, seed: int = 3, N_OU: int = 300):
    """Ornstein–Uhlenbeck velocities (exact update), ψ(t) = exp(−t/τ), D = T τ exactly.

    No shear and particles at rest in space: only the VACF matters here."""
    rng = np.random.default_rng(seed)
    a = math.exp(-dt / TAU)
    v = rng.normal(0.0, math.sqrt(T_OU), (N_OU, 3))
    pos = rng.random((N_OU, 3)) * L_OU
    z = np.zeros((N_OU, 3))
    zi = np.zeros((N_OU, 3), dtype=np.int32)
    vx = np.empty((n_frames, N_OU))
    with H5MDWriter(path, N_OU, (L_OU,) * 3, 0.0, scene={}, flush_every=200) as w:
        for k in range(n_frames):
            w.append(k, k * dt, pos, v, z, zi, 0.0, z)
            vx[k] = v[:, 0]
            v = a * v + math.sqrt(T_OU * (1 - a * a)) * rng.standard_normal((N_OU, 3))
    return vx


def _vacf(path):
    from hybridshear.analysis.command import run_analysis
    res, meta, _ = run_analysis(path, ("vacf",))
    meta.close()
    return res["vacf"], list(meta.notes)


def test_green_kubo_of_a_resolved_decay_is_given(tmp_path):
    p = tmp_path / "fine.h5"
    _ou_h5md(p, dt=0.25 * TAU, n_frames=200)
    v, notes = _vacf(p)
    assert not [n for n in notes if "Green-Kubo" in n]
    for k in ("xx", "yy", "zz"):
        assert v["green_kubo"][k] is not None
        assert v["green_kubo_resolution"][k] == pytest.approx(0.25, rel=0.15)


@pytest.mark.slow
def test_green_kubo_of_a_resolved_decay_matches_the_exact_d(tmp_path):
    p = tmp_path / "fine.h5"
    _ou_h5md(p, dt=0.1 * TAU, n_frames=1000, N_OU=1000)
    v, notes = _vacf(p)
    assert not [n for n in notes if "Green-Kubo" in n]
    for k in ("xx", "yy", "zz"):
        # truth D = T τ; statistical error of the integral to 50 τ with 1000 particles ≈ 3 %
        assert v["green_kubo"][k] == pytest.approx(T_OU * TAU, rel=0.12), k
        assert v["green_kubo_resolution"][k] == pytest.approx(0.1, rel=0.1)


def test_green_kubo_of_an_unresolved_decay_is_refused_with_its_reason(tmp_path):
    """Frames 2τ apart: the raw trapezoid sum is τ·x·coth x with x = 1, i.e. +31 % (the kind of
    excess seen with frames 1/γ̇ apart in a dense flow: 0.34 against 0.045 from the MSD)."""
    from hybridshear.analysis.correlate import correlation
    p = tmp_path / "coarse.h5"
    dt = 2.0 * TAU
    vx = _ou_h5md(p, dt=dt, n_frames=100)
    v, notes = _vacf(p)
    for k in ("xx", "yy", "zz"):
        assert v["green_kubo"][k] is None
    gk_notes = [n for n in notes if "Green-Kubo" in n]
    assert len(gk_notes) == 3 and all("frame interval" in n and "biased" in n for n in gk_notes)
    # the refused number really was wrong by about the bias the note quotes
    C = correlation(np.ascontiguousarray(vx - vx.mean()))
    raw = float(np.trapezoid(C[:8], dx=dt))  # to 14 τ: the tail beyond is e^-14, noise only
    assert raw / (T_OU * TAU) == pytest.approx(1.0 / math.tanh(1.0), rel=0.06)


def test_analyze_puts_the_refusal_in_notes(tmp_path, capsys):
    import json
    p = tmp_path / "coarse.h5"
    _ou_h5md(p, dt=2.0 * TAU, n_frames=50, N_OU=100)
    out = tmp_path / "a.json"
    assert main(["analyze", str(p), "--what", "vacf", "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["observables"]["vacf_green_kubo"] == {"xx": None, "yy": None, "zz": None}
    assert any("Green-Kubo D_xx not given" in n for n in doc["diagnostics"]["notes"])


def test_analyze_documents_judge_themselves(tmp_path, capsys):
    """An ``analyze`` document carries ``checks`` and a ``status`` like a run's: a VACF whose decay
    the frames resolve is ``ok``; one they do not resolve is a ``warning`` naming the check, also
    on stderr."""
    import json
    for name, dt, status in (("fine", 0.25 * TAU, "ok"), ("coarse", 2.0 * TAU, "warning")):
        p = tmp_path / f"{name}.h5"
        _ou_h5md(p, dt=dt, n_frames=100, N_OU=100)
        out = tmp_path / f"{name}.json"
        assert main(["analyze", str(p), "--what", "vacf", "--json", str(out), "--quiet"]) == 0
        doc = json.loads(out.read_text())
        by = {c["name"]: c for c in doc["checks"]}
        assert doc["status"] == status, doc["checks"]
        assert by["analysis_frames"]["passed"] is True
        assert by["msd_fit_start"]["passed"] is None  # no MSD asked for
        err = capsys.readouterr().err
        if status == "warning":
            assert {"green_kubo_xx", "green_kubo_yy", "green_kubo_zz"} <= set(
                doc["reason"].removeprefix("failed checks: ").split(", "))
            assert "warning: failed checks: green_kubo_xx" in err
        else:
            assert all(by[f"green_kubo_{k}"]["passed"] for k in ("xx", "yy", "zz"))


def test_analyze_judges_the_msd_of_sheared_brownian_walkers(tmp_path):
    """Exact diffusion: the MSD is a straight line over the fit window and the per-block D are
    independent, so the MSD checks pass; the VACF of the walkers' velocities is not asked for."""
    import json
    p = tmp_path / "bw.h5"
    write_h5md(p, sheared_brownian_frames(200, 400, dt=0.1, seed=5), 1.0)
    out = tmp_path / "bw.json"
    assert main(["analyze", str(p), "--what", "msd", "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    by = {c["name"]: c for c in doc["checks"]}
    for k in ("xx", "yy", "zz"):
        assert by[f"msd_linearity_{k}"]["passed"] is True, by[f"msd_linearity_{k}"]
        assert by[f"decorrelation_D_{k}"]["passed"] is not False
    assert doc["status"] == "ok"


# ------------------------------------------------------------------------ bad input files
def _frames(n=30, frames=10):
    return list(sheared_brownian_frames(n, frames, box=(5.0, 5.0, 5.0), dt=0.1, seed=2))


def _one_error(argv, capsys) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


@pytest.mark.parametrize("what", ["msd,isf,vacf,order,profiles", "msd", "order"])
@pytest.mark.parametrize("field", ["positions", "velocities"])
def test_non_finite_coordinates_are_one_line(tmp_path, capsys, what, field):
    fr = _frames()
    fr[4][field] = fr[4][field].copy()
    fr[4][field][7, 1] = np.nan
    p = tmp_path / "nan.h5"
    write_h5md(p, fr, 1.0)
    err = _one_error(["analyze", str(p), "--what", what, "--quiet", "--n-blocks", "2"], capsys)
    if field == "positions" or what != "order":  # order reads positions only
        assert "frame 4" in err and "non-finite" in err and str(p) in err


def test_non_finite_in_a_lammps_dump(tmp_path, capsys):
    fr = [to_lammps_frame(f) for f in _frames()]
    fr[3]["positions"] = fr[3]["positions"].copy()
    fr[3]["positions"][0, 0] = np.inf
    p = tmp_path / "inf.dump"
    write_lammps_dump(p, fr)
    err = _one_error(["analyze", str(p), "--dt", "0.01", "--quiet", "--n-blocks", "2"], capsys)
    assert "non-finite" in err and "frame 3" in err


def test_zero_atom_dump_frame_is_one_line(tmp_path, capsys):
    p = tmp_path / "zero.dump"
    p.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n0\n"
                 "ITEM: BOX BOUNDS xy xz yz pp pp pp\n0 5 0\n0 5 0\n0 5 0\n"
                 "ITEM: ATOMS id type x y z\n")
    err = _one_error(["analyze", str(p), "--quiet"], capsys)
    assert "0 atoms" in err and str(p) in err


def test_decreasing_times_are_named(tmp_path, capsys):
    fr = [to_lammps_frame(f) for f in _frames()]
    fr = fr[:5] + fr[5:][::-1]          # steps 0 … 40, then 90, 80, … 50
    p = tmp_path / "back.dump"
    write_lammps_dump(p, fr)
    err = _one_error(["analyze", str(p), "--dt", "0.01", "--quiet"], capsys)
    assert "frame 6" in err and "before" in err and "increasing time" in err
    assert "needs at least 2 frames" not in err


def test_duplicate_ids_are_refused(tmp_path, capsys):
    fr = [to_lammps_frame(f) for f in _frames()]
    p = tmp_path / "dup.dump"
    write_lammps_dump(p, fr)
    lines = p.read_text().splitlines(keepends=True)
    # the second atom line of frame 0 gets the id of the first
    i = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 2
    lines[i] = "1" + lines[i][lines[i].index(" "):]
    p.write_text("".join(lines))
    err = _one_error(["analyze", str(p), "--dt", "0.01", "--quiet"], capsys)
    assert "duplicate atom ids" in err and "frame 0" in err
