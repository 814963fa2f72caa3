"""A bucket event queue for large N: one scheduled event per particle, amortised O(1) per update
(G. Paul, J. Comput. Phys. 221, 615 (2007); as in F. Smallenburg, EPJE 45, 22 (2022)).

Time from ``qf[Q_BASE]`` on is cut into ``nb`` buckets of width w.  With x = (t − base)/w the
event of time t belongs to

* the *window* when x < cur + 1 (``cur`` the current bucket): a 4-ary min-heap of the few events
  of the current bucket, which hands out the earliest;
* bucket ⌊x⌋ when cur + 1 ≤ x < nb: an unsorted doubly linked list;
* the *overflow* list (bucket nb) otherwise (the far future, +inf).

x is monotone in t, so every event outside the window is later than every event in it: the
window's top is the true earliest event (exact order; ties in time are resolved by the window
heap, as in the 4-ary heap of :mod:`hybridshear.edmd.calendar`, so only equal times may pop
in another order than there).  When the window runs empty the next non-empty bucket is poured
into it; after the last bucket a new *year* starts at the overflow's earliest event, with w set
from the rate of window insertions in the year before (about ``PER_BUCKET`` a bucket), and
the overflow is dealt out again.

Arrays (``n`` particles): ``qt[i]`` the time of i's event; ``qnx[i]`` its window slot or the
next particle of its list; ``qpv[i]`` −1 in the window, the previous particle of its list, or
−2 − b at the head of bucket b; ``wh`` the window heap (particle of every slot, capacity n:
every event may share one time); ``bh`` the heads of the nb buckets and the overflow.
``qs`` = [cur, window size, nb, window insertions this year, prefetch cursor, events a
bucket aimed at]; ``qf`` = [base, 1/w, w, start of
the year].
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybridshear.edmd.prefetch import prefetch

Q_CUR, Q_WS, Q_NB, Q_INS, Q_PF, Q_PER = range(6)
N_QS = 6
Q_BASE, Q_INVW, Q_W, Q_YEAR = range(4)
N_QF = 4
#: children per window-heap node
ARITY = 4
#: events per bucket the width aims at (the window heap holds about this many)
PER_BUCKET = 64
#: the buckets of a year span about this many mean times ahead of an event (the rest overflow)
YEAR_SPAN = 4.0


@njit(cache=True, error_model="numpy", inline="always")
def _seat(wh, qnx, s, i):
    """Particle i into window slot s."""
    wh[s] = i
    qnx[i] = s


@njit(cache=True, error_model="numpy", inline="always")
def _sift_up(wh, qnx, qt, s, i, k):
    """Move particle i with key k from window slot s towards the root to its place (the keys
    are read through the particles, ``qt[wh[s]]``: the window holds few events, whose records
    stay in the cache, and a key per slot would cost 8 bytes a particle more)."""
    while s > 0:
        parent = (s - 1) // ARITY
        q = wh[parent]
        if qt[q] <= k:
            break
        _seat(wh, qnx, s, q)
        s = parent
    _seat(wh, qnx, s, i)


@njit(cache=True, error_model="numpy", inline="always")
def _sift_down(wh, qnx, qt, ws, s, i, k):
    """Move particle i with key k from window slot s towards the leaves (window of ws slots;
    of equal children the first is taken)."""
    while True:
        c = ARITY * s + 1
        if c >= ws:
            break
        m = c
        km = qt[wh[c]]
        for q in range(c + 1, min(c + ARITY, ws)):
            kq = qt[wh[q]]
            if kq < km:
                km = kq
                m = q
        if km >= k:
            break
        _seat(wh, qnx, s, wh[m])
        s = m
    _seat(wh, qnx, s, i)


@njit(cache=True, error_model="numpy", inline="always")
def _place(wh, qnx, qt, ws, s, i, k):
    """Put particle i (key k) into window slot s and restore heap order."""
    if s > 0 and qt[wh[(s - 1) // ARITY]] > k:
        _sift_up(wh, qnx, qt, s, i, k)
    else:
        _sift_down(wh, qnx, qt, ws, s, i, k)


@njit(cache=True, error_model="numpy", inline="always")
def _win_insert(i, qt, qnx, qpv, wh, qs):
    s = qs[Q_WS]
    qs[Q_WS] = s + 1
    qs[Q_INS] += 1
    qpv[i] = -1
    _sift_up(wh, qnx, qt, s, i, qt[i])


@njit(cache=True, error_model="numpy", inline="always")
def _win_remove(i, qt, qnx, wh, qs):
    s = qnx[i]
    ws = qs[Q_WS] - 1
    qs[Q_WS] = ws
    last = wh[ws]
    if last != i:
        _place(wh, qnx, qt, ws, s, last, qt[last])


@njit(cache=True, error_model="numpy", inline="always")
def _list_insert(i, b, qnx, qpv, bh):
    h = bh[b]
    qnx[i] = h
    qpv[i] = -2 - b
    if h >= 0:
        qpv[h] = i
    bh[b] = i


@njit(cache=True, error_model="numpy", inline="always")
def _list_remove(i, qnx, qpv, bh):
    p = qpv[i]
    q = qnx[i]
    if p >= 0:
        qnx[p] = q
    else:
        bh[-2 - p] = q
    if q >= 0:
        qpv[q] = p


@njit(cache=True, error_model="numpy", inline="always")
def _file(i, t, qt, qnx, qpv, wh, bh, qs, qf):
    """Put i (its event time t, not in any list or the window) where t belongs."""
    qt[i] = t
    x = (t - qf[Q_BASE]) * qf[Q_INVW]
    if x < qs[Q_CUR] + 1.0:
        _win_insert(i, qt, qnx, qpv, wh, qs)
    elif x < qs[Q_NB]:
        _list_insert(i, int(x), qnx, qpv, bh)
    else:  # (also +inf and nan)
        _list_insert(i, qs[Q_NB], qnx, qpv, bh)


@njit(cache=True, error_model="numpy", inline="always")
def bq_update(i, t, qt, qnx, qpv, wh, bh, qs, qf):
    """Give particle i the event time t (inlined into the event loop)."""
    x = (t - qf[Q_BASE]) * qf[Q_INVW]
    inside = x < qs[Q_CUR] + 1.0
    if qpv[i] == -1:
        if inside:
            qt[i] = t
            _place(wh, qnx, qt, qs[Q_WS], qnx[i], i, t)
            return
        _win_remove(i, qt, qnx, wh, qs)
    else:
        _list_remove(i, qnx, qpv, bh)
    _file(i, t, qt, qnx, qpv, wh, bh, qs, qf)
    if qs[Q_WS] == 0:
        bq_refill(qt, qnx, qpv, wh, bh, qs, qf)


@njit(cache=True, error_model="numpy")
def bq_refill(qt, qnx, qpv, wh, bh, qs, qf):
    """The window ran empty: pour the next non-empty bucket into it, or start a new year."""
    nb = qs[Q_NB]
    while qs[Q_WS] == 0:
        cur = qs[Q_CUR] + 1
        while cur < nb and bh[cur] < 0:
            cur += 1
        qs[Q_CUR] = cur
        if cur < nb:
            j = bh[cur]
            bh[cur] = -1
            while j >= 0:
                nx = qnx[j]
                _win_insert(j, qt, qnx, qpv, wh, qs)
                j = nx
            _aim(qnx, bh, qs)
            continue
        _new_year(qt, qnx, qpv, wh, bh, qs, qf)


@njit(cache=True, error_model="numpy", inline="always")
def _aim(qnx, bh, qs):
    """Point the prefetch cursor at the head of the next non-empty bucket (of the next few)."""
    nb = qs[Q_NB]
    c = qs[Q_CUR] + 1
    p = -1
    for b in range(c, min(c + 8, nb)):
        if bh[b] >= 0:
            p = bh[b]
            break
    qs[Q_PF] = p
    if p >= 0:
        prefetch(qnx, p, 0)


@njit(cache=True, error_model="numpy", inline="always")
def bq_step(qnx, qs):
    """One step of the prefetch cursor along the list of the bucket poured next: the list's
    records are loaded one event ahead each, instead of one after another when it is poured
    (a walk of a linked list waits for every load).  Only a hint: a cursor that a change of
    the lists sends astray costs a few useless prefetches."""
    p = qs[Q_PF]
    if p >= 0:
        p = qnx[p]
        qs[Q_PF] = p
        if p >= 0:
            prefetch(qnx, p, 0)


@njit(cache=True, error_model="numpy")
def _new_year(qt, qnx, qpv, wh, bh, qs, qf):
    """Every bucket is empty: start the buckets at the overflow's earliest event, the width
    from the rate of the year before, and deal out the overflow."""
    nb = qs[Q_NB]
    j = bh[nb]
    if j < 0:
        return  # nothing scheduled (no particles)
    tmin = np.inf
    while j >= 0:
        tmin = min(tmin, qt[j])
        j = qnx[j]
    ins = qs[Q_INS]
    if ins > 0 and tmin < np.inf and qf[Q_YEAR] < np.inf:  # (not after a year of +inf)
        w = qs[Q_PER] * (tmin - qf[Q_YEAR]) / ins
        w = min(max(w, 0.25 * qf[Q_W]), 4.0 * qf[Q_W])
        if w > 0.0 and w < np.inf:
            qf[Q_W] = w
            qf[Q_INVW] = 1.0 / w
    qs[Q_CUR] = 0
    qs[Q_INS] = 0
    qf[Q_YEAR] = tmin
    j = bh[nb]
    bh[nb] = -1
    if not (tmin < np.inf):
        # only events at +inf (or nan): all into the window, whose top the loop then refuses;
        # 1/w = 0 for the year sends a later finite event into the window (x = 0) and +inf
        # into the overflow (x = nan), so the window's top stays the earliest event
        qf[Q_BASE] = 0.0
        qf[Q_INVW] = 0.0
        while j >= 0:
            nx = qnx[j]
            _win_insert(j, qt, qnx, qpv, wh, qs)
            j = nx
        return
    qf[Q_BASE] = tmin
    qf[Q_INVW] = 1.0 / qf[Q_W]  # (after a year of +inf only)
    while j >= 0:
        nx = qnx[j]
        _file(j, qt[j], qt, qnx, qpv, wh, bh, qs, qf)
        j = nx


@njit(cache=True, error_model="numpy")
def bq_build(now, key, order, qt, qnx, qpv, wh, bh, qs, qf):
    """Fill the queue from scratch with the events ``key`` (particles filed in ``order``, so
    that the queue depends on the keys in that order only), the buckets starting at ``now``,
    the width set for about ``qs[Q_PER]`` events a bucket from the median time ahead."""
    n = key.shape[0]
    nb = bh.shape[0] - 1
    ahead = key[key < np.inf] - now
    w = 1.0
    if ahead.shape[0] > 0:
        med = np.median(ahead)
        # the events ahead thin out as exp(−τ/τ̄), τ̄ = median/ln 2: n/τ̄ events per unit time
        w = qs[Q_PER] * med / (math.log(2.0) * n)
    if not (w > 0.0 and w < np.inf):
        w = 1.0
    qf[Q_W] = w
    qf[Q_INVW] = 1.0 / w
    qf[Q_BASE] = now
    qf[Q_YEAR] = now
    qs[Q_CUR] = 0
    qs[Q_WS] = 0
    qs[Q_NB] = nb
    qs[Q_INS] = 0
    qs[Q_PF] = -1
    bh[:] = -1
    for q in range(n - 1, -1, -1):
        _file(order[q], key[order[q]], qt, qnx, qpv, wh, bh, qs, qf)
    if n > 0 and qs[Q_WS] == 0:
        bq_refill(qt, qnx, qpv, wh, bh, qs, qf)


def bucket_count(n: int, per: int = PER_BUCKET) -> int:
    """Buckets of a queue of n particles, ``per`` events a bucket: a year of about
    ``YEAR_SPAN`` mean times ahead."""
    return max(16, int(YEAR_SPAN * n / per))


def bq_arrays(n: int, per: int = PER_BUCKET) -> dict:
    """Fresh arrays of a queue of n particles (``qt`` at +inf), ``per`` events a bucket."""
    qs = np.zeros(N_QS, np.int64)
    qs[Q_PER] = per
    return {"qt": np.full(n, np.inf), "qnx": np.zeros(n, np.int32),
            "qpv": np.full(n, -1, np.int32), "wh": np.zeros(n, np.int32),
            "bh": np.full(bucket_count(n, per) + 1, -1, np.int32),
            "qs": qs, "qf": np.zeros(N_QF)}


#: what :func:`bq_fault` found wrong (its return value indexes this)
FAULTS = ("consistent",
          "qs/qf out of range (bucket count, current bucket, window size, prefetch cursor, "
          "events per bucket, width, base)",
          "a window slot holds no particle index",
          "a particle twice in the window, or its window links wrong",
          "the window is not a heap",
          "a window event lies beyond the current bucket",
          "a bucket head or list link is no particle index",
          "a particle twice in the lists, or a list's back links wrong",
          "a list event lies outside its bucket",
          "a particle is in neither the window nor a list",
          "an event at +inf in the window while a finite one waits outside it",
          "no event in the window")


@njit(cache=True, error_model="numpy")
def bq_fault(qt, qnx, qpv, wh, bh, qs, qf):
    """0 if the queue is consistent, else the index of the first fault found in
    :data:`FAULTS`.  Every index is checked before it is used, so that any contents of the
    arrays (e.g. of a foreign checkpoint) are safe to check: every particle exactly once in
    the window or in one list, the window a heap of events of the current bucket, every list
    well linked and of events of its bucket, the scalars in range (the arrays' lengths must
    agree: ``qnx``, ``qpv``, ``wh`` as ``qt``, ``qs`` and ``qf`` of their full length)."""
    n = qt.shape[0]
    nb = qs[Q_NB]
    cur = qs[Q_CUR]
    ws = qs[Q_WS]
    base, invw, w = qf[Q_BASE], qf[Q_INVW], qf[Q_W]
    if nb != bh.shape[0] - 1 or nb < 1 or not (0 <= cur <= nb) or not (0 <= ws <= n) \
            or qs[Q_PER] <= 0 or qs[Q_INS] < 0 or not (-1 <= qs[Q_PF] < n) \
            or not (0.0 < w < np.inf) or not (-np.inf < base < np.inf) \
            or qf[Q_YEAR] != qf[Q_YEAR] or qf[Q_YEAR] == -np.inf \
            or not (invw == 1.0 / w or (invw == 0.0 and base == 0.0)):
        return 1
    for s in range(n):
        if not (0 <= wh[s] < n):
            return 2
    seen = np.zeros(n, np.uint8)
    inf_in_window = False
    for s in range(ws):
        i = wh[s]
        if seen[i] or qpv[i] != -1 or qnx[i] != s:
            return 3
        seen[i] = 1
        if s > 0 and qt[wh[(s - 1) // ARITY]] > qt[i]:
            return 4
        if qt[i] < np.inf:
            if not ((qt[i] - base) * invw < cur + 1.0):
                return 5
        else:
            inf_in_window = True
    finite_outside = False
    for b in range(nb + 1):
        j = bh[b]
        prev = -2 - b
        if j < -1 or j >= n:
            return 6
        while j >= 0:
            if seen[j] or qpv[j] != prev:
                return 7
            seen[j] = 1
            x = (qt[j] - base) * invw
            if b < nb and not (b <= x < b + 1.0 and b > cur):
                return 8
            if b == nb and x < nb:
                return 8
            finite_outside = finite_outside or qt[j] < np.inf
            prev = j
            j = qnx[j]
            if j < -1 or j >= n:
                return 6
    for i in range(n):
        if not seen[i]:
            return 9
    if inf_in_window and finite_outside:
        return 10
    if n > 0 and ws == 0:
        return 11
    return 0


def bq_check(qt, qnx, qpv, wh, bh, qs, qf) -> bool:
    """True if the queue is consistent (:func:`bq_fault`)."""
    return bq_fault(qt, qnx, qpv, wh, bh, qs, qf) == 0
