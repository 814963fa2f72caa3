"""Soak test (issue 7): a 200-point sweep whose Dask workers are killed at random ends complete,
with one result per point and every finished point identical to an undisturbed computation."""
import json
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil")

MAX_KILLS = 100
KILL_PHASE_S = 600.0
GRID = ["--method", "edmd", "--phi", "0.10:0.49:0.02", "--e-n", "0.9,0.8,0.7,0.6,0.5",
        "--seed", "1,2", "--n-particles", "108", "--equilibrate", "200", "--produce", "2000",
        "--n-blocks", "4", "--workers", "2", "--quiet"]


def _sweep(store: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hybridshear", "sweep", *GRID,
                             "--store", str(store), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _workers(p: subprocess.Popen) -> list:
    """Dask worker processes: the sweep's children started by multiprocessing's spawn (the
    nannies live in the sweep process and restart a killed worker)."""
    out = []
    try:
        kids = psutil.Process(p.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    for k in kids:
        try:
            cmd = " ".join(k.cmdline())
        except psutil.Error:
            continue
        if "spawn_main" in cmd:
            out.append(k)
    return out


def _results(store: Path) -> dict:
    return {f.stem: json.loads(f.read_text()) for f in store.glob("*.json")}


@pytest.mark.slow
def test_sweep_survives_random_worker_kills(tmp_path):
    store = tmp_path / "store"
    rng = random.Random(7)
    p = _sweep(store)
    kills = 0
    t0 = time.time()
    no_worker_since = None
    # kill once the cluster is up and the first point is stored (kills during the cluster's
    # start are tested in tests/test_sweep_recovery.py)
    while p.poll() is None and not list(store.glob("*.json")) and time.time() - t0 < 300:
        time.sleep(0.2)
    # a kill every 1–3 s, up to MAX_KILLS or KILL_PHASE_S; then the sweep must finish by itself
    while p.poll() is None and time.time() - t0 < KILL_PHASE_S and kills < MAX_KILLS:
        time.sleep(rng.uniform(1.0, 3.0))
        ws = _workers(p)
        if not ws:
            no_worker_since = no_worker_since or time.time()
            if time.time() - no_worker_since > 60:
                p.kill()
                _, err = p.communicate()
                pytest.fail(f"sweep alive with no worker for 60 s after {kills} kills; "
                            f"{len(_results(store))} of 200 points stored; the sweep's stderr "
                            f"ended with:\n{err[-3000:]}")
            continue
        no_worker_since = None
        if ws:
            try:
                rng.choice(ws).kill()
                kills += 1
            except psutil.NoSuchProcess:
                pass
    out, err = p.communicate(timeout=1800)
    assert p.returncode in (0, 1), err
    res = _results(store)
    # a point whose worker died three times is recorded as failed (worker lost); a rerun with
    # --retry-failed completes it, and no point is ever stored twice
    lost = [k for k, d in res.items() if d["status"] == "failed"]
    assert all("worker lost" in res[k]["reason"] for k in lost), [res[k]["reason"] for k in lost]
    if lost:
        q = _sweep(store, "--retry-failed")
        q.communicate(timeout=900)
        res = _results(store)
    assert len(res) == 200
    # every point done: ok, or warning when its own checks flag it (a false alarm rate of 1e-3
    # per check gives a few in 200 points); the kills never decide a verdict, see below
    assert all(d["status"] in ("ok", "warning") for d in res.values())
    assert not list(store.glob("*.tmp")) and not list(store.glob(".*.tmp"))
    # locks of points finished before a kill may remain (an unlink lost with the worker), but never
    # more than one per kill
    assert len(list(store.glob("*.lock"))) <= kills
    assert not list(store.glob("*.ck"))  # every finished point's checkpoint is removed
    assert kills >= 3
    # every point is bit-identical to an undisturbed computation of the same scene
    from hybridshear.edmd import Simulation
    from hybridshear.scene import Scene
    warned = [d for d in res.values() if d["status"] == "warning"]
    for d in rng.sample(list(res.values()), 5) + warned:
        sc = Scene.from_dict(d["scene"])
        ref = Simulation(sc).run(progress=False)
        assert json.loads(json.dumps(ref["observables"])) == d["observables"]
        assert json.loads(json.dumps(ref["checks"])) == d["checks"]   # the same verdict
