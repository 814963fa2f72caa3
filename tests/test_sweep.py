"""Sweeps: grid, store keys, skipping, failures, resume after SIGKILL, table, remote scheduler."""
from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hybridshear.scene import Scene, SceneError
from hybridshear.sweep import Store, grid, scene_hash
from hybridshear.sweep.grid import parse_list, read_spec
from hybridshear.sweep.point import judge_overlaps

distributed = pytest.importorskip("distributed")

#: tiny EDMD points (~5000 collisions each)
TINY = dict(n_particles=108, equilibrate=50.0, produce=50.0, n_blocks=5)
#: a point whose box is too small (edge < 3 d): the engine refuses it -> a failed point
BAD = dict(phi=0.63, n_particles=32, equilibrate=50.0, produce=50.0, n_blocks=5)
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def client():
    from distributed import Client
    from hybridshear.sweep.runner import local_cluster
    cluster = local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _physics(doc):
    """The parts of a document that must not depend on where or how often it ran."""
    return {k: doc[k] for k in ("status", "scene", "observables", "errors")} | {
        "diag": {k: v for k, v in doc["diagnostics"].items() if k != "sweep"},
        "collisions": doc["cost"]["collisions"]}


# ------------------------------------------------------------------------------ grid and keys
def test_grid_is_the_product_of_the_lists():
    scenes = grid("edmd", dict(TINY), {"phi": [0.4, 0.45, 0.5], "e_n": ["0.9", 0.8],
                                       "e_t": [-1, 1]})
    assert len(scenes) == 12
    combos = {(s.phi, s.e_n, s.e_t) for s in scenes}
    assert combos == {(p, a, t) for p in (0.4, 0.45, 0.5) for a in (0.9, 0.8) for t in (-1.0, 1.0)}
    assert all(s.n_particles == 108 for s in scenes)
    # repeated values give each point once
    assert len(grid("edmd", TINY, {"phi": [0.4, 0.4, "0.40"]})) == 1
    assert parse_list("phi", "0.40:0.45:0.01") == ["0.4", "0.41", "0.42", "0.43", "0.44", "0.45"]
    # EDMD sweeps take the anti-drag drive (EDMDScene), not the DSMC-only BGK one
    with pytest.raises(SceneError, match="drive='bgk' is invalid: allowed one of none, antidrag"):
        grid("edmd", {}, {"drive": ["bgk"]})
    with pytest.raises(SceneError, match="unknown scene parameter 'stiffness'"):
        grid("edmd", {}, {"stiffness": [1e5]})
    with pytest.raises(SceneError, match="e_n=1.5 is invalid"):
        grid("edmd", TINY, {"e_n": [0.9, 1.5]})
    with pytest.raises(SceneError, match="phi="):
        parse_list("phi", "0.5:0.4:0.01")


def test_spec_file(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('method = "edmd"\nstore = "runs"\n[scene]\nn_particles = 108\n'
                    'phi = [0.4, 0.5]\ne_n = [0.9, 0.8, 0.7]\n')
    sp = read_spec(spec)
    assert sp["store"] == "runs" and sp["fixed"] == {"n_particles": 108}
    assert len(grid(sp["method"], sp["fixed"], sp["axes"])) == 6


def test_hash_is_sha256_of_the_canonical_scene_and_stable_across_processes():
    sc = Scene(phi=0.5, e_n=0.9, **TINY)
    d = sc.to_dict()
    text = json.dumps(dict(sorted(d.items())), separators=(",", ":"))
    assert scene_hash(d) == hashlib.sha256(text.encode()).hexdigest()[:16]
    # the same point spelled differently, and in another interpreter with another hash seed
    assert scene_hash(Scene(phi="0.5", e_n=0.9, n_particles=108.0, equilibrate=50,
                            produce=50, n_blocks=5).to_dict()) == scene_hash(d)
    code = ("from hybridshear.scene import Scene; from hybridshear.sweep import scene_hash; "
            f"print(scene_hash(Scene(phi=0.5, e_n=0.9, **{TINY!r}).to_dict()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONHASHSEED": "12345"}, check=True)
    assert out.stdout.strip() == scene_hash(d)
    assert scene_hash(sc.replace(seed=2).to_dict()) != scene_hash(d)
    dsmc = dict(d, method="dsmc")
    assert scene_hash(dsmc) != scene_hash(d)


def test_overlaps_past_the_tolerance_fail_the_point():
    doc = {"method": "edmd", "status": "ok", "diagnostics": {"overlaps": 3, "max_overlap": 0.01}}
    assert judge_overlaps(dict(doc), 5)["status"] == "ok"
    out = judge_overlaps(dict(doc), 0)
    assert out["status"] == "failed" and "3 overlapping collisions" in out["reason"]
    assert judge_overlaps(dict(doc), None)["status"] == "ok"
    # a run whose checks failed is judged on its overlaps too
    assert judge_overlaps(dict(doc, status="warning"), 0)["status"] == "failed"
    assert judge_overlaps(dict(doc, status="warning"), 5)["status"] == "warning"


# ------------------------------------------------------------------- sweeps on a LocalCluster
def test_sweep_skips_finished_records_failed_and_table(client, tmp_path):
    from hybridshear.sweep import run_sweep
    from hybridshear.sweep.table import to_csv
    store = tmp_path / "store"
    # φ = 0.5, e_n = 0.9 from the FCC start with no equilibration keeps the lattice's order
    # (Q6 ≈ 0.5, far above the random-state level of N = 108): stored as a warning, counted apart
    scenes = (grid("edmd", TINY, {"phi": [0.45, 0.5], "e_n": [0.8]})
              + grid("edmd", TINY, {"phi": [0.45], "e_n": [0.9]})
              + grid("edmd", dict(TINY, equilibrate=0.0, produce=5.0), {"phi": [0.5], "e_n": [0.9]})
              + grid("edmd", BAD))
    rep = run_sweep(scenes, store, client=client, progress=False)
    assert (rep.points, rep.ok, rep.warning, rep.failed, rep.skipped) == (5, 3, 1, 1, 0)
    assert "1 computed with warnings" in rep.line()
    st = Store(store)
    warned = [d for _, d in st.documents() if d["status"] == "warning"]
    assert [(d["scene"]["phi"], d["scene"]["e_n"]) for d in warned] == [(0.5, 0.9)]
    assert "ordering_Q6" in warned[0]["reason"]
    bad_key = scene_hash(scenes[-1].to_dict())
    bad = st.read(bad_key)
    assert bad["status"] == "failed" and "n_particles=32 is too small" in bad["reason"]
    assert not list(store.glob("*.ck")) and not list(store.glob("*.lock"))
    stamps = {p.name: p.stat().st_mtime_ns for p in store.glob("*.json")}

    rep2 = run_sweep(scenes, store, client=client, progress=False)
    # a warning point is done: not retried, but the summary says so
    assert (rep2.ok, rep2.failed, rep2.skipped, rep2.skipped_failed) == (0, 0, 4, 1)
    assert rep2.skipped_warning == 1 and "(1 of them with warnings)" in rep2.line()
    assert {p.name: p.stat().st_mtime_ns for p in store.glob("*.json")} == stamps

    rep3 = run_sweep(scenes, store, client=client, progress=False, retry_failed=True)
    assert (rep3.failed, rep3.skipped) == (1, 4)
    assert st.read(bad_key)["provenance"]["started"] != bad["provenance"]["started"]

    # the table: one row per point, values as in the documents
    rows = list(csv.DictReader(io.StringIO(to_csv(store))))
    assert len(rows) == 5
    for r in rows:
        doc = st.read(r["key"])
        assert r["status"] == doc["status"]
        assert r["failed_checks"] == " ".join(c["name"] for c in doc["checks"]
                                              if c["passed"] is False)
        assert float(r["phi"]) == doc["scene"]["phi"] and float(r["e_n"]) == doc["scene"]["e_n"]
        if doc["status"] != "failed":
            assert float(r["T"]) == doc["observables"]["T"]
            assert float(r["T_err"]) == doc["errors"]["T"]
            assert float(r["nu_star"]) == doc["observables"]["nu_star"]
            assert int(r["overlaps"]) == doc["diagnostics"]["overlaps"]
            assert float(r["cost_wall_s"]) == doc["cost"]["wall_s"]
        else:
            assert r["reason"] == doc["reason"] and r["T"] == ""
    # rows sorted by the scene: phi, then e_n
    assert [(float(r["phi"]), float(r["e_n"])) for r in rows] == sorted(
        (float(r["phi"]), float(r["e_n"])) for r in rows)


def test_resume_after_sigkill_of_the_sweep(client, tmp_path):
    """Kill -9 the sweep process while one point is finished and one is half done; the rerun
    keeps the finished point, resumes the other from its checkpoint and matches a clean run."""
    from hybridshear.edmd import Simulation
    from hybridshear.sweep import run_sweep
    store = tmp_path / "store"
    short = Scene(phi=0.5, e_n=0.9, **TINY)
    # long enough that an idle machine cannot finish it before the kill (it ran out once in CI)
    long = Scene(phi=0.5, e_n=0.9, n_particles=256, equilibrate=400.0, produce=3000.0, n_blocks=5)
    ks, kl = scene_hash(short.to_dict()), scene_hash(long.to_dict())
    code = ("from hybridshear.scene import Scene; from hybridshear.sweep import run_sweep; "
            f"run_sweep([Scene.from_dict({short.to_dict()!r}), Scene.from_dict({long.to_dict()!r})], "
            f"{str(store)!r}, n_workers=2, checkpoint_every=10.0, progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    st = Store(store)
    deadline = time.time() + 120
    while time.time() < deadline:
        if st.result_path(ks).exists() and st.checkpoint_path(kl).exists():
            break
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be killed: " + \
        proc.stderr.read().decode()[-500:]
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not st.result_path(kl).exists() and st.checkpoint_path(kl).exists()
    short_doc = st.read(ks)
    stamp = st.result_path(ks).stat().st_mtime_ns
    # workers die with the sweep (no orphan keeps the lock)
    time.sleep(1.0)
    with st.lock(kl) as mine:
        assert mine

    rep = run_sweep([short, long], store, client=client, progress=False, checkpoint_every=10.0)
    assert (rep.ok, rep.failed, rep.skipped) == (1, 0, 1)
    assert st.result_path(ks).stat().st_mtime_ns == stamp
    assert st.read(ks)["provenance"]["started"] == short_doc["provenance"]["started"]
    resumed = st.read(kl)
    assert resumed["diagnostics"]["sweep"]["resumed_from_checkpoint"] is True
    clean = Simulation(long).run(progress=False)
    assert _physics(resumed) == _physics(json.loads(json.dumps(clean)))


def test_scheduler_flag_and_one_worker_gives_the_same_result(client, tmp_path):
    """``--scheduler`` to a 1-worker cluster started here; the points equal the 2-worker ones."""
    from hybridshear.cli import main
    from hybridshear.sweep import run_sweep
    from hybridshear.sweep.runner import local_cluster
    scenes = grid("edmd", TINY, {"phi": [0.45, 0.5], "e_t": [-1.0, 0.5]})
    run_sweep(scenes, tmp_path / "two", client=client, progress=False)
    with local_cluster(1) as one:
        code = main(["sweep", "--phi", "0.45,0.5", "--e-t=-1,0.5", "--n-particles", "108",
                     "--equilibrate", "50", "--produce", "50", "--n-blocks", "5",
                     "--store", str(tmp_path / "one"), "--scheduler", one.scheduler_address,
                     "--quiet"])
    assert code == 0
    a, b = Store(tmp_path / "one"), Store(tmp_path / "two")
    assert a.keys() == b.keys() and len(a.keys()) == 4
    for k in a.keys():
        assert _physics(a.read(k)) == _physics(b.read(k))
    assert len({a.read(k)["diagnostics"]["sweep"]["worker_pid"] for k in a.keys()}) == 1


def test_cli_errors_are_one_line(tmp_path, capsys):
    from hybridshear.cli import main
    assert main(["sweep", "--phi", "0.4,0.9", "--store", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "phi=" in err[0] and "0.64" in err[0]
    assert main(["sweep", "--phi", "0.4"]) == 2
    assert "store is missing" in capsys.readouterr().err
    assert main(["table", str(tmp_path / "nope")]) == 2
    assert main(["sweep", "--method", "edmd", "--drive", "bgk", "--store", str(tmp_path)]) == 2
    assert "drive='bgk' is invalid" in capsys.readouterr().err
    assert main(["sweep", "--method", "edmd", "--stiffness", "1e5", "--store", str(tmp_path)]) == 2
    assert "unknown scene parameter 'stiffness'" in capsys.readouterr().err


def test_dry_run_gives_the_planners_cost_estimate(tmp_path, capsys):
    """The dry run lists each point with the planner's CPU estimate and their sum; the EDMD
    estimate is within a factor 4 of what the same point then costs (the model's κ was measured
    on this kind of machine; the machine is shared, hence the wide band)."""
    from hybridshear.cli import main
    from hybridshear.io.result import read_result
    args = ["sweep", "--method", "edmd", "--phi", "0.5", "--e-n", "0.9", "--n-particles", "500",
            "--equilibrate", "1000", "--produce", "3000", "--n-blocks", "5",
            "--store", str(tmp_path / "s"), "--workers", "1", "--quiet"]
    assert main([*args, "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    est = float(out[0].split("~")[1].split("CPU")[0])
    assert "1 to compute: about" in out[-1] and "planner's cost model" in out[-1]
    assert main(args) == 0
    doc = read_result(next((tmp_path / "s").glob("*.json")))
    assert est / 4 <= doc["cost"]["cpu_s"] <= 4 * est, (est, doc["cost"]["cpu_s"])


def test_sweep_line_counts_resumed_points():
    from pathlib import Path

    from hybridshear.sweep.runner import SweepReport
    rep = SweepReport(points=3, store=Path("s"))
    rep.summaries = [{"key": "a", "outcome": "ok", "resumed": True},
                     {"key": "b", "outcome": "ok", "resumed": False},
                     {"key": "c", "outcome": "ok", "resumed": True}]
    assert ("3 computed ok, 0 computed with warnings (2 of the computed resumed from a "
            "checkpoint)") in rep.line()


def test_a_point_listed_twice_is_counted_once(tmp_path):
    # the studies of a workflow share runs: a finished point listed twice is one point done
    # (before, only a point still to compute was counted once: "483 already done" of 411)
    from hybridshear.io.result import make_result
    from hybridshear.sweep.runner import run_sweep
    sc = Scene(phi=0.3, e_n=0.9, **TINY)
    st = Store(tmp_path)
    st.write(scene_hash(sc.to_dict()), make_result("edmd", sc.to_dict(), {"T": 1.0}, {"T": 0.1},
                                                   {}, {}))
    rep = run_sweep([sc, Scene(phi=0.3, e_n=0.9, **TINY)], tmp_path, progress=False)
    assert (rep.points, rep.skipped, rep.workers) == (1, 1, 0)
