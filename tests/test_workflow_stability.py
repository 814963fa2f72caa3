"""workflows/stability.py, hcs.py, dsmc_bias.py: the analysis on synthetic input (fast) and the
plumbing of each workflow on tiny runs (slow)."""
from __future__ import annotations

import csv
import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _workflow(name: str):
    """The library half of a workflow (hybridshear.workflow.<name>): no test loads a workflow
    script by path (ARCHITECTURE.md)."""
    return importlib.import_module(f"hybridshear.workflow.{name}")


def _run_script(name: str, *args: str) -> int:
    """Run ``workflows/<name>.py`` as a user would, in a child process."""
    return subprocess.run([sys.executable, str(ROOT / "workflows" / f"{name}.py"), *args],
                          timeout=1800).returncode


def _snapshot(n, box, rng, wave=0.0, axis=2):
    """Uniform random positions, Maxwellian velocities on top of u_x = y − L/2; a density wave
    n(r) ∝ 1 + wave cos(2π r_axis/L) by rejection."""
    pos = []
    while len(pos) < n:
        p = rng.uniform(0, box, 3)
        if rng.uniform() < (1 + wave * math.cos(2 * math.pi * p[axis] / box)) / (1 + abs(wave)):
            pos.append(p)
    pos = np.array(pos)
    vel = rng.normal(0, 1.3, (n, 3))
    vel[:, 0] += pos[:, 1] - 0.5 * box
    return {"position": pos, "velocity": vel}


def test_amplitudes_of_homogeneous_and_banded_states():
    wf = _workflow("stability")
    rng = np.random.default_rng(4)
    n, box = 4000, 20.0
    hom = [wf.amplitudes(_snapshot(n, box, rng), box, 1.0) for _ in range(20)]
    # ideal-gas positions: N|ρ_k|² is exponentially distributed with mean 1; velocities likewise
    assert np.mean([h["S1z"] for h in hom]) == pytest.approx(1.0, abs=0.35)
    assert np.mean([h["V1yx"] for h in hom]) == pytest.approx(1.0, abs=0.35)
    assert np.mean([h["T"] for h in hom]) == pytest.approx(1.69, rel=0.02)
    # a 30 % density wave along z: |ρ_k| = 0.15, N|ρ_k|² = 90 along z, ~1 along y
    band = wf.amplitudes(_snapshot(n, box, rng, wave=0.3), box, 1.0)
    assert band["S1z"] == pytest.approx(n * 0.15 ** 2, rel=0.3)
    assert band["S1y"] < 10


def test_verdict_and_critical_bracket():
    wf = _workflow("stability")

    def doc(n, level):
        t = np.arange(1.0, 101.0)
        ser = {"strain": t.tolist(), "T": (2.0 + 0 * t).tolist()}
        for key in ("S1y", "S1z", "S2y", "S2z", "Th1y", "Th1z", "Th2y", "Th2z"):
            ser[key] = np.ones_like(t).tolist()
        for m in "12":
            for d in "yz":
                for c in "xyz":
                    ser[f"V{m}{d}{c}"] = np.ones_like(t).tolist()
        ser["S1z"] = (level * np.ones_like(t)).tolist()
        return {"alpha": 0.8, "phi": 0.1, "N": n, "L": wf.box_length(n, 0.1), "status": "ok",
                "series": ser, "cpu_s": 0.0}
    boxes = [wf.summary(doc(1372, 1.0)), wf.summary(doc(4000, 2.0)), wf.summary(doc(16384, 50.0))]
    assert [b["verdict"] for b in boxes] == ["homogeneous", "homogeneous", "broken"]
    assert boxes[2]["broken_direction"] == "z"
    # large velocity streaks alone are not a breakdown (non-normal response of a stable flow)
    d = doc(8788, 1.0)
    d["series"]["V1zx"] = (80 * np.ones(100)).tolist()
    assert wf.summary(d)["verdict"] == "homogeneous"
    assert wf.summary(d)["streak_ns"] > 1
    row = next(r for r in wf.critical_rows(boxes) if (r["alpha"], r["phi"]) == (0.8, 0.1))
    lo, hi = wf.box_length(4000, 0.1), wf.box_length(16384, 0.1)
    assert row["critical_size_measured"] == pytest.approx(math.sqrt(lo * hi))
    assert row["direction_measured"] == "z"
    other = next(r for r in wf.critical_rows(boxes) if (r["alpha"], r["phi"]) == (0.7, 0.2))
    assert other["critical_size_measured"] is None and other["note"] == "not measured"


@pytest.mark.slow
def test_workflows_run_quick_and_resume(tmp_path):
    for name, extra in (("hcs", []), ("dsmc_bias", []),
                        ("stability", ["--points", "0.8:0.1"])):
        out = tmp_path / name
        assert _run_script(name, str(out), "--quick", *extra) == 0
        assert _run_script(name, str(out), "--quick", *extra) == 0   # resumes: every point from the store
    with open(tmp_path / "hcs" / "cumulant.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["alpha"]) for r in rows] == [0.95, 0.9, 0.8, 0.7, 0.6]
    assert {"c_edmd", "c_dsmc", "c_dsmc_err", "c_sonine1", "c_sonine2"} <= set(rows[0])
    bias = json.loads((tmp_path / "dsmc_bias" / "bias.json").read_text())
    assert set(bias["points"]) == {f"alpha={a},phi={p}" for a in (0.9, 0.8) for p in (0.1, 0.3)}
    with open(tmp_path / "stability" / "critical.csv") as fh:
        crit = list(csv.DictReader(fh))
    assert len(crit) == 12


def test_every_box_the_map_calls_broken_fails_the_per_run_homogeneity_check():
    """THRESHOLD (bands) and checks.homogeneity agree: an amplitude at the map's threshold is
    beyond the check's bound for ≥ 10 independent late samples, with the self parts the sheared
    granular boxes have (Θ self ≈ 0.8, measured)."""
    from hybridshear import checks
    wf = _workflow("stability")
    rng = np.random.default_rng(9)
    n = 20   # late samples: 10 of them in the check's late half
    ser = {"strain": list(range(n)), "T": [1.0] * n, "Thself": [0.8] * n,
           **{f"Vself_{a}": [1.0] * n for a in "xyz"}}
    for k in ("S1y", "S2y", "S1z", "S2z"):
        ser[k] = list(0.2 * rng.exponential(size=n))
    for k in ("Th1y", "Th2y", "Th1z", "Th2z"):
        ser[k] = list(0.8 * rng.exponential(size=n))
    for m in "12":
        for d in "yz":
            for c in "xyz":
                ser[f"V{m}{d}{c}"] = list(rng.exponential(size=n))
    assert checks.homogeneity_of(ser, 0.2, 21.9, True, True)["passed"] is True
    ser["Th1z"] = list(1.05 * wf.THRESHOLD * (1.0 + 0.02 * rng.normal(size=n)))
    r = checks.homogeneity_of(ser, 0.2, 21.9, True, True)
    assert r["passed"] is False and r["worst"] == "Th1z"
    doc = {"alpha": 0.7, "phi": 0.2, "N": 4000, "L": 21.9, "status": "ok", "series": ser,
           "cpu_s": 0.0}
    s = wf.summary(doc)
    assert s["homogeneity"] == "inhomogeneous" and s["verdict"] == "broken"
