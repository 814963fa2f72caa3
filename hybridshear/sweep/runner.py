"""Run the points of a sweep on Dask (a LocalCluster by default, or an existing scheduler)."""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from tqdm import tqdm

from hybridshear.scene import Scene
from hybridshear.sweep.point import failed_document, run_point
from hybridshear.sweep.store import QUARANTINE, Store, scene_hash


@dataclass
class SweepReport:
    """What a sweep did: counts per outcome, the per-point summaries and the wall time."""

    store: Path
    points: int
    summaries: list[dict[str, Any]] = field(default_factory=list)
    skipped: int = 0
    skipped_failed: int = 0
    #: of ``skipped``: points stored as ``warning`` (a check failed; done, not retried)
    skipped_warning: int = 0
    wall_s: float = 0.0
    workers: int = 0
    resubmitted: int = 0
    worker_restarts: int = 0
    cluster_restarts: int = 0
    #: (bad document, where it was moved) for each document moved aside before recomputing
    quarantined: list[tuple[Any, Path | None]] = field(default_factory=list)

    def count(self, outcome: str) -> int:
        return sum(1 for s in self.summaries if s["outcome"] == outcome)

    @property
    def ok(self) -> int:
        return self.count("ok")

    @property
    def failed(self) -> int:
        return self.count("failed")

    @property
    def warning(self) -> int:
        """Points computed now whose checks failed (stored as ``warning``)."""
        return self.count("warning")

    def line(self) -> str:
        busy = self.count("busy")
        resumed = sum(1 for s in self.summaries if s.get("resumed"))
        return (f"{self.points} points: {self.ok} computed ok, {self.warning} computed with "
                "warnings" + (f" ({resumed} of the computed resumed from a checkpoint)"
                              if resumed else "")
                + f", {self.failed} failed, {self.skipped} already done"
                + (f" ({self.skipped_warning} of them with warnings)" if self.skipped_warning
                   else "")
                + f", {self.skipped_failed} failed before (not retried)"
                + (f", {busy} busy in another sweep" if busy else "")
                + (f", {self.resubmitted} resubmitted after a lost worker" if self.resubmitted
                   else "")
                + (f", {self.worker_restarts} worker restarts" if self.worker_restarts else "")
                + (f", {self.cluster_restarts} cluster restarts" if self.cluster_restarts
                   else "")
                + (f", {len(self.quarantined)} bad document(s) moved to "
                   f"{self.store / QUARANTINE} and recomputed" if self.quarantined else "")
                + f"; {self.wall_s:.1f} s wall on {self.workers} worker(s); store {self.store}")


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def local_cluster(n_workers: int | None = None):
    """A LocalCluster of single-threaded worker processes (one per core by default; 0: none yet)."""
    import warnings

    from distributed import LocalCluster
    with warnings.catch_warnings(), _sigint_blocked_for_children():
        # the scheduler's HTTP routes move off port 8787 when another cluster holds it
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        return LocalCluster(n_workers=default_workers() if n_workers is None else n_workers,
                            threads_per_worker=1,
                            processes=True, dashboard_address=None, silence_logs=logging.ERROR)


@contextlib.contextmanager
def _sigint_blocked_for_children():
    """Block SIGINT in this thread while a LocalCluster starts.

    Ctrl-C at a terminal goes to the whole foreground process group, so a worker process still
    importing (spawned by its nanny) printed a KeyboardInterrupt traceback of its own.  A blocked
    signal mask is inherited by threads and kept across fork and exec: the cluster's event-loop
    thread, and every worker process it spawns (then or later, on a restart), never see the
    terminal's SIGINT; the sweep (main thread, unblocked again on exit) handles it and closes the
    cluster, which ends its workers.  A SIGINT that arrives meanwhile stays pending and is
    delivered here on exit.
    """
    if (not hasattr(signal, "pthread_sigmask")
            or threading.current_thread() is not threading.main_thread()):
        yield
        return
    from multiprocessing import resource_tracker
    # started now, unblocked: its first start (by the first spawn) unblocks SIGINT in the
    # spawning thread afterwards (multiprocessing.resource_tracker.ensure_running)
    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


#: seconds between checks of the workers while waiting for results
WATCH_INTERVAL_S = 2.0
#: seconds a nanny without a live worker process (given up, failed) is left before it is replaced
RESTART_GRACE_S = 2.0
#: seconds a nanny whose worker process is alive may take to connect it before it is replaced
START_TIMEOUT_S = 60.0
#: seconds with no worker connected and no worker process starting before the sweep replaces its
#: whole LocalCluster (a cluster stuck in a state no nanny replacement gets it out of)
NO_WORKER_REBUILD_S = 20.0
#: seconds a stuck cluster gets to close before its worker processes are killed and a new one starts
#: (with NO_WORKER_REBUILD_S: a stuck cluster is replaced well inside a minute)
ABANDON_TIMEOUT_S = 5.0
#: seconds the watch waits for an external scheduler's worker list before trying again later
SCHEDULER_TIMEOUT_S = 10.0
#: seconds without any worker on an external scheduler before the sweep warns (it keeps waiting)
NO_WORKER_WARN_S = 60.0
#: seconds a new LocalCluster (or its client) may take to start when a stuck one is replaced
CLUSTER_START_TIMEOUT_S = 60.0
#: a point whose worker is lost is resubmitted this many times (each submission allows Dask's
#: ``distributed.scheduler.allowed-failures`` worker deaths) before it is recorded as failed
MAX_RESUBMITS = 3
#: seconds the worker processes of a closed cluster get to end before SIGKILL
CHILD_REAP_S = 5.0
#: attempts at starting the LocalCluster (a worker killed during start-up fails the start)
CLUSTER_START_ATTEMPTS = 3


def _live_clusters() -> set:
    """The SpecClusters of this process that distributed's atexit ``close_clusters`` would close."""
    from distributed.deploy.spec import SpecCluster
    return set(SpecCluster._instances)


def _quiet_teardown() -> None:
    """After a Ctrl-C the sweep ends with its one-line message: the tasks and callbacks of an
    interrupted cluster that fail as it is torn down (a nanny start that cannot finish, an
    interrupted ``sync``) are not logged on top of it."""
    for name in ("asyncio", "distributed", "tornado.application"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def close_interrupted(cluster) -> None:
    """Close a cluster whose start (or run) a Ctrl-C cut short, whatever state it was left in.

    Its plain ``close`` — ours, or distributed's atexit ``close_clusters`` — fails on a nanny
    still in ``Status.init`` (``AssertionError: Status.init``, a traceback after the one-line
    message): the workers are killed and the close is bounded (:func:`abandon_cluster`), then the
    cluster is marked closed and forgotten by distributed.  The resource tracker is left to end
    with us (stopped now, it warns of the "leaked" semaphores of the killed workers' nannies,
    which the exit's own finalizers release)."""
    from distributed.core import Status
    from distributed.deploy.spec import SpecCluster
    _quiet_teardown()
    abandon_cluster(None, cluster)
    with contextlib.suppress(Exception):
        cluster.status = Status.closed
    SpecCluster._instances.discard(cluster)


def start_local_cluster(n_workers: int | None = None, attempts: int = CLUSTER_START_ATTEMPTS):
    """:func:`local_cluster`, retried when a worker dies while the cluster starts; a Ctrl-C
    during the start closes the half-started cluster (:func:`close_interrupted`)."""
    from distributed.core import Status
    last = None
    before = _live_clusters()

    def leftovers():
        # the clusters of the failed or interrupted attempts that are not closed
        for c in _live_clusters() - before:
            if getattr(c, "status", Status.closed) != Status.closed:
                close_interrupted(c)
    for _ in range(attempts):
        try:
            return local_cluster(n_workers)
        except KeyboardInterrupt:
            leftovers()
            raise
        except Exception as exc:  # a nanny whose worker was killed during start-up
            last = exc
            try:
                leftovers()
                time.sleep(1.0)
            except KeyboardInterrupt:
                leftovers()
                raise
    raise RuntimeError(f"could not start a LocalCluster of {n_workers or default_workers()} "
                       f"workers in {attempts} attempts: {type(last).__name__}: {last}") from last


def _nanny_state(nanny) -> str:
    """``unopened`` (in the spec, not in the cluster: never opened, or closed by the cluster after
    its worker was lost), ``dead`` (failed, closed or without a live worker process) or
    ``starting`` (a live worker process, not connected yet)."""
    if nanny is None:
        return "unopened"
    status = str(getattr(nanny, "status", "")).rsplit(".", 1)[-1]
    if status in ("failed", "closed", "closing", "closing_gracefully"):
        return "dead"
    proc = getattr(nanny, "process", None)
    try:
        alive = proc is not None and proc.is_alive()
    except Exception:  # pragma: no cover - a process object being torn down
        alive = False
    return "starting" if alive else "dead"


class WorkerWatch:
    """Keeps a sweep's LocalCluster at strength while the sweep waits.

    A nanny whose worker is killed while it starts gives up, and the LocalCluster does not
    replace it; with every nanny gone the sweep would wait forever.  Each nanny of the cluster
    that has no connected worker is judged by what it is doing: one without a live worker process
    (given up, failed, closed) is replaced after ``RESTART_GRACE_S``; one whose worker process is
    alive but not yet connected — a nanny restarting its worker, which takes many seconds on a
    loaded machine — gets ``START_TIMEOUT_S``.  (Replacing every unconnected nanny after a few
    seconds, as before, closed nannies in the middle of their own restart: each kill then cost a
    new nanny, each new nanny could be killed while starting, and under steady kills the cluster
    spent minutes with no worker connected.)  If for ``NO_WORKER_REBUILD_S`` no worker has been
    connected and no nanny has had a live worker process (nothing is starting: the cluster is
    stuck, e.g. in a correction that never ends), :meth:`check` asks for a new cluster: whatever
    state the old one is stuck in, a fresh LocalCluster does not share it.  On an external scheduler nothing can be
    started: a warning is printed while no worker is connected.
    """

    def __init__(self, client, cluster, wanted: int) -> None:
        self.client = client
        self.cluster = cluster
        self.wanted = wanted
        self.restarts = 0
        self._short_since: float | None = None
        self._none_since: float | None = None
        self._unconnected: dict[Any, tuple[str, float]] = {}
        self._seen: set[int] = {id(w) for w in list(getattr(cluster, "workers", {}).values())}
        self._warned = 0.0

    def _connected(self) -> set | None:
        """Names of the connected workers, or None when they cannot be had now.

        Never waits on the event loop: a LocalCluster's scheduler lives in this process and its
        worker table is read directly; an external scheduler is asked with a timeout.  (A plain
        ``client.scheduler_info()`` is a round trip through the cluster's event loop with no time
        limit: with the loop busy in a nanny's start or close it blocked the watch, and the sweep
        sat with no worker until the soak test gave up.)
        """
        sched = getattr(self.cluster, "scheduler", None) if self.cluster is not None else None
        table = getattr(sched, "workers", None)
        if table is not None:
            try:
                return {getattr(ws, "name", None) for ws in list(table.values())}
            except RuntimeError:  # the table changed size while being read: next time
                return None
        try:
            info = self.client.sync(self.client._update_scheduler_info, n_workers=-1,
                                    callback_timeout=SCHEDULER_TIMEOUT_S)
        except Exception:  # scheduler unreachable or slow for a moment: next time
            return None
        return {w.get("name") for w in (info or {}).get("workers", {}).values()}

    def alive(self) -> int:
        names = self._connected()
        return 0 if names is None else len(names)

    def restart_lost(self, connected: set | None = None, now: float | None = None) -> None:
        """Replace the nannies that have had no connected worker for too long (class docstring)."""
        connected = self._connected() if connected is None else connected
        if connected is None:
            return
        now = time.monotonic() if now is None else now
        spec = list(self.cluster.worker_spec)
        lost = []
        reopen = False
        for name in spec:
            if name in connected:
                self._unconnected.pop(name, None)
                continue
            state = _nanny_state(getattr(self.cluster, "workers", {}).get(name))
            prev = self._unconnected.get(name)
            since = prev[1] if prev is not None and prev[0] == state else now
            self._unconnected[name] = (state, since)
            limit = START_TIMEOUT_S if state == "starting" else RESTART_GRACE_S
            if now - since < limit:
                continue
            if state == "unopened":
                # the cluster dropped the nanny (SpecCluster closes a nanny whose worker stayed
                # lost) but kept its spec: nothing reopens it unless the cluster is corrected
                reopen = True
                self._unconnected[name] = (state, now)
            else:
                lost.append(name)
        for name in list(self._unconnected):
            if name not in spec:
                del self._unconnected[name]
        for name in lost:
            # without its spec the nanny is closed by the cluster, and scale() opens a new one
            self.cluster.worker_spec.pop(name, None)
            self._unconnected.pop(name, None)
        self.restarts += len(lost)
        if lost or reopen or len(self.cluster.worker_spec) < self.wanted:
            self.cluster.scale(self.wanted)  # (also opens every spec the cluster lacks)

    def check(self) -> bool:
        """Look at the workers; True if the LocalCluster should be replaced by a new one."""
        now = time.monotonic()
        connected = self._connected()
        n = 0 if connected is None else len(connected)
        nannies = list(getattr(self.cluster, "workers", {}).values()) if self.cluster else []
        # a nanny the cluster opened since the last look is progress too: under steady kills a
        # new nanny's worker may die before any look sees it alive
        fresh = {id(w) for w in nannies} - self._seen
        self._seen = {id(w) for w in nannies}
        starting = bool(fresh) or any(_nanny_state(w) == "starting" for w in nannies)
        self._none_since = None if (n or starting) else (self._none_since or now)
        short = n < self.wanted if self.cluster is not None else n == 0
        if not short:
            self._short_since = None
            self._unconnected.clear()
            return False
        self._short_since = self._short_since or now
        waited = now - self._short_since
        if self.cluster is not None:
            if self._none_since is not None and now - self._none_since >= NO_WORKER_REBUILD_S:
                return True
            self.restart_lost(connected, now)
        elif waited >= NO_WORKER_WARN_S and now - self._warned >= 300.0:
            self._warned = now
            print(f"hybridshear sweep: no worker connected to the scheduler for {waited:.0f} s; "
                  "waiting", file=sys.stderr)
        return False


def _worker_pids(cluster) -> list[int]:
    pids = []
    for w in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            pid = w.process.pid if getattr(w, "process", None) is not None else None
            if pid:
                pids.append(int(pid))
    return pids


def _pid_gone(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except OSError:
        return True


def _stop_restarts(cluster) -> None:
    """Tell every nanny of ``cluster`` that it is closing, so that none restarts its worker when
    the worker is killed (``Nanny._on_worker_exit`` restarts only a nanny not closing)."""
    from distributed.core import Status
    for w in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            w.status = Status.closing


def abandon_cluster(client, cluster, timeout: float = ABANDON_TIMEOUT_S) -> None:
    """Stop a stuck cluster's nannies from restarting workers, kill its worker processes (so that
    no old worker keeps a point's lock), and close ``client`` and ``cluster`` in a daemon thread,
    waiting for that at most ``timeout`` seconds.

    The close may never finish (a cluster stuck in a nanny's start or close), and while it runs
    it can hold distributed's process-wide ``LoopRunner`` lock (its loop's stop joins the loop
    thread with that lock held), which a new cluster's start needs: so the new cluster is
    started *before* this is called, and the close is left to its thread."""
    import signal
    import threading
    _stop_restarts(cluster)
    pids = _worker_pids(cluster)
    for pid in pids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)

    def close():
        with contextlib.suppress(Exception):
            client.close(timeout=timeout)
        with contextlib.suppress(Exception):
            cluster.close(timeout=timeout)
    t = threading.Thread(target=close, daemon=True, name="hybridshear-abandon-cluster")
    t.start()
    t.join(timeout)
    # a worker started while the nannies were being told to stop
    late = sorted(set(_worker_pids(cluster)) - set(pids))
    for pid in late:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)
    pids += late
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not all(_pid_gone(p) for p in pids):
        time.sleep(0.1)


def reap_children(pids: list[int], grace: float = CHILD_REAP_S) -> None:
    """After our own cluster closed: no process of it outlives the sweep.

    Its worker processes (``pids``) get ``grace`` seconds to end, then SIGKILL.  The
    ``multiprocessing`` resource tracker that the spawn start of the workers launched would
    otherwise end only after we exit (it waits for our end of its pipe), so a command that
    returned still had a child in its process group; it is stopped here (it is started again
    on demand by the next spawn)."""
    import signal
    from multiprocessing import resource_tracker
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and not all(_pid_gone(p) for p in pids):
        time.sleep(0.05)
    for pid in pids:
        if not _pid_gone(pid):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)
    _stop_resource_tracker(getattr(resource_tracker, "_resource_tracker", None))


def _stop_resource_tracker(tracker, grace: float = 2.0) -> None:
    """Close our end of the resource tracker's pipe and give it ``grace`` seconds to end.

    The tracker ends when every holder of the pipe has closed it.  A process this one forked or
    spawned elsewhere (another cluster's worker, in a test session) may still hold it; the
    standard library's own ``_stop`` then waits for ever, so the wait here is bounded and the
    tracker is left to end with its last holder (the next spawn starts a fresh one)."""
    if tracker is None or getattr(tracker, "_fd", None) is None:
        return
    lock = getattr(tracker, "_lock", None) or contextlib.nullcontext()
    with contextlib.suppress(Exception):  # private attributes of the standard library
        with lock:
            fd, pid = tracker._fd, tracker._pid
            if fd is None:
                return
            tracker._fd = None
            tracker._pid = None
            os.close(fd)
        deadline = time.monotonic() + grace
        while pid is not None and time.monotonic() < deadline:
            try:
                done, _ = os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                return
            if done:
                return
            time.sleep(0.05)


def _bounded(fn, timeout: float, what: str):
    """``fn()`` in a daemon thread; its result, or RuntimeError when it takes over ``timeout``
    seconds (the thread is left behind)."""
    import threading
    box: dict[str, Any] = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # pragma: no cover - re-raised below
            box["error"] = exc
    t = threading.Thread(target=target, daemon=True, name=f"hybridshear-{what}")
    t.start()
    t.join(timeout)
    if t.is_alive():
        raise RuntimeError(f"{what} took more than {timeout:.0f} s")
    if "error" in box:
        raise box["error"]
    return box["value"]


def replace_cluster(client, cluster, wanted: int, attempts: int = CLUSTER_START_ATTEMPTS):
    """A new LocalCluster (started without nannies, then scaled to ``wanted``) and its client for
    a stuck ``cluster``, which is then abandoned (:func:`abandon_cluster`).  Each start is
    bounded by ``CLUSTER_START_TIMEOUT_S``."""
    _stop_restarts(cluster)
    last: BaseException | None = None
    for _ in range(attempts):
        try:
            new = _bounded(lambda: local_cluster(0), CLUSTER_START_TIMEOUT_S, "cluster start")
            new_client = _bounded(lambda: __import__("distributed").Client(new),
                                  CLUSTER_START_TIMEOUT_S, "client start")
            break
        except Exception as exc:
            last = exc
    else:
        raise RuntimeError(f"could not replace the stuck LocalCluster in {attempts} attempts: "
                           f"{last}") from last
    abandon_cluster(client, cluster)
    # no nanny at start (a worker killed while the cluster starts would fail the start): the
    # watch brings the new cluster to strength
    new.scale(wanted)
    return new_client, new


def _record_lost(store: Store, key: str, sc: Scene, exc: BaseException, attempts: int) -> dict:
    reason = (f"worker lost in {attempts} submissions: {type(exc).__name__}: {exc}")
    with store.lock(key) as mine:
        if mine and store.status(key) not in ("ok", "warning"):
            store.write(key, failed_document(sc.method, sc.to_dict(), reason))
    return {"key": key, "outcome": "failed", "reason": reason, "wall_s": 0.0, "resumed": False}


def run_sweep(scenes: Sequence[Scene], store: str | Path, *, scheduler: str | None = None,
              client=None, n_workers: int | None = None, retry_failed: bool = False,
              checkpoint_every: float | None = None, overlap_tolerance: int | None = 0,
              keep_checkpoints: bool = False, progress: bool | None = None) -> SweepReport:
    """Compute every scene into ``store``, skipping finished points, resuming interrupted ones.

    Parameters
    ----------
    scenes : sequence of Scene
        The state points (any method's scene class; ``scene.method`` picks the engine).
    store : path
        The store directory (shared by all workers: a shared file system for remote clusters).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a LocalCluster.
    client : distributed.Client, optional
        Use this client instead (overrides ``scheduler``).
    n_workers : int, optional
        Workers of the LocalCluster (default one per core).
    retry_failed : bool
        Recompute points stored as failed.
    checkpoint_every : float, optional
        EDMD checkpoint interval in collisions per particle (default produce/10).
    overlap_tolerance : int or None
        EDMD points with more overlapping collisions are stored as failed (None: never).
    keep_checkpoints : bool
        Keep ``<hash>.ck`` after a point finishes.
    progress : bool, optional
        tqdm bar on stderr (points done / failed / remaining); default when stderr is a terminal.
    """
    try:
        from distributed import Client
        from distributed.utils import TimeoutError as DaskTimeoutError
    except ImportError as exc:  # the [dask] extra is optional
        from hybridshear.errors import InputError
        raise InputError(f"sweep needs Dask ({exc.name or exc} cannot be imported); allowed "
                         "after pip install 'hybridshear[dask]'") from None
    store = Store(store)
    t0 = time.perf_counter()
    todo: dict[str, Scene] = {}
    rep = SweepReport(store=store.root, points=0)
    bad = []
    seen: set[str] = set()
    for sc in scenes:
        d = sc.to_dict()
        key = scene_hash(d)
        if key in seen:  # a point listed twice is one point (done or not)
            continue
        seen.add(key)
        rep.points += 1
        st = store.status(key)
        if st == "bad":
            bad.append(key)
        if st in ("ok", "warning"):  # a warning point is done: its checks are its verdict
            rep.skipped += 1
            rep.skipped_warning += st == "warning"
        elif st == "failed" and not retry_failed:
            rep.skipped_failed += 1
        else:
            todo[key] = sc
    if todo:  # a read-only store: one line now, not a traceback from every worker later
        store.check_writable()
    for key in bad:
        with store.lock(key) as mine:
            if mine:  # (a busy point is being recomputed by its owner, who moves it aside)
                _, b = store.inspect(key)
                if b is not None:
                    rep.quarantined.append((b, store.quarantine(key, b)))
    # progress None: tqdm decides (a bar only when stderr is a terminal)
    bar = tqdm(total=rep.points, initial=rep.skipped + rep.skipped_failed, unit="pt",
               desc="sweep", file=sys.stderr, disable={True: False, False: True}.get(progress),
               leave=True)

    def post(step: int = 0):
        if not bar.disable:
            bar.set_postfix_str(f"done {rep.skipped + rep.ok + rep.warning}, failed "
                                f"{rep.skipped_failed + rep.failed}, remaining "
                                f"{rep.points - bar.n - step}", refresh=False)
        bar.update(step)
    post()
    own_cluster = None
    own_client = None
    try:
        if todo:
            if client is None:
                if scheduler:
                    own_client = client = Client(scheduler, timeout="30s")
                else:
                    own_cluster = start_local_cluster(n_workers)
                    own_client = client = Client(own_cluster)
            rep.workers = len(client.scheduler_info().get("workers", {}))
            wanted = len(own_cluster.worker_spec) if own_cluster is not None else 0
            attempts: dict[str, int] = {}

            generation = [0]

            def submit(key: str, count: bool = True):
                if count:
                    attempts[key] = attempts.get(key, 0) + 1
                sc = todo[key]
                return client.submit(run_point, sc.method, sc.to_dict(), str(store.root.resolve()),
                                     retry_failed=retry_failed, checkpoint_every=checkpoint_every,
                                     overlap_tolerance=overlap_tolerance,
                                     keep_checkpoint=keep_checkpoints,
                                     key=f"hybridshear-{key}-{attempts[key]}-{generation[0]}",
                                     pure=False)

            pending = {submit(key): key for key in todo}
            watch = WorkerWatch(client, own_cluster, wanted)
            while pending:
                # the futures' own state, read here: no round trip through the event loop (a
                # distributed.wait's timeout runs on the loop, and a busy loop held the watch)
                done = [f for f in pending if f.done()]
                if not done:
                    time.sleep(WATCH_INTERVAL_S)
                if watch.check():
                    # no worker for NO_WORKER_REBUILD_S: a new cluster, every pending point again
                    # (they resume from their checkpoints; the old workers are killed first, so
                    # no point's lock is held by them)
                    restarts = watch.restarts
                    own_client, own_cluster = replace_cluster(own_client, own_cluster, wanted)
                    client = own_client
                    generation[0] += 1
                    rep.cluster_restarts += 1
                    keys = list(pending.values())
                    pending = {submit(k, count=False): k for k in keys}
                    watch = WorkerWatch(client, own_cluster, wanted)
                    watch.restarts = restarts
                    continue
                for fut in done:
                    key = pending.pop(fut)
                    try:
                        # a finished task whose worker dies before its summary is fetched is
                        # computed again: keep watching the workers meanwhile
                        summ = fut.result(timeout=WATCH_INTERVAL_S)
                    except (TimeoutError, DaskTimeoutError):
                        pending[fut] = key
                        continue
                    except Exception as exc:  # the worker died (KilledWorker) or lost the task
                        fut.release()
                        if attempts[key] <= MAX_RESUBMITS:
                            # not the point's fault: resubmit; it resumes from its checkpoint
                            pending[submit(key)] = key
                            rep.resubmitted += 1
                            continue
                        summ = _record_lost(store, key, todo[key], exc, attempts[key])
                    fut.release()
                    if summ["outcome"] in ("done", "done-warning"):
                        rep.skipped += 1
                        rep.skipped_warning += summ["outcome"] == "done-warning"
                    elif summ["outcome"] == "done-failed":
                        rep.skipped_failed += 1
                    else:
                        rep.summaries.append(summ)
                    post(1)
            rep.worker_restarts = watch.restarts
    finally:
        bar.close()
        interrupted = isinstance(sys.exc_info()[1], KeyboardInterrupt)
        pids = _worker_pids(own_cluster) if own_cluster is not None else []
        if own_client is not None:
            if interrupted:  # (the cluster may be half started: a failed close says nothing)
                _quiet_teardown()
                with contextlib.suppress(Exception):
                    own_client.close(timeout=ABANDON_TIMEOUT_S)
            else:
                own_client.close()
        if own_cluster is not None:
            if interrupted:
                close_interrupted(own_cluster)
            else:
                own_cluster.close()
                reap_children(pids)
    rep.wall_s = time.perf_counter() - t0
    return rep
