"""Sweeps recover from lost workers: a LocalCluster whose nannies gave up is brought back to
strength, and a point whose worker died is resubmitted (it resumes from its checkpoint) instead of
being recorded as failed."""
from __future__ import annotations

import os
import threading
import time

import pytest

from hybridshear.scene import Scene
from hybridshear.sweep import Store, run_sweep, scene_hash
from hybridshear.sweep import runner

distributed = pytest.importorskip("distributed")

#: a few seconds of EDMD each (long enough to be hit by a kill while it runs)
POINT = dict(n_particles=108, equilibrate=50.0, produce=3000.0, n_blocks=5)


class _FakeClient:
    def __init__(self, n):
        self.n = n

    def scheduler_info(self):
        return {"workers": {f"tcp://w{i}": {"name": i} for i in range(self.n)}}

    async def _update_scheduler_info(self, n_workers=0):
        return self.scheduler_info()

    def sync(self, func, *args, callback_timeout=None, **kwargs):
        import asyncio
        return asyncio.run(func(*args, **kwargs))


class _FakeProcess:
    def __init__(self, alive):
        self.alive = alive

    def is_alive(self):
        return self.alive


class _FakeNanny:
    def __init__(self, status="Status.running", alive=True):
        self.status = status
        self.process = _FakeProcess(alive)


class _FakeCluster:
    def __init__(self, n):
        self.scaled = []
        self.worker_spec = {i: {} for i in range(n)}
        self.workers = {i: _FakeNanny() for i in range(n)}
        self._i = n

    def scale(self, n):  # SpecCluster names new workers by a running counter
        self.scaled.append(n)
        while len(self.worker_spec) < n:
            self.worker_spec[self._i] = {}
            self._i += 1


def test_worker_watch_replaces_a_dead_nanny_after_the_grace(monkeypatch):
    cl = _FakeCluster(2)
    c = _FakeClient(2)
    w = runner.WorkerWatch(c, cl, 2)
    w.check()
    assert cl.scaled == [] and w.restarts == 0  # at strength: nothing to do
    c.n = 1  # worker 1 lost, and its nanny gave up (no process)
    cl.workers[1] = _FakeNanny("Status.failed", alive=False)
    w.check()
    assert cl.scaled == []  # short, but inside the grace
    monkeypatch.setattr(runner, "RESTART_GRACE_S", 0.0)
    w.check()
    # the lost worker's spec is replaced by a new one; the live one is kept
    assert cl.scaled == [2] and w.restarts == 1 and sorted(cl.worker_spec) == [0, 2]


def test_worker_watch_leaves_a_restarting_nanny_alone(monkeypatch):
    """A nanny whose worker process is alive but not yet connected is restarting it: replacing it
    after a few seconds (as before) closed it mid-restart, and under steady kills the cluster
    spent minutes with no worker.  It gets START_TIMEOUT_S."""
    cl = _FakeCluster(2)
    c = _FakeClient(1)
    monkeypatch.setattr(runner, "RESTART_GRACE_S", 0.0)
    w = runner.WorkerWatch(c, cl, 2)
    for _ in range(3):
        w.check()
    assert cl.scaled == [] and w.restarts == 0
    monkeypatch.setattr(runner, "START_TIMEOUT_S", 0.0)
    w.check()
    assert w.restarts == 1 and sorted(cl.worker_spec) == [0, 2]


def test_worker_watch_reopens_a_nanny_the_cluster_dropped(monkeypatch):
    """SpecCluster closes a nanny whose worker stayed lost and drops it from ``workers`` but
    keeps its spec; nothing reopens it (the soak test's "no worker for 60 s")."""
    cl = _FakeCluster(2)
    del cl.workers[1]
    c = _FakeClient(1)
    monkeypatch.setattr(runner, "RESTART_GRACE_S", 0.0)
    w = runner.WorkerWatch(c, cl, 2)
    w.check()
    assert cl.scaled == [2] and sorted(cl.worker_spec) == [0, 1] and w.restarts == 0


def test_worker_watch_asks_for_a_new_cluster_when_nothing_starts(monkeypatch):
    cl = _FakeCluster(2)
    c = _FakeClient(0)
    monkeypatch.setattr(runner, "NO_WORKER_REBUILD_S", 0.0)
    monkeypatch.setattr(runner, "RESTART_GRACE_S", 1e9)
    w = runner.WorkerWatch(c, cl, 2)
    assert w.check() is False  # no worker connected, but both nannies are starting one
    for nanny in cl.workers.values():
        nanny.process.alive = False
    assert w.check() is True


class _StuckClient:
    """A client whose every call through the event loop waits (a loop busy in a nanny)."""

    def scheduler_info(self, *a, **k):
        time.sleep(3600)

    def sync(self, *a, **k):
        time.sleep(3600)


class _WorkerState:
    def __init__(self, name):
        self.name = name


def _watch_returns(w, seconds=5.0):
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("r", w.check()), daemon=True)
    th.start()
    th.join(seconds)
    return not th.is_alive(), box.get("r")


def test_worker_watch_reads_a_local_scheduler_without_waiting_on_the_loop():
    """The watch of a LocalCluster reads the in-process scheduler's worker table: before, its
    ``client.scheduler_info()`` was a round trip through the event loop with no time limit, and
    a loop busy in a nanny's start or close held the sweep with no worker (the soak test's
    "sweep alive with no worker for 60 s")."""
    cl = _FakeCluster(2)
    cl.scheduler = type("S", (), {})()
    cl.scheduler.workers = {"tcp://a": _WorkerState(0), "tcp://b": _WorkerState(1)}
    w = runner.WorkerWatch(_StuckClient(), cl, 2)
    returned, verdict = _watch_returns(w)
    assert returned and verdict is False and w._connected() == {0, 1}


def test_worker_watch_of_an_external_scheduler_does_not_wait_forever(monkeypatch):
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT_S", 0.2)

    class Slow(_FakeClient):
        async def _update_scheduler_info(self, n_workers=0):
            import asyncio
            await asyncio.sleep(3600)

        def sync(self, func, *args, callback_timeout=None, **kwargs):
            import asyncio
            return asyncio.run(asyncio.wait_for(func(*args, **kwargs), callback_timeout))
    w = runner.WorkerWatch(Slow(2), None, 0)
    returned, _ = _watch_returns(w)
    assert returned and w._connected() is None


def test_abandoning_a_stuck_cluster_kills_its_workers_without_waiting_for_the_close():
    """A cluster that never finishes closing is left to its thread after ABANDON_TIMEOUT_S; its
    worker processes, also one started while the close was tried, are killed."""
    import subprocess
    import sys
    first = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    later = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])

    class Proc:
        def __init__(self, pid):
            self.pid = pid

    class Stuck:
        def __init__(self):
            self.workers = {0: _FakeNanny()}
            self.workers[0].process = Proc(first.pid)

        def close(self, timeout=None):
            self.workers[1] = _FakeNanny()          # a nanny restarted its worker meanwhile
            self.workers[1].process = Proc(later.pid)
            time.sleep(3600)
    try:
        t0 = time.monotonic()
        runner.abandon_cluster(_StuckClient(), Stuck(), timeout=1.0)
        took = time.monotonic() - t0
        assert first.wait(10) != 0 and later.wait(10) != 0  # killed
        assert took < 8.0
        assert runner.ABANDON_TIMEOUT_S + runner.NO_WORKER_REBUILD_S < 60.0
    finally:
        for p in (first, later):
            p.kill()


def test_a_stuck_cluster_is_replaced_by_starting_the_new_one_before_closing_the_old(monkeypatch):
    """The old cluster's close can hold distributed's process-wide LoopRunner lock for as long as
    its stuck loop takes to join, and a new cluster's start waits for that lock: started after
    the close (as before), the replacement hung and the soak test saw no worker for 60 s."""
    order = []

    class New:
        def scale(self, n):
            order.append(("scale", n))

    class Old(_FakeCluster):
        def close(self, timeout=None):
            order.append("close old")

    monkeypatch.setattr(runner, "local_cluster", lambda n: order.append("start new") or New())
    monkeypatch.setattr(distributed, "Client", lambda c: order.append("client") or "client")
    client, cluster = runner.replace_cluster(_StuckClient(), Old(2), 2)
    assert isinstance(cluster, New) and client == "client"
    assert order.index("start new") < order.index("close old")
    assert order[-1] == ("scale", 2)


def test_a_cluster_that_will_not_start_is_an_error_not_a_hang(monkeypatch):
    monkeypatch.setattr(runner, "CLUSTER_START_TIMEOUT_S", 0.3)
    monkeypatch.setattr(runner, "local_cluster", lambda n: time.sleep(3600))
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="cluster start took more than"):
        runner.replace_cluster(_StuckClient(), _FakeCluster(2), 2, attempts=2)
    assert time.monotonic() - t0 < 5.0


def test_worker_watch_counts_a_newly_opened_nanny_as_progress(monkeypatch):
    """Under steady kills a new nanny's worker may die before the watch sees it alive; a nanny
    the cluster opened since the last look is progress, not a stuck cluster."""
    cl = _FakeCluster(2)
    for nanny in cl.workers.values():
        nanny.process.alive = False
    monkeypatch.setattr(runner, "NO_WORKER_REBUILD_S", 0.0)
    monkeypatch.setattr(runner, "RESTART_GRACE_S", 1e9)
    w = runner.WorkerWatch(_FakeClient(0), cl, 2)
    cl.workers[7] = _FakeNanny("Status.failed", alive=False)   # opened, and its worker died
    assert w.check() is False
    assert w.check() is True   # nothing new since: stuck


def test_worker_watch_on_an_external_scheduler_only_warns(monkeypatch, capsys):
    monkeypatch.setattr(runner, "NO_WORKER_WARN_S", 0.0)
    w = runner.WorkerWatch(_FakeClient(0), None, 0)
    w.check()
    w.check()
    assert "no worker connected" in capsys.readouterr().err


def _sweep_in_thread(scenes, store, **kw):
    box: dict = {}

    def target():
        try:
            box["report"] = run_sweep(scenes, store, **kw)
        except BaseException as exc:  # pragma: no cover - reported by the assertion below
            box["error"] = exc
    th = threading.Thread(target=target, daemon=True)
    th.start()
    return th, box


def test_sweep_restarts_workers_whose_nanny_gave_up(tmp_path, monkeypatch):
    """Close the only nanny (what a nanny does when its worker is killed while starting): the
    LocalCluster does not replace it; the sweep must, and finish every point."""
    monkeypatch.setattr(runner, "RESTART_GRACE_S", 1.0)
    made = {}
    real = runner.start_local_cluster

    def capture(n=None, attempts=runner.CLUSTER_START_ATTEMPTS):
        made["cluster"] = real(n, attempts)
        return made["cluster"]
    monkeypatch.setattr(runner, "start_local_cluster", capture)
    scenes = [Scene(phi=0.3, e_n=0.9, seed=s, **POINT) for s in (1, 2)]
    store = tmp_path / "store"
    th, box = _sweep_in_thread(scenes, store, n_workers=1, progress=False)
    t0 = time.time()
    while "cluster" not in made or not made["cluster"].workers:
        assert time.time() - t0 < 120, "the cluster did not start"
        time.sleep(0.1)
    cl = made["cluster"]
    time.sleep(1.0)
    for nanny in list(cl.workers.values()):
        cl.sync(nanny.close)
    th.join(timeout=300)
    assert not th.is_alive(), "the sweep hangs without workers"
    assert "error" not in box, box.get("error")
    rep = box["report"]
    assert rep.worker_restarts >= 1
    st = Store(store)
    assert [st.status(scene_hash(s.to_dict())) for s in scenes] == ["ok", "ok"]


def test_killed_worker_resubmits_the_point_which_resumes(tmp_path, monkeypatch):
    """With Dask allowing no worker death per task, one kill of the worker running a point
    raises KilledWorker: the sweep resubmits it, and it ends ok, resumed from its checkpoint."""
    import dask
    from distributed import Client
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = runner.local_cluster(1)  # the scheduler reads the setting when it starts
    try:
        c = Client(cluster)
        sc = Scene(phi=0.3, e_n=0.9, seed=3, **POINT)
        store = tmp_path / "store"
        ck = Store(store).checkpoint_path(scene_hash(sc.to_dict()))
        th, box = _sweep_in_thread([sc], store, client=c, checkpoint_every=300.0, progress=False)
        t0 = time.time()
        while not ck.exists():
            assert time.time() - t0 < 120, "no checkpoint written"
            time.sleep(0.05)
        for pid in c.run(os.getpid).values():
            os.kill(pid, 9)
        th.join(timeout=300)
        assert not th.is_alive()
        assert "error" not in box, box.get("error")
        rep = box["report"]
        c.close()
    finally:
        cluster.close()
    assert rep.resubmitted == 1
    doc = Store(store).read(scene_hash(sc.to_dict()))
    assert doc["status"] == "ok"
    assert doc["diagnostics"]["sweep"]["resumed_from_checkpoint"] is True


def test_a_worker_killed_while_the_cluster_starts_does_not_end_the_sweep():
    """Killing the first worker process the moment it appears makes LocalCluster's start fail
    ("Nanny failed to start"); the sweep's start is retried."""
    psutil = pytest.importorskip("psutil")
    killed = []

    def killer():
        me = psutil.Process()
        t0 = time.time()
        while time.time() - t0 < 60:
            for k in me.children(recursive=True):
                try:
                    if "spawn_main" in " ".join(k.cmdline()):
                        k.kill()
                        killed.append(k.pid)
                        return
                except psutil.Error:
                    pass
            time.sleep(0.01)
    th = threading.Thread(target=killer, daemon=True)
    th.start()
    cluster = runner.start_local_cluster(2)
    try:
        th.join(timeout=60)
        assert killed, "the killer found no worker process"
        from distributed import Client
        with Client(cluster) as c:
            c.wait_for_workers(2, timeout=60)
            assert c.submit(sum, [1, 2]).result(timeout=60) == 3
    finally:
        cluster.close()
