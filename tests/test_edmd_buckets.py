"""The bucket event queue (hybridshear.edmd.buckets): exact order against a sorted reference,
and the engine with it: the same trajectory as with the heap, checkpoints resuming exactly."""
import numpy as np
import pytest

from hybridshear.edmd import Simulation
from hybridshear.edmd import buckets as B
from hybridshear.edmd import simulation as S
from hybridshear.io.checkpoint import CheckpointError
from hybridshear.scene import Scene


def _queue(key, now=0.0):
    n = key.shape[0]
    a = B.bq_arrays(n)
    args = (a["qt"], a["qnx"], a["qpv"], a["wh"], a["bh"], a["qs"], a["qf"])
    B.bq_build(now, key, np.arange(n), *args)
    return args


def _top(args):
    qt, wh = args[0], args[3]
    return int(wh[0]), float(qt[wh[0]])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_queue_hands_out_the_earliest_event_under_random_updates(seed):
    # an event loop's traffic: the top moves into the future, a random partner gets a new
    # time anywhere ahead (near, far, +inf, equal to another's); the reference is a plain
    # array whose minimum is the true next event
    rng = np.random.default_rng(seed)
    n = 3000
    ref = rng.exponential(1.0, n)
    ref[rng.integers(0, n, 20)] = np.inf
    args = _queue(ref.copy())
    now = 0.0
    for step in range(30000):
        i, t = _top(args)
        assert t == ref.min()
        assert ref[i] == t
        now = t
        for p in (i, int(rng.integers(n))):
            u = rng.random()
            if u < 0.02:
                k = np.inf
            elif u < 0.05:
                k = now + rng.exponential(50.0)  # the far future: the overflow
            elif u < 0.08:
                k = ref[int(rng.integers(n))]  # a tie (or +inf)
                k = max(k, now)
            else:
                k = now + rng.exponential(1.0)
            ref[p] = k
            B.bq_update(p, k, *args)
        if step % 5000 == 0:
            assert B.bq_check(*args)
    assert B.bq_check(*args)


def test_queue_pops_every_event_in_sorted_order():
    # popping (the top set to +inf) hands the times out sorted, across buckets and years
    rng = np.random.default_rng(5)
    n = 5000
    key = np.concatenate([rng.exponential(1.0, n - 100), 1e3 + rng.random(100)])
    args = _queue(key.copy())
    out = []
    for _ in range(n):
        i, t = _top(args)
        out.append(t)
        B.bq_update(i, np.inf, *args)
    assert out == sorted(key.tolist())
    i, t = _top(args)
    assert t == np.inf


def test_queue_of_events_at_one_time_and_at_inf():
    # every event at one time (the window holds them all), then all at +inf
    n = 2000
    args = _queue(np.full(n, 0.5))
    assert B.bq_check(*args)
    seen = set()
    for _ in range(n):
        i, t = _top(args)
        assert t == 0.5
        seen.add(i)
        B.bq_update(i, np.inf, *args)
    assert len(seen) == n
    assert _top(args)[1] == np.inf
    assert B.bq_check(*args)


def _scene(**kw):
    base = dict(phi=0.5, e_n=0.9, n_particles=500, equilibrate=20, produce=40, n_blocks=4,
                collapse_guard="none", seed=3)
    base.update(kw)
    return Scene(**base)


def _final_state(sim):
    o = np.argsort(sim.s["label"])
    return sim.s["hot"][o].copy(), sim.s["omg"][o].copy()


@pytest.fixture
def buckets_from(monkeypatch):
    """Set the size from which the engine uses the bucket queue."""
    def set_(n):
        monkeypatch.setattr(S, "BUCKET_MIN_N", n)
    return set_


@pytest.mark.parametrize("kw", [dict(), dict(e_n=1.0, shear_rate=0.0, phi=0.45),
                                dict(e_t=0.5, phi=0.45)])
def test_bucket_queue_gives_the_heap_trajectory(buckets_from, kw):
    # the queue only orders the events: with the earliest always handed out the trajectory is
    # the heap's bit for bit until two events share a time, where the queues may pick another
    # of them (test_queues_differ_only_at_events_of_equal_times); these runs meet no tie that
    # changes their course, which the comparison below checks
    runs = []
    for threshold in (10 ** 9, 0):
        buckets_from(threshold)
        sim = Simulation(_scene(**kw))
        assert (sim.s["bh"].shape[0] > 0) == (threshold == 0)
        sim.advance_collisions(20_000)  # (rebases and re-sorts on the way)
        assert sim.s["cnt"][S.L.C_REBASE] > 0
        runs.append(_final_state(sim))
        if threshold == 0:
            e = sim.s
            assert B.bq_check(e["qt"], e["qnx"], e["qpv"], e["wh"], e["bh"], e["qs"], e["qf"])
    for a, b in zip(*runs):
        assert np.array_equal(a, b)


def test_bucket_queue_checkpoint_resumes_bit_identically(buckets_from, tmp_path):
    buckets_from(0)
    scene = _scene(n_particles=256, produce=30)
    ref = Simulation(scene).run(progress=False)
    ck = tmp_path / "run.ck"
    first = Simulation(scene)
    assert first.s["bh"].shape[0] > 0
    stop = first.plan.blocks[1] + 777
    part = first.run(checkpoint=ck, checkpoint_every=5, progress=False, stop_after=stop)
    assert part["status"] == "failed"
    resumed = Simulation.from_checkpoint(ck)
    assert resumed.s["bh"].shape[0] > 0
    doc = resumed.run(progress=False)
    assert doc["observables"] == ref["observables"]
    assert doc["diagnostics"]["time"] == ref["diagnostics"]["time"]


def _next_event(sim):
    """(original number, time) of the next event of either queue."""
    s = sim.s
    i = s["wh"][0] if s["bh"].shape[0] > 0 else s["heap"][0]
    return int(s["label"][i]), float(sim.event_times()[i])


def test_queues_differ_only_at_events_of_equal_times(buckets_from):
    # event by event: both queues hand out the same event until two events share a time (a
    # pair's two predictions of their collision often agree to the last bit); there each may
    # pick another of the tied particles, and the runs part
    from hybridshear.edmd import kernel as K
    sims = []
    for threshold in (10 ** 9, 0):
        buckets_from(threshold)
        sims.append(Simulation(_scene(n_particles=108, seed=3)))
    for step in range(20_000):
        a, b = _next_event(sims[0]), _next_event(sims[1])
        if a != b:
            assert a[1] == b[1]  # the same time, another particle
            assert np.count_nonzero(sims[0].event_times() == a[1]) >= 2
            for x, y in zip(*(_final_state(s) for s in sims)):
                assert np.array_equal(x, y)  # the same state up to the tie
            return
        for sim in sims:
            events = int(sim.s["cnt"][S.L.C_EVENTS])
            K.run_events(2 ** 62, np.inf, events + 1, *sim.kstate)


def test_a_finite_event_after_a_year_of_inf_only_comes_first():
    # every event at +inf (a year of the overflow alone), then finite times: the window's top
    # must be the earliest of them, not one of the +inf events it holds
    rng = np.random.default_rng(7)
    n = 100
    ref = np.full(n, np.inf)
    args = _queue(ref.copy())
    B.bq_update(0, 5.0, *args)
    ref[0] = 5.0
    assert _top(args) == (0, 5.0)
    assert B.bq_check(*args)
    now = 5.0
    for step in range(3000):
        p = int(rng.integers(n))
        k = np.inf if rng.random() < 0.1 else now + rng.exponential(1.0)
        ref[p] = k
        B.bq_update(p, k, *args)
        i, t = _top(args)
        assert t == ref.min() and ref[i] == t
        now = min(t, now + 0.01) if t < np.inf else now
    assert B.bq_check(*args)


def test_check_refuses_inf_in_the_window_while_a_finite_event_waits():
    # the state the year of +inf left before the fix: +inf events in the window, a finite
    # one filed into a bucket
    n = 100
    args = _queue(np.full(n, np.inf))
    qt, qnx, qpv, wh, bh, qs, qf = args
    assert B.bq_check(*args)
    i = wh[qs[B.Q_WS] - 1]  # the window's last slot: removable without a sift
    qs[B.Q_WS] -= 1
    qt[i] = 5.0
    qf[B.Q_INVW] = 1.0 / qf[B.Q_W]  # (base 0: 5.0 falls into bucket 5)
    B._list_insert(i, 5, qnx, qpv, bh)
    assert B.FAULTS[B.bq_fault(*args)].startswith("an event at +inf in the window")


def _rewrite(src, dst, change):
    """Copy checkpoint ``src`` to ``dst`` with its arrays (writable copies) edited by
    ``change``."""
    from hybridshear.io.checkpoint import load_checkpoint, save_checkpoint
    header, arrays = load_checkpoint(src, "edmd")[:2]
    arrays = {k: np.array(v) for k, v in arrays.items()}
    change(arrays)
    save_checkpoint(dst, "edmd", header, arrays)


def _rows(arrays):
    """qt, qnx, qpv: views of a checkpoint's queue rows."""
    r = arrays["qrec"]
    return r.view("f8")[:, 0], r[:, 2], r[:, 3]


def _window(arrays):
    return arrays["wh"][:arrays["qs"][B.Q_WS]]


def _listed(arrays):
    """(particle, bucket) of the head of the first non-empty bucket (not the overflow)."""
    bh = arrays["bh"]
    b = next(b for b in range(bh.shape[0] - 1) if bh[b] >= 0)
    return int(bh[b]), b


def _set(name, slot, value):
    def change(a):
        a[name][slot] = value
    return change


def _n(a):
    return a["qrec"].shape[0]


CORRUPT = {
    "bucket count": lambda a: _set("qs", B.Q_NB, a["qs"][B.Q_NB] + 1)(a),
    "current bucket": _set("qs", B.Q_CUR, -1),
    "window size": lambda a: _set("qs", B.Q_WS, _n(a) + 1)(a),
    "events per bucket": _set("qs", B.Q_PER, 0),
    "prefetch cursor": lambda a: _set("qs", B.Q_PF, _n(a))(a),
    "width nan": _set("qf", B.Q_W, np.nan),
    "width 0": _set("qf", B.Q_W, 0.0),
    "1/w not 1/w": lambda a: _set("qf", B.Q_INVW, 2.0 / a["qf"][B.Q_W])(a),
    "stale window slot": lambda a: _set("wh", _n(a) - 1, _n(a))(a),
    "window twice": lambda a: _set("wh", 1, a["wh"][0])(a),
    "window event late": lambda a: _rows(a)[0].__setitem__(_window(a)[0], 1e9),
    "bucket head": lambda a: _set("bh", _listed(a)[1], _n(a))(a),
    "list link": lambda a: _rows(a)[1].__setitem__(_listed(a)[0], _n(a)),
    "back link": lambda a: _rows(a)[2].__setitem__(_listed(a)[0],
                                                   -2 - a["bh"].shape[0] - 5),
    "list event early": lambda a: _rows(a)[0].__setitem__(_listed(a)[0], -1e9),
}


@pytest.fixture(scope="module")
def bucket_checkpoint(tmp_path_factory):
    """A checkpoint of a bucket-queue run (N = 256, the threshold forced to 0)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(S, "BUCKET_MIN_N", 0)
        sim = Simulation(_scene(n_particles=256))
        sim.advance_collisions(1500)  # (before the end of equilibration)
        ck = tmp_path_factory.mktemp("bq") / "good.ck"
        sim.save(ck)
    return ck


@pytest.mark.parametrize("kind", sorted(CORRUPT))
def test_a_corrupt_bucket_queue_is_refused(buckets_from, bucket_checkpoint, tmp_path, kind):
    buckets_from(0)
    same = tmp_path / "same.ck"
    _rewrite(bucket_checkpoint, same, lambda a: None)
    assert Simulation.from_checkpoint(same).s["bh"].shape[0] > 0  # unchanged: it loads
    bad = tmp_path / "bad.ck"
    _rewrite(bucket_checkpoint, bad, CORRUPT[kind])
    with pytest.raises(CheckpointError, match="bucket queue inconsistent"):
        Simulation.from_checkpoint(bad)


def test_a_heap_that_is_no_permutation_is_refused(buckets_from, tmp_path):
    buckets_from(10 ** 9)
    sim = Simulation(_scene(n_particles=256))
    sim.advance_collisions(1000)
    ck = tmp_path / "heap.ck"
    sim.save(ck)
    _rewrite(ck, ck, lambda a: _set("heap", 1, a["heap"][0])(a))
    buckets_from(0)
    with pytest.raises(CheckpointError, match="no permutation"):
        Simulation.from_checkpoint(ck)


def test_a_hot_array_of_another_type_is_refused_by_its_type(tmp_path):
    sim = Simulation(_scene(n_particles=256))
    sim.advance_collisions(200)
    ck = tmp_path / "f32.ck"
    sim.save(ck)
    _rewrite(ck, ck, lambda a: a.update(hot=a["hot"].astype(np.float32)))
    with pytest.raises(CheckpointError, match="array 'hot' is float32"):
        Simulation.from_checkpoint(ck)


def _assert_same(sim, res):
    for a, b in zip(_final_state(sim), _final_state(res)):
        assert np.array_equal(a, b)


def _resumed_like_uninterrupted(buckets_from, tmp_path, save_from, load_from,
                                change=lambda a: None, setup=lambda: None):
    """Save a run of queue threshold ``save_from``, edit the checkpoint's arrays by
    ``change``, load it at ``load_from`` (after ``setup``), go on in both: both
    simulations."""
    buckets_from(save_from)
    sim = Simulation(_scene(n_particles=256))
    sim.advance_collisions(2000)
    ck = tmp_path / "q.ck"
    sim.save(ck)
    _rewrite(ck, ck, change)
    sim.advance_collisions(5000)
    buckets_from(load_from)
    setup()
    res = Simulation.from_checkpoint(ck)
    res.advance_collisions(5000)
    return sim, res


@pytest.mark.parametrize("save_from, load_from", [(0, 10 ** 9), (10 ** 9, 0)])
def test_a_checkpoint_of_the_other_queue_is_rebuilt(buckets_from, tmp_path, save_from,
                                                     load_from):
    sim, res = _resumed_like_uninterrupted(buckets_from, tmp_path, save_from, load_from)
    assert (sim.s["bh"].shape[0] > 0) == (save_from == 0)
    assert (res.s["bh"].shape[0] > 0) == (load_from == 0)
    _assert_same(sim, res)


def test_a_bucket_queue_of_other_bucket_count_is_rebuilt(buckets_from, monkeypatch, tmp_path):
    saved_count = B.bucket_count(256)

    def more_buckets():
        monkeypatch.setattr(B, "bucket_count", lambda n, per=B.PER_BUCKET: 2 * saved_count)
    sim, res = _resumed_like_uninterrupted(buckets_from, tmp_path, 0, 0, setup=more_buckets)
    assert sim.s["bh"].shape[0] == saved_count + 1
    assert res.s["bh"].shape[0] == 2 * saved_count + 1
    e = res.s
    assert B.bq_check(e["qt"], e["qnx"], e["qpv"], e["wh"], e["bh"], e["qs"], e["qf"])
    _assert_same(sim, res)


def test_heap_checkpoint_resumes_into_the_bucket_queue(buckets_from, tmp_path):
    # a checkpoint of a version before the bucket queue (heap arrays, no queue rows) of a size
    # that now uses it: its events are filed into buckets, the run continues as it would have
    # with the heap
    def before_buckets(a):
        for k in S.QUEUE:
            del a[k]
    sim, res = _resumed_like_uninterrupted(buckets_from, tmp_path, 10 ** 9, 0,
                                           change=before_buckets)
    assert res.s["bh"].shape[0] > 0 and res.s["heap"].shape[0] == 0
    _assert_same(sim, res)


def test_binary_heap_checkpoint_resumes_into_the_bucket_queue(buckets_from, tmp_path):
    # a checkpoint of the binary heap: event times ``ev_t`` by particle, no heap keys, no
    # queue rows
    def binary(a):
        ev_t = np.full(a["heap"].shape[0], np.inf)
        ev_t[a["heap"]] = a["hkey"]
        for k in S.QUEUE + ("hkey",):
            del a[k]
        a["ev_t"] = ev_t
    sim, res = _resumed_like_uninterrupted(buckets_from, tmp_path, 10 ** 9, 0, change=binary)
    assert res.s["bh"].shape[0] > 0 and res.s["heap"].shape[0] == 0
    _assert_same(sim, res)
