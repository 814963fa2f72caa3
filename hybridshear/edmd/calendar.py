"""Event calendars holding one scheduled event per particle: an indexed 4-ary min-heap with the
keys stored in the heap (the kernel's below ``simulation.BUCKET_MIN_N`` particles; from there on
:mod:`hybridshear.edmd.buckets`) and a calendar queue (O(1) per event whatever N; measured
slower than the heap at N = 4000, kept with its test).

Every particle always has exactly one entry (its earliest predicted event, possibly at +inf), so
"pop" is "look at the top, process, re-key"; re-keying the heap is O(log N) (Smallenburg, EPJE 45, 22 (2022):
one event per particle with invalidation by collision counters).

Heap layout: slot s holds particle ``heap[s]`` with key ``hkey[s]`` (a copy of its event time),
``hpos[i]`` is the slot of particle i; the children of slot s are 4s + 1 … 4s + 4.  A sift reads
the keys of the four children from one contiguous run of ``hkey`` instead of chasing each child's
particle number into the event times, and the tree is half as deep as a binary one.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybridshear.edmd.prefetch import prefetch

#: children per heap node
ARITY = 4
#: the sift-down prefetches the next level from this many slots on (a smaller heap stays in
#: the core's cache, and the prefetches would cost more than they save)
PREFETCH_MIN_SLOTS = 16384


@njit(cache=True, error_model="numpy")
def heap_build_order(heap, hkey, hpos, key, order):
    """Build the heap from scratch starting from the slots filled in ``order`` (particle
    ``order[s]`` in slot s; ``key[i]`` the key of particle i).  The heap depends on the keys
    taken in that order only, not on the particles' numbers."""
    n = heap.shape[0]
    for s in range(n):
        heap[s] = order[s]
        hkey[s] = key[order[s]]
        hpos[order[s]] = s
    for s in range((n - 2) // ARITY, -1, -1):
        _sift_down(heap, hkey, hpos, s, heap[s], hkey[s])


@njit(cache=True, error_model="numpy")
def heap_build(heap, hkey, hpos, key):
    """Build the heap over all particles from scratch (O(N)), particle i in slot i first."""
    heap_build_order(heap, hkey, hpos, key, np.arange(heap.shape[0]))


@njit(cache=True, error_model="numpy", inline="always")
def _sift_up(heap, hkey, hpos, s, i, k):
    """Move particle i with key k from slot s towards the root to its place."""
    while s > 0:
        parent = (s - 1) // ARITY
        kp = hkey[parent]
        if kp <= k:
            break
        q = heap[parent]
        heap[s] = q
        hkey[s] = kp
        hpos[q] = s
        s = parent
    heap[s] = i
    hkey[s] = k
    hpos[i] = s


@njit(cache=True, error_model="numpy", inline="always")
def _sift_down(heap, hkey, hpos, s, i, k):
    """Move particle i with key k from slot s towards the leaves to its place (of equal
    children the first is taken).

    In a heap of ``PREFETCH_MIN_SLOTS`` or more, at every level the keys and particles of the
    grandchildren (16 consecutive slots, two
    cache lines of ``hkey`` and one of ``heap`` when aligned as :func:`heap_arrays` aligns
    them) are prefetched, so that in a heap larger than the cache the next level's misses
    overlap with this level's comparisons instead of following them."""
    n = heap.shape[0]
    far = n >= PREFETCH_MIN_SLOTS
    while True:
        c = ARITY * s + 1
        if c >= n:
            break
        if far:
            g = ARITY * c + 1
            prefetch(hkey, g, 0)
            prefetch(hkey, g, 64)
            prefetch(heap, g, 0)
        m = c
        km = hkey[c]
        for q in range(c + 1, min(c + ARITY, n)):
            kq = hkey[q]
            if kq < km:
                km = kq
                m = q
        if km >= k:
            break
        p = heap[m]
        heap[s] = p
        hkey[s] = km
        hpos[p] = s
        s = m
    heap[s] = i
    hkey[s] = k
    hpos[i] = s


@njit(cache=True, error_model="numpy", inline="always")
def heap_update(heap, hkey, hpos, i, k):
    """Give particle i the key k and restore heap order (inlined, with both sifts, into its
    callers: the event loop calls it about 2.5 times a collision)."""
    s = hpos[i]
    if s > 0 and hkey[(s - 1) // ARITY] > k:
        _sift_up(heap, hkey, hpos, s, i, k)
    else:
        _sift_down(heap, hkey, hpos, s, i, k)


def heap_arrays(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Zeroed ``heap`` (int32) and ``hkey`` (float64) of n slots, aligned so that the four
    children of a slot never straddle a cache line and the sixteen grandchildren fill whole
    lines: ``hkey[5]`` and ``heap[5]`` on 64-byte boundaries (slot s's grandchildren are
    16s + 5 … 16s + 20)."""
    out = []
    for dtype in (np.int32, np.float64):
        size = np.dtype(dtype).itemsize
        buf = np.zeros(n + 64 // size + 8, dtype)
        off = ((-(buf.ctypes.data + 5 * size)) % 64) // size
        out.append(buf[off:off + n])
    return out[0], out[1]


def heap_check(heap: np.ndarray, hkey: np.ndarray, key: np.ndarray) -> bool:
    """True if the heap property holds and the stored keys are the particles' keys (for
    tests)."""
    n = heap.shape[0]
    if not np.array_equal(hkey, key[heap]):
        return False
    for s in range(1, n):
        if hkey[(s - 1) // ARITY] > hkey[s]:
            return False
    return True


# ------------------------------------------------------------------------ calendar queue --
# A calendar queue (Brown, Commun. ACM 31, 1220 (1988); for event-driven MD: G. Paul, J. Comput.
# Phys. 221, 615 (2007)): bucket k holds the events with ⌊(t − base)/w⌋ ≡ k mod nb in a doubly
# linked list; the next event is the earliest of the current bucket's events of the current year,
# so that a pop scans a few events and an update is O(1), whatever N.  ``cqf`` = [base, w],
# ``cqi`` = [current bucket index (absolute), buckets nb]; ``cq_bin[i]`` is i's bucket (nb: the
# list of events at +inf).
CQ_BASE, CQ_WIDTH = 0, 1
CQ_CUR, CQ_NB = 0, 1


@njit(cache=True, error_model="numpy", inline="always")
def _cq_index(t, cqf):
    return int(math.floor((t - cqf[CQ_BASE]) / cqf[CQ_WIDTH]))


@njit(cache=True, error_model="numpy")
def cq_insert(i, key, cq_nxt, cq_prv, cq_bin, cq_head, cqf, cqi):
    t = key[i]
    nb = cqi[CQ_NB]
    if (t - cqf[CQ_BASE]) / cqf[CQ_WIDTH] < 1e18:  # else (+inf, or beyond int64) the far list
        k = _cq_index(t, cqf)
        if k < cqi[CQ_CUR]:
            k = cqi[CQ_CUR]  # rounding put it before the current bucket: it is due now
        b = k % nb
    else:
        b = nb
    h = cq_head[b]
    cq_nxt[i] = h
    cq_prv[i] = -1
    if h >= 0:
        cq_prv[h] = i
    cq_head[b] = i
    cq_bin[i] = b


@njit(cache=True, error_model="numpy")
def cq_remove(i, cq_nxt, cq_prv, cq_bin, cq_head):
    p = cq_prv[i]
    q = cq_nxt[i]
    if p >= 0:
        cq_nxt[p] = q
    else:
        cq_head[cq_bin[i]] = q
    if q >= 0:
        cq_prv[q] = p


@njit(cache=True, error_model="numpy")
def cq_update(i, key, cq_nxt, cq_prv, cq_bin, cq_head, cqf, cqi):
    """Move i to the bucket of its new ``key[i]``."""
    cq_remove(i, cq_nxt, cq_prv, cq_bin, cq_head)
    cq_insert(i, key, cq_nxt, cq_prv, cq_bin, cq_head, cqf, cqi)


@njit(cache=True, error_model="numpy")
def cq_top(key, cq_nxt, cq_head, cqf, cqi):
    """The particle with the earliest event (ties: the first in its bucket's list); -1 when
    every event is at +inf."""
    nb = cqi[CQ_NB]
    steps = 0
    while True:
        cur = cqi[CQ_CUR]
        j = cq_head[cur % nb]
        best = -1
        bt = np.inf
        while j >= 0:
            t = key[j]
            if t < bt and _cq_index(t, cqf) <= cur:
                bt = t
                best = j
            j = cq_nxt[j]
        if best >= 0:
            return best
        steps += 1
        if steps > nb:
            # a year without events: jump to the earliest one directly
            m = np.inf
            for b in range(nb):
                j = cq_head[b]
                while j >= 0:
                    if key[j] < m:
                        m = key[j]
                    j = cq_nxt[j]
            if not (m < np.inf):  # only the far list: its earliest
                j = cq_head[nb]
                best = j
                while j >= 0:
                    if key[j] < key[best]:
                        best = j
                    j = cq_nxt[j]
                return best
            cqi[CQ_CUR] = max(cur, _cq_index(m, cqf))
            steps = 0
        else:
            cqi[CQ_CUR] = cur + 1


@njit(cache=True, error_model="numpy")
def cq_build(now, key, order, cq_nxt, cq_prv, cq_bin, cq_head, cqf, cqi):
    """Fill the queue from scratch (particles inserted in ``order``) with the bucket width set
    from the events ahead: about two events per bucket near now."""
    n = key.shape[0]
    ahead = key[key < np.inf] - now
    # the median, not the mean: a few far events (slow particles' shell exits) must not widen
    # the buckets near now
    w = np.median(ahead) / n if ahead.shape[0] > 0 else 1.0
    cqf[CQ_WIDTH] = w if w > 0.0 else 1e-12
    cqf[CQ_BASE] = now
    cqi[CQ_CUR] = 0
    cq_head[:] = -1
    # insert in reverse, so that each bucket lists its events in ``order``
    for q in range(n - 1, -1, -1):
        cq_insert(order[q], key, cq_nxt, cq_prv, cq_bin, cq_head, cqf, cqi)
