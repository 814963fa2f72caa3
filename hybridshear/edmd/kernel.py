"""The event-driven loop: prediction, event processing and in-run accumulation (Numba).

State is held in named containers of arrays (:mod:`hybridshear.edmd.layout`: ``Particles``,
``Cells``, ``Events``, ``Tally``, ``Params``, and the slot names of the small arrays):

* ``pos, vel, omg`` (N, 3): position at the particle's own time ``tp`` (delayed states), lab-frame
  velocity, angular velocity.
* one scheduled event per particle (Smallenburg, Eur. Phys. J. E 45, 22 (2022)): its time (held
  only in the event queue: the particle's heap key ``hkey[hpos[i]]``, or ``qt[i]`` of the bucket
  queue from ``BUCKET_MIN_N`` particles on), ``ev_kind, ev_j`` (partner), ``ev_jc`` (the
  partner's collision counter when predicted; a mismatch at pop time means the event is
  stale).  The event is the earliest of the collisions with the
  particles of its neighbour list, its exit from its shell and the expiry ``tb + H`` of its list under shear
  (Lees–Edwards); the last two rebuild its list (:mod:`hybridshear.edmd.neighbours`).
* time is kept relative to ``clk[T_OFFSET]``; every ``fp[REBASE]`` time units all times are shifted
  back to 0 and δ is folded modulo L_x, so rounding does not grow with run length.

Kinetic stress is integrated exactly over each free flight: along a flight c_x(t) = v_x − γ̇ y(t)
changes linearly, c_y and c_z are constant.

Speed: the kernels use ``error_model="numpy"`` (a division by zero gives inf/nan, which the status
checks catch, instead of a test before every division), and the per-event loop
(:func:`_event_loop`) runs without Numba's reference counting, with the per-event helpers
(prediction, collision with its two advances, heap update, list rebuild) inlined into it: as
calls of their own they passed 13–20 arrays each (several scalars an array) and hid the loop's
invariant loads from the optimiser (about ×1.2 at N = 500 and 4000, ×1.15 at 32 000; the
rebuild ×1.04–1.06, :func:`rebuild`).  A prediction computes the roots
of all its partners in one vectorised loop over a small work buffer (:func:`pair_buffer`).  From
``PREFETCH_MIN_N`` particles on, the loop prefetches (:mod:`hybridshear.edmd.prefetch`) at the
end of every event the rows of the events ahead (:func:`_prefetch_ahead`: the next event's
particle's neighbours among them) and, before a collision, the hot rows of the partner's
neighbours, so that the predictions do not wait for their cache misses one after another.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybridshear.collide import GUARD_TC, GUARD_VELOCITY, apply_collision, velocity_restitution
from hybridshear.edmd import lees_edwards as LE
from hybridshear.edmd import neighbours as NB
from hybridshear.edmd.buckets import Q_WS, bq_build, bq_step, bq_update
from hybridshear.edmd.calendar import ARITY, heap_build_order, heap_update
from hybridshear.edmd.layout import (
    A_DE, A_GUARD, A_K, A_NCOLL, A_PC, A_Q6P, A_W, A_WW, A_Y6, C_BAD, C_CELL, C_COLL,
    C_EVENTS, C_GLOBAL, C_GUARD, C_HORIZON, C_INVALID, C_OVERLAPS, C_REBASE, C_STATUS, D_MAXOVERLAP,
    D_MINDIST, DELTA0, EN, ET, EV_COLLISION, EV_EXIT, EV_HORIZON, EV_NONE, GAMMA, GUARD, HORIZON, INERTIA,
    LX, LY, LZ, MEASURING, NBINS, NCX, NCY, NCZ, P_C2, P_CX, P_TIME, P_VX, P_WZ, REBASE, ROUGH,
    SKIN, ST_BADCONTACT, ST_COLLAPSE, ST_LISTFULL, ST_NAN, T_NOW, T_OFFSET, TC, V0,
    HOT_POS, HOT_TB, HOT_TP, HOT_VEL, WARM_ROW,
)
from hybridshear.edmd.prefetch import prefetch

INF = np.inf
#: a pair closer than d(1 − OVERLAP_TOL) at a collision counts as an overlap
OVERLAP_TOL = 1e-9
#: consecutive collisions of one particle closer than this in time count towards collapse
RAPID_DT = 1e-12
#: a colliding pair further apart than d(1 + CONTACT_TOL) is an internal error
CONTACT_TOL = 1e-6
#: the Lees–Edwards offset is folded back into [0, L_x) when it exceeds this many box lengths
FOLD_BOXES = 64.0
RAPID_MAX = 100000
#: the partners' rows are prefetched before a collision from this N on (below it the state
#: stays in the core's cache and the prefetches cost more than they save)
PREFETCH_MIN_N = 2048
#: from this N on (the state far larger than the core's cache) the next event's partners are
#: prefetched one event ahead and the heap around the partner's slot before a collision
PREFETCH_AHEAD_MIN_N = 16384
#: an event bound of run_events that is never reached
NO_LIMIT = 2 ** 62
#: a full list shrinks every shell by this factor (then all lists are rebuilt) ...
SKIN_SHRINK = 0.8
#: ... but not below this radius (then the run fails: the lists cannot hold the neighbours)
SKIN_MIN = 0.01


# ------------------------------------------------------------------------- prediction --
#: rows of the prediction's work buffer: separation, relative velocity, collision time
B_RX, B_RY, B_RZ, B_VX, B_VY, B_VZ, B_TC = range(7)


@njit(cache=True)
def pair_buffer(nbr):
    """The work buffer of :func:`predict` for neighbour lists ``nbr`` (one column a partner),
    also that of the list rebuild (:func:`~hybridshear.edmd.neighbours.relist`: its first four
    rows over ``LINK_CHUNK`` columns).  Eight columns more, so that no two rows lie a multiple
    of 4 KiB apart (a load would wait for a store to the other row: 4K aliasing)."""
    return np.empty((7, max(nbr.shape[1], NB.LINK_CHUNK) + 8))


@njit(cache=True, error_model="numpy", inline="always")
def _separations_sheared(i, m, t, xi, yi, zi, vxi, vyi, vzi, delta, hot, nbr, fp, buf):
    """The separations and relative velocities of i's m partners into ``buf`` under shear, the
    nearest image taken as :func:`~hybridshear.edmd.neighbours.separation` takes it but without
    branches (positions drift out of the box in x between rebuilds, so that many pairs need a
    wrap and the branches mispredict): sy = ±1 across the Lees–Edwards boundary (the same
    comparisons); the x and z wraps always applied, which changes nothing inside ±L/2 and can
    differ only for a pair L/2 apart (never listed).  The same values as the branches give.
    (Without shear the branches of ``separation`` are faster: this one, used there too, gave
    0.90-0.94x elastic.)"""
    lx = fp[LX]
    ly = fp[LY]
    lz = fp[LZ]
    ilx = 1.0 / lx
    ilz = 1.0 / lz
    gly = fp[GAMMA] * ly
    for k in range(m):
        j = nbr[i, k]
        dj = t - hot[j, HOT_TP]
        vxj = hot[j, HOT_VEL]
        vyj = hot[j, HOT_VEL + 1]
        vzj = hot[j, HOT_VEL + 2]
        rx = hot[j, HOT_POS] + vxj * dj - xi
        ry = hot[j, HOT_POS + 1] + vyj * dj - yi
        rz = hot[j, HOT_POS + 2] + vzj * dj - zi
        vx = vxj - vxi
        sy = (1.0 if ry > 0.5 * ly else 0.0) - (1.0 if ry < -0.5 * ly else 0.0)
        ry = ry - sy * ly
        rx = rx - sy * delta
        vx = vx - sy * gly
        rx = rx - lx * math.floor(rx * ilx + 0.5)
        rz = rz - lz * math.floor(rz * ilz + 0.5)
        buf[B_RX, k] = rx
        buf[B_RY, k] = ry
        buf[B_RZ, k] = rz
        buf[B_VX, k] = vx
        buf[B_VY, k] = vyj - vyi
        buf[B_VZ, k] = vzj - vzi


@njit(cache=True, error_model="numpy", inline="always")
def predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf):
    """Schedule particle i's earliest event from time t and return its time, the particle's
    new heap key (:func:`_predict`, specialised once for a sheared and once for a still box, so
    that each runs only its own image code).  Both are inlined into their callers (as calls
    they cost about a quarter of a prediction's time at N = 4000)."""
    if fp[GAMMA] > 0.0:
        return _predict_sheared(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk,
                                buf)
    return _predict_still(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf)


@njit(cache=True, error_model="numpy", inline="always")
def _predict_sheared(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf):
    return _predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf, True)


@njit(cache=True, error_model="numpy", inline="always")
def _predict_still(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf):
    return _predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf, False)


@njit(cache=True, error_model="numpy", inline="always")
def _predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk, buf, sheared):
    """Schedule particle i's earliest event from time t: a collision with a particle of its
    list (stable root of |r + v τ|² = 1, Bannerman et al. 2014: a pair at or inside contact that
    is approaching collides now, never at a negative time), its shell exit or its list expiry.

    The partners are read from the hot rows (position, velocity, own time: one cache line each)
    into the rows of ``buf`` (``pair_buffer``: separation, relative velocity, root), so that the
    roots are computed in one loop over contiguous arrays, several at a time (SIMD: square root
    and division dominate).  The root is computed for every partner and discarded afterwards
    when the pair recedes (b = r·v ≥ 0) or misses (discriminant ≤ 0): the arithmetic costs less
    than the mispredicted branches it replaces.  With q = |r|² − 1 ≤ 0 and b < 0 it gives τ = 0
    (collide now).  The earliest root is then taken in list order (ties: the first)."""
    di = t - hot[i, HOT_TP]
    vxi = hot[i, HOT_VEL]
    vyi = hot[i, HOT_VEL + 1]
    vzi = hot[i, HOT_VEL + 2]
    xi = hot[i, HOT_POS] + vxi * di
    yi = hot[i, HOT_POS + 1] + vyi * di
    zi = hot[i, HOT_POS + 2] + vzi * di
    delta = NB.image_offset(t, fp, clk)
    m = nn[i]
    if sheared:
        _separations_sheared(i, m, t, xi, yi, zi, vxi, vyi, vzi, delta, hot, nbr, fp, buf)
    else:
        for k in range(m):
            j = nbr[i, k]
            dj = t - hot[j, HOT_TP]
            vxj = hot[j, HOT_VEL]
            vyj = hot[j, HOT_VEL + 1]
            vzj = hot[j, HOT_VEL + 2]
            rx, ry, rz, vx, _ = NB.separation(hot[j, HOT_POS] + vxj * dj - xi,
                                              hot[j, HOT_POS + 1] + vyj * dj - yi,
                                              hot[j, HOT_POS + 2] + vzj * dj - zi,
                                              vxj - vxi, delta, fp)
            buf[B_RX, k] = rx
            buf[B_RY, k] = ry
            buf[B_RZ, k] = rz
            buf[B_VX, k] = vx
            buf[B_VY, k] = vyj - vyi
            buf[B_VZ, k] = vzj - vzi
    for k in range(m):
        rx = buf[B_RX, k]
        ry = buf[B_RY, k]
        rz = buf[B_RZ, k]
        vx = buf[B_VX, k]
        vy = buf[B_VY, k]
        vz = buf[B_VZ, k]
        b = rx * vx + ry * vy + rz * vz
        q = rx * rx + ry * ry + rz * rz - 1.0
        disc = b * b - (vx * vx + vy * vy + vz * vz) * q
        tc = t + max(q, 0.0) / (math.sqrt(max(disc, 0.0)) - b)
        buf[B_TC, k] = INF if (b >= 0.0 or disc <= 0.0) else tc
    # the first earliest root by selects (where the minimum falls is random: a branch
    # would mispredict about ln m times)
    best_t = INF
    best_k = -1
    for k in range(m):
        tk = buf[B_TC, k]
        lt = tk < best_t
        best_k = k if lt else best_k
        best_t = tk if lt else best_t
    best_j = nbr[i, best_k] if best_k >= 0 else -1
    # the shell moves with the flow at its centre's height
    tb = hot[i, HOT_TB]
    cx = np.float64(ctr[i, 0])
    if sheared:
        cx += fp[GAMMA] * np.float64(ctr[i, 1]) * (t - tb)
    tx = NB.exit_time(xi - cx, yi - ctr[i, 1], zi - ctr[i, 2],
                      vxi - fp[GAMMA] * ctr[i, 1], vyi, vzi, t, fp)
    kind = EV_COLLISION
    if tx <= best_t:
        best_t = tx
        kind = EV_EXIT
    th = tb + fp[HORIZON]
    if th < best_t:
        best_t = max(th, t)
        kind = EV_HORIZON
    ev_kind[i] = kind if best_t < INF else EV_NONE
    ev_j[i] = best_j
    if best_j >= 0:
        ev_jc[i] = count[best_j]
    return best_t


@njit(cache=True, error_model="numpy", inline="always")
def _fold(i, t, pos, vel, img, fp, clk):
    """Bring particle i (its state at time t = tp[i]) back into the primary box."""
    ly = fp[LY]
    fy = math.floor(pos[i, 1] / ly)
    if fy != 0.0 and fp[GAMMA] > 0.0:
        # Lees–Edwards: out through the top, in at the bottom shifted by −δ with v_x − γ̇L_y
        sgn = 1 if fy > 0 else -1
        for _ in range(abs(int(fy))):
            pos[i, 1] -= sgn * ly
            LE.cross_y(pos, vel, i, sgn, LE.offset(t, fp, clk), fp)
            img[i, 1] += sgn
    elif fy != 0.0:
        pos[i, 1] -= fy * ly
        img[i, 1] += int(fy)
    for a in (0, 2):
        la = fp[LX + a]
        f = math.floor(pos[i, a] / la)
        if f != 0.0:
            pos[i, a] -= f * la
            img[i, a] += int(f)


@njit(cache=True, error_model="numpy", inline="always")
def rebuild(i, t, pos, vel, omg, tp, tb, tacc, nonaff, img, ctr, head, nxt, nbr, nn, acc, prof,
            cnt, fp, ip, clk, scratch, lbuf):
    """Particle i left its shell or its list expired: bring it to t, fold it into the box, give
    it a new shell and list.  Returns False when a list is full.  Inlined into the event loop
    with the whole list rebuild (as calls, each passing a dozen arrays or more, they cost 4-6 %
    of the run time: 1.036x elastic at N = 4000, 1.06x sheared φ 0.41 at N = 500)."""
    _advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip)
    _fold(i, t, pos, vel, img, fp, clk)
    return NB.relist(i, t, pos, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, lbuf)


@njit(cache=True, error_model="numpy")
def build_lists(t, P, C, T, Q):
    """Bring every particle to t, fold it into the box and build every shell and list from
    scratch (in the original particle order); a full list shrinks the shells (``fp[SKIN]``) and
    starts again.  Returns False when even the smallest shell overflows (status ST_LISTFULL)."""
    pos, vel, omg, tp, tacc, nonaff, img = P.pos, P.vel, P.omg, P.tp, P.tacc, P.nonaff, P.img
    acc, prof, cnt = T.acc, T.prof, T.cnt
    fp, ip, clk = Q.fp, Q.ip, Q.clk
    order = original_order(P.label)
    for i in order:
        advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip)
        _fold(i, t, pos, vel, img, fp, clk)
    while not NB.link_all(t, order, pos, C.ctr, C.head, C.nxt, C.nbr, C.nn, P.tb, cnt, fp, ip,
                          clk):
        cnt[C_GLOBAL] += 1
        fp[SKIN] *= SKIN_SHRINK
        if fp[SKIN] < SKIN_MIN:
            cnt[C_STATUS] = ST_LISTFULL
            return False
    return True


# ---------------------------------------------------------------------- accumulation --
@njit(cache=True, error_model="numpy")
def _flight_integrals(vx, vy, vz, y1, dt, gamma):
    """∫c_x, ∫c_x², over a flight of length dt starting at height y1 (c_x = v_x − γ̇ y)."""
    cx1 = vx - gamma * y1
    a = gamma * vy
    icx = cx1 * dt - 0.5 * a * dt * dt
    icx2 = cx1 * cx1 * dt - cx1 * a * dt * dt + a * a * dt * dt * dt / 3.0
    return icx, icx2


@njit(cache=True, error_model="numpy", inline="always")
def _bin_exit(t1, t2, y1, vy, bu, bw):
    """When a flight from height y1 at time t1 with velocity vy leaves the profile bin bu (of
    width bw, unwrapped); t2, the flight's end, when it moves parallel to the bins."""
    if vy > 0.0:
        return t1 + ((bu + 1) * bw - y1) / vy
    if vy < 0.0:
        return t1 + (bu * bw - y1) / vy
    return t2


@njit(cache=True, error_model="numpy")
def _account(i, t1, t2, pos, vel, omg, tp, acc, prof, fp, ip):
    """Add the part [t1, t2] of i's current flight to the block and profile accumulators."""
    dt = t2 - t1
    if dt <= 0.0:
        return
    gamma = fp[GAMMA]
    vx = vel[i, 0]
    vy = vel[i, 1]
    vz = vel[i, 2]
    y1 = pos[i, 1] + vy * (t1 - tp[i])
    icx, icx2 = _flight_integrals(vx, vy, vz, y1, dt, gamma)
    acc[A_K + 0] += icx2
    acc[A_K + 1] += vy * icx
    acc[A_K + 2] += vz * icx
    acc[A_K + 3] += vy * icx
    acc[A_K + 4] += vy * vy * dt
    acc[A_K + 5] += vy * vz * dt
    acc[A_K + 6] += vz * icx
    acc[A_K + 7] += vy * vz * dt
    acc[A_K + 8] += vz * vz * dt
    if ip[ROUGH] != 0:
        for a in range(3):
            acc[A_W + a] += omg[i, a] * dt
            for b in range(3):
                acc[A_WW + 3 * a + b] += omg[i, a] * omg[i, b] * dt
    # y-profiles: split the flight at bin edges (unwrapped bin index bu, folded modulo nbins)
    nb = ip[NBINS]
    bw = fp[LY] / nb
    bu = int(math.floor(y1 / bw))
    tb = _bin_exit(t1, t2, y1, vy, bu, bw)
    if tb >= t2 and 0 <= bu < nb:
        # the common case: the whole flight in one bin of the box (the loop below would give
        # the same sums: one piece of length dt from y1)
        prof[bu, P_TIME] += dt
        prof[bu, P_VX] += vx * dt
        prof[bu, P_C2] += icx2 + (vy * vy + vz * vz) * dt
        if ip[ROUGH] != 0:  # smooth spheres have no ω_z profile (omg is not read: one miss less)
            prof[bu, P_WZ] += omg[i, 2] * dt
        prof[bu, P_CX] += icx
        return
    ta = t1
    for _ in range(4 * nb + 8):
        if ta >= t2:
            break
        tb = _bin_exit(t1, t2, y1, vy, bu, bw)
        if tb > t2:
            tb = t2
        if tb > ta:
            d = tb - ta
            jcx, jcx2 = _flight_integrals(vx, vy, vz, y1 + vy * (ta - t1), d, gamma)
            b = bu % nb
            prof[b, P_TIME] += d
            # a particle outside the box (it is folded back at its next rebuild) counts as its
            # image inside: v_x − f γ̇ L_y, f = ⌊y/L_y⌋ (Lees–Edwards)
            prof[b, P_VX] += (vx - (bu // nb) * gamma * fp[LY]) * d
            prof[b, P_C2] += jcx2 + (vy * vy + vz * vz) * d
            if ip[ROUGH] != 0:
                prof[b, P_WZ] += omg[i, 2] * d
            prof[b, P_CX] += jcx
            ta = tb
        bu += 1 if vy > 0.0 else -1


@njit(cache=True, error_model="numpy")
def advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip):
    """Bring particle i's delayed state to time t, closing its flight in every accumulator."""
    _advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip)


@njit(cache=True, error_model="numpy", inline="always")
def _advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip):
    """:func:`advance`, inlined (into the collision)."""
    dt = t - tp[i]
    if dt <= 0.0:
        return
    if ip[MEASURING] != 0:
        _account(i, tacc[i], t, pos, vel, omg, tp, acc, prof, fp, ip)
        tacc[i] = t
    icx, _ = _flight_integrals(vel[i, 0], vel[i, 1], vel[i, 2], pos[i, 1], dt, fp[GAMMA])
    nonaff[i, 0] += icx
    nonaff[i, 1] += vel[i, 1] * dt
    nonaff[i, 2] += vel[i, 2] * dt
    for a in range(3):
        pos[i, a] += vel[i, a] * dt
    tp[i] = t


@njit(cache=True, error_model="numpy")
def close_block(t, P, T, Q):
    """Account every particle's running flight up to t without touching the trajectory state
    (in the original particle order, so that the sums do not depend on the spatial order)."""
    pos, vel, omg, tp, tacc = P.pos, P.vel, P.omg, P.tp, P.tacc
    acc, prof = T.acc, T.prof
    fp, ip = Q.fp, Q.ip
    for i in original_order(P.label):
        _account(i, tacc[i], t, pos, vel, omg, tp, acc, prof, fp, ip)
        tacc[i] = t


#: sqrt(13/4π (6−m)!/(6+m)!), m = 0..6: the Y_6m normalisation (eq. 3.4)
_Y6_NORM = np.array([math.sqrt(13.0 / (4.0 * math.pi) * math.factorial(6 - m)
                               / math.factorial(6 + m)) for m in range(7)])
#: P_6^m(x) = (1 − x²)^(m/2) · c_m · q_m(x) (Condon–Shortley phase) with the polynomials
#: q_0 = 231x⁶ − 315x⁴ + 105x² − 5, q_1 = x(33x⁴ − 30x² + 5), q_2 = 33x⁴ − 18x² + 1,
#: q_3 = x(11x² − 3), q_4 = 11x² − 1, q_5 = x, q_6 = 1 (from Rodrigues'
#: formula); ``_Y6_C[m]`` = c_m times the Y_6m normalisation
_Y6_C = _Y6_NORM * np.array([1.0 / 16.0, -21.0 / 8.0, 105.0 / 8.0, -315.0 / 2.0, 945.0 / 2.0,
                             -10395.0, 10395.0])
_C0, _C1, _C2, _C3, _C4, _C5, _C6 = (float(c) for c in _Y6_C)


@njit(cache=True, error_model="numpy")
def _bond_order(kx, ky, kz, acc):
    """Add the unit bond k to Σ Y_6m (m = 0..6, eq. 3.4) and Σ exp(6iθ) in the x–z plane
    (eq. 3.2).

    Closed forms, no square root, trigonometric call or recurrence: with x = cos ϑ = k_z,
    sin^m ϑ e^(imφ) = (k_x + i k_y)^m, so Y_6m = N_6m c_m q_m(k_z) (k_x + i k_y)^m with the
    polynomials of ``_Y6_C``; and exp(6iθ) = (k_x + i k_z)⁶ / (k_x² + k_z²)³.
    """
    x2 = kz * kz
    q = (_C0 * (((231.0 * x2 - 315.0) * x2 + 105.0) * x2 - 5.0),
         _C1 * kz * ((33.0 * x2 - 30.0) * x2 + 5.0),
         _C2 * ((33.0 * x2 - 18.0) * x2 + 1.0),
         _C3 * kz * (11.0 * x2 - 3.0),
         _C4 * (11.0 * x2 - 1.0),
         _C5 * kz,
         _C6)
    acc[A_Y6] += q[0]
    wr = 1.0  # (k_x + i k_y)^m by complex multiplication
    wi = 0.0
    for m in range(1, 7):
        wr, wi = wr * kx - wi * ky, wi * kx + wr * ky
        acc[A_Y6 + 2 * m] += q[m] * wr
        acc[A_Y6 + 2 * m + 1] += q[m] * wi
    rho2 = kx * kx + kz * kz
    if rho2 > 0.0:
        a2, b2 = kx * kx - kz * kz, 2.0 * kx * kz           # (k_x + i k_z)²
        a6 = a2 * (a2 * a2 - b2 * b2) - b2 * (2.0 * a2 * b2)  # Re (k_x + i k_z)⁶
        b6 = a2 * (2.0 * a2 * b2) + b2 * (a2 * a2 - b2 * b2)  # Im (k_x + i k_z)⁶
        r6 = 1.0 / (rho2 * rho2 * rho2)
        acc[A_Q6P] += a6 * r6
        acc[A_Q6P + 1] += b6 * r6



@njit(cache=True, error_model="numpy", inline="always")
def _collide(i, j, t, pos, vel, omg, tp, tacc, nonaff, tlast, rapid, count, acc, prof, cnt, diag,
             fp, ip, clk):
    """Collide i and j at time t (both brought to t first), count it and accumulate it
    (inlined into the event loop, with both advances: as calls they passed some 20 arrays
    each)."""
    _advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip)
    _advance(j, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip)
    # the nearest image of j at contact (Lees–Edwards offset of the contact time)
    rx, ry, rz, svx, _ = NB.separation(pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1],
                                       pos[j, 2] - pos[i, 2], 0.0,
                                       NB.image_offset(t, fp, clk), fp)
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    if r > 1.0 + CONTACT_TOL:
        cnt[C_STATUS] = ST_BADCONTACT
        cnt[C_BAD] = i
    if r < diag[D_MINDIST]:
        diag[D_MINDIST] = r
    if r < 1.0 - OVERLAP_TOL:
        cnt[C_OVERLAPS] += 1
        if 1.0 - r > diag[D_MAXOVERLAP]:
            diag[D_MAXOVERLAP] = 1.0 - r
    kx = rx / r
    ky = ry / r
    kz = rz / r
    e_n = fp[EN]
    e_t = fp[ET]
    guard = ip[GUARD]
    used = False
    if guard == GUARD_TC:
        if t - tlast[i] < fp[TC] or t - tlast[j] < fp[TC]:
            e_n = 1.0
            e_t = -1.0
            used = True
    elif guard == GUARD_VELOCITY:
        gn = (vel[i, 0] - vel[j, 0] - svx) * kx + (vel[i, 1] - vel[j, 1]) * ky \
            + (vel[i, 2] - vel[j, 2]) * kz
        if gn < fp[V0]:
            e_n = velocity_restitution(gn, e_n, fp[V0])
            used = True
    if used:
        cnt[C_GUARD] += 1
    jx, jy, jz, de, gn = apply_collision(vel, omg, i, j, kx, ky, kz, e_n, e_t, fp[INERTIA], svx)
    for p in (i, j):
        if t - tlast[p] < RAPID_DT:
            rapid[p] += 1
            if rapid[p] > RAPID_MAX:
                cnt[C_STATUS] = ST_COLLAPSE
                cnt[C_BAD] = p
        else:
            rapid[p] = 0
        tlast[p] = t
    count[i] += 1
    count[j] += 1
    cnt[C_COLL] += 1
    if ip[MEASURING] != 0:
        acc[A_NCOLL] += 1.0
        acc[A_DE] += de
        if used:
            acc[A_GUARD] += 1.0
        # (r_i − r_j) ⊗ J_i = −r k̂ ⊗ J, with |r| = d = 1 at contact
        jv = (jx, jy, jz)
        kv = (kx, ky, kz)
        for a in range(3):
            for b in range(3):
                acc[A_PC + 3 * a + b] -= kv[a] * jv[b]
        _bond_order(kx, ky, kz, acc)
    if not (math.isfinite(vel[i, 0]) and math.isfinite(vel[j, 0])):
        cnt[C_STATUS] = ST_NAN
        cnt[C_BAD] = i




@njit(cache=True, error_model="numpy")
def _rebase(P, C, E, Q):
    """Shift all times so that now is 0, fold δ back into [0, L_x) (separations are taken to
    the nearest image) and put the centres in the cells of the new epoch.  Leaves a bucket
    queue's times shifted but not its buckets' edges: only :func:`rebase`, which rebuilds it
    right after, calls this."""
    pos, tp, tb, tacc, tlast = P.pos, P.tp, P.tb, P.tacc, P.tlast
    hkey, qt = E.hkey, E.qt
    fp, ip, clk = Q.fp, Q.ip, Q.clk
    t0 = clk[T_NOW]
    n = pos.shape[0]
    for i in range(n):
        tp[i] -= t0
        tb[i] -= t0
        tacc[i] -= t0
        tlast[i] -= t0
    # (the heap's keys are the events' times; a bucket queue is rebuilt by :func:`rebase`)
    for s in range(hkey.shape[0]):
        hkey[s] -= t0
    for i in range(qt.shape[0]):
        qt[i] -= t0
    d = LE.offset(t0, fp, clk)
    lx = fp[LX]
    clk[DELTA0] = d - lx * math.floor(d / lx)
    clk[T_OFFSET] += t0
    clk[T_NOW] = 0.0
    NB.rekey(C.ctr, tb, C.head, C.nxt, fp, ip)


@njit(cache=True, error_model="numpy")
def rebase(P, C, E, Q):
    """Rebase the clock (:func:`_rebase`) and re-sort the particles (:func:`resort`), which
    rebuilds a bucket queue from the shifted times: the two always go together."""
    _rebase(P, C, E, Q)
    resort(P, C, E, Q)


@njit(cache=True, error_model="numpy")
def predict_all(t, P, C, E, Q):
    """Predict every particle's event from time t and rebuild the event queue, the heap or the
    bucket queue (:func:`build_queue`: as if the particles were in their original order, so
    that ties pop in the same order)."""
    pos, vel, tp, tb, count = P.pos, P.vel, P.tp, P.tb, P.count
    ev_kind, ev_j, ev_jc = E.ev_kind, E.ev_j, E.ev_jc
    fp, clk = Q.fp, Q.clk
    pbuf = pair_buffer(C.nbr)
    key = np.empty(pos.shape[0])
    for i in range(pos.shape[0]):
        key[i] = predict(i, t, P.hot, C.ctr, C.nbr, C.nn, ev_kind, ev_j, ev_jc, count, fp, clk,
                         pbuf)
    build_queue(t, key, P, E)


@njit(cache=True, error_model="numpy")
def build_queue(t, key, P, E):
    """Fill the queue in use (the heap, or the bucket queue when ``E.bh`` is not empty) with
    the event times ``key`` from time t, as if the particles were in their original order."""
    if E.bh.shape[0] > 0:
        bq_build(t, key, original_order(P.label), E.qt, E.qnx, E.qpv, E.wh, E.bh, E.qs, E.qf)
    else:
        heap_build_order(E.heap, E.hkey, E.hpos, key, original_order(P.label))


# ------------------------------------------------------------------------ spatial order --
@njit(cache=True, error_model="numpy")
def original_order(label):
    """Current indices of the particles in their original order: order[label[i]] = i."""
    order = np.empty(label.shape[0], np.int64)
    for i in range(label.shape[0]):
        order[label[i]] = i
    return order


@njit(cache=True, error_model="numpy")
def _permute(a, perm):
    """a[k] ← a[perm[k]] along the first axis."""
    tmp = a.copy()
    for k in range(perm.shape[0]):
        a[k] = tmp[perm[k]]


@njit(cache=True, error_model="numpy")
def _remap(a, inv):
    """Index values a ← inv[a] (negative entries mean none and stay)."""
    for k in range(a.shape[0]):
        if a[k] >= 0:
            a[k] = inv[a[k]]




@njit(cache=True, error_model="numpy")
def morton_cells(ip):
    """Cell ids in Morton (Z) order: the bits of (cx, cy, cz) interleaved, so that cells close in
    space are close in the order in all three directions."""
    ncx, ncy, ncz = ip[NCX], ip[NCY], ip[NCZ]
    code = np.empty(ncx * ncy * ncz, np.int64)
    for cx in range(ncx):
        for cy in range(ncy):
            for cz in range(ncz):
                m = 0
                for b in range(21):
                    m |= (((cx >> b) & 1) << (3 * b + 2)) | (((cy >> b) & 1) << (3 * b + 1)) \
                        | (((cz >> b) & 1) << (3 * b))
                code[(cx * ncy + cy) * ncz + cz] = m
    return np.argsort(code)


@njit(cache=True, error_model="numpy")
def resort(P, C, E, Q):
    """Renumber the particles in the Morton order of their centres' cells, so that neighbours in
    space are neighbours in memory as the run mixes them (the cost per event then stays flat in
    N).

    A pure relabelling: the heap keeps its shape and every cell list and neighbour list its
    order, so with the heap the events and their order are unchanged; ``P.label`` keeps each
    particle's original number.  A bucket queue is rebuilt (:func:`build_queue`, from now):
    the same events, but events of exactly equal times may then pop in another order.
    """
    n = P.pos.shape[0]
    head, nxt = C.head, C.nxt
    perm = np.empty(n, np.int64)
    k = 0
    for c in morton_cells(Q.ip):
        j = head[c]
        while j >= 0:
            perm[k] = j
            k += 1
            j = nxt[j]
    inv = np.empty(n, np.int64)
    for k in range(n):
        inv[perm[k]] = k
    _permute(P.hot, perm)  # pos, vel, tp, tb: its views
    _permute(P.omg, perm)
    _permute(P.nonaff, perm)
    _permute(P.tacc, perm)
    _permute(P.tlast, perm)
    _permute(P.rapid, perm)
    _permute(P.count, perm)
    _permute(P.img, perm)
    _permute(P.label, perm)
    _permute(C.ctr, perm)
    _permute(C.nxt, perm)
    _remap(C.nxt, inv)
    _remap(C.head, inv)
    _permute(C.nbr, perm)
    _permute(C.nn, perm)
    for i in range(n):
        for q in range(C.nn[i]):
            C.nbr[i, q] = inv[C.nbr[i, q]]
    _permute(E.ev_kind, perm)
    _permute(E.ev_j, perm)
    _remap(E.ev_j, inv)
    _permute(E.ev_jc, perm)
    if E.bh.shape[0] == 0:
        _permute(E.hpos, perm)
        _remap(E.heap, inv)
    else:
        _permute(E.qt, perm)
        build_queue(Q.clk[T_NOW], E.qt.copy(), P, E)


@njit(cache=True, error_model="numpy", inline="always")
def _prefetch_partners(i, hot, nbr, nn):
    """Prefetch the hot rows of the particles in i's neighbour list."""
    for k in range(nn[i]):
        prefetch(hot, nbr[i, k], 0)


@njit(cache=True, error_model="numpy", inline="always")
def _prefetch_slot(j, heap, hkey, hpos, bucketed, qnx):
    """Prefetch the heap around particle j's slot (its parent's and grandparent's keys, its
    children's keys and particles), which its re-keying reads after the collision; in a
    bucket queue j's record (time and link)."""
    if bucketed:
        prefetch(qnx, j, 0)
        return
    s = hpos[j]
    p = (s - 1) // ARITY
    prefetch(hkey, p, 0)
    prefetch(hkey, (p - 1) // ARITY, 0)
    prefetch(hkey, ARITY * s + 1, 0)
    prefetch(heap, ARITY * s + 1, 0)


@njit(cache=True, error_model="numpy", inline="always")
def _prefetch_row(p, hot, omg, tacc, nonaff, tlast, rapid, count, ctr, nbr, ev_kind, ev_j,
                  ev_jc, hpos, ip):
    """Prefetch every row of particle p that its event reads (hot, warm and centre rows, heap
    slot, list; the angular velocity of rough spheres).  The warm fields (``nonaff`` … ``nn``,
    :data:`~hybridshear.edmd.layout.WARM`) share one 64-byte row, which starts at ``nonaff``'s
    row; kept as separate arrays (not as the simulation lays them out) they are prefetched
    one by one."""
    prefetch(hot, p, 0)
    prefetch(nonaff, p, 0)
    prefetch(ctr, p, 0)
    if nonaff.strides[0] != WARM_ROW:
        prefetch(ev_kind, p, 0)
        prefetch(ev_j, p, 0)
        prefetch(ev_jc, p, 0)
        prefetch(count, p, 0)
        prefetch(tlast, p, 0)
        prefetch(rapid, p, 0)
        if ip[MEASURING] != 0:
            prefetch(tacc, p, 0)
    if ip[ROUGH] != 0:
        prefetch(omg, p, 0)
    prefetch(hpos, p, 0)
    prefetch(nbr, p, 0)
    prefetch(nbr, p, 64)


@njit(cache=True, error_model="numpy", inline="always")
def _prefetch_ahead(heap, hkey, hot, omg, tacc, nonaff, tlast, rapid, count, ctr, nbr, nn,
                    ev_kind, ev_j, ev_jc, hpos, ip, ahead, bucketed, qt, qnx, wh, qs):
    """Prefetch the rows of the events ahead while the heap is fresh: of the particle whose
    event comes after the next (the earliest child of the root; usually right), and of the
    partner of the next event (whose own rows were prefetched one event ago) and, with
    ``ahead``, the hot rows of the next event's list, or, when the next event rebuilds a list,
    the lists and rows of the neighbours it leaves.  The particles
    of successive events are scattered over the box: this way their cache misses overlap with
    an event's work instead of each stalling the event that needs them.  (A bucket queue: the
    same from its window, the particles' records in place of the heap slots, and one step of
    its prefetch cursor, :func:`~hybridshear.edmd.buckets.bq_step`.)"""
    if bucketed:
        bq_step(qnx, qs)
        ws = qs[Q_WS]
        m = wh[1] if ws > 1 else wh[0]  # (slot 1 of a window of one is stale)
        km = qt[m]
        for q in range(2, min(ARITY + 1, ws)):
            kq = qt[wh[q]]
            if kq < km:
                km = kq
                m = wh[q]
        a = wh[0]
        qrow = qnx
    else:
        n = heap.shape[0]
        m = 1
        km = hkey[1]
        for q in range(2, min(ARITY + 1, n)):
            if hkey[q] < km:
                km = hkey[q]
                m = q
        m = heap[m]
        a = heap[0]
        qrow = hpos
    _prefetch_row(m, hot, omg, tacc, nonaff, tlast, rapid, count, ctr, nbr, ev_kind,
                  ev_j, ev_jc, qrow, ip)
    if ev_kind[a] == EV_COLLISION:
        _prefetch_row(ev_j[a], hot, omg, tacc, nonaff, tlast, rapid, count, ctr, nbr,
                      ev_kind, ev_j, ev_jc, qrow, ip)
        if ahead:
            # a predicts again after its event, valid or not: its partners' hot rows now, a
            # whole event before they are read (a's list was prefetched one event ago)
            _prefetch_partners(a, hot, nbr, nn)
    else:
        for k in range(nn[a]):
            p = nbr[a, k]
            prefetch(nbr, p, 0)
            prefetch(nbr, p, 64)
            prefetch(hot, p, 0)
            prefetch(nn, p, 0)  # (its warm row)


@njit(cache=True, error_model="numpy", inline="always")
def _top(heap, hkey, qt, wh, bucketed):
    """The particle of the earliest event and its time: the heap's root, or the bucket
    queue's window's (:mod:`hybridshear.edmd.buckets`)."""
    if bucketed:
        i = wh[0]
        return i, qt[i]
    return heap[0], hkey[0]


@njit(cache=True, error_model="numpy", inline="always")
def _reschedule(i, t, bucketed, heap, hkey, hpos, qt, qnx, qpv, wh, bh, qs, qf):
    """Give particle i the event time t in the queue in use."""
    if bucketed:
        bq_update(i, t, qt, qnx, qpv, wh, bh, qs, qf)
    else:
        heap_update(heap, hkey, hpos, i, t)


#: why :func:`_event_loop` returned: a stop condition, a list overflowed (every list is to be
#: rebuilt with smaller shells), the clock is due to be rebased
LOOP_STOP, LOOP_LISTFULL, LOOP_REBASE = 0, 1, 2


@njit(cache=True, error_model="numpy", _nrt=False)
def _event_loop(max_coll, t_stop_abs, max_events, pos, vel, omg, hot, tp, tb, tacc, nonaff, tlast,
                rapid, count, img, ctr, head, nxt, nbr, nn, ev_kind, ev_j, ev_jc, heap, hkey,
                hpos, qt, qnx, qpv, wh, bh, qs, qf, acc, prof, cnt, diag, fp, ip, clk, scratch,
                pbuf):
    """The per-event loop of :func:`run_events`, up to its stop conditions or to the first event
    that needs the whole state (a full list, a rebase).

    Compiled without Numba's reference counting (``_nrt=False``: nothing here allocates), so
    that the helpers called per event do not count references to their array arguments: those
    atomic increments took a fifth of the run time."""
    far = hot.shape[0] >= PREFETCH_MIN_N
    ahead = hot.shape[0] >= PREFETCH_AHEAD_MIN_N
    bucketed = bh.shape[0] > 0
    while cnt[C_COLL] < max_coll and cnt[C_EVENTS] < max_events:
        i, t = _top(heap, hkey, qt, wh, bucketed)  # (t: i's event time)
        if t + clk[T_OFFSET] > t_stop_abs:
            clk[T_NOW] = t_stop_abs - clk[T_OFFSET]
            return LOOP_STOP
        if not (t < INF):
            cnt[C_STATUS] = ST_NAN
            cnt[C_BAD] = i
            return LOOP_STOP
        clk[T_NOW] = t
        cnt[C_EVENTS] += 1
        kind = ev_kind[i]
        if kind == EV_COLLISION:
            j = ev_j[i]
            if count[j] != ev_jc[i]:
                cnt[C_INVALID] += 1
                _reschedule(i, predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp,
                                       clk, pbuf), bucketed, heap, hkey, hpos, qt, qnx, qpv, wh,
                            bh, qs, qf)
                if far:
                    _prefetch_ahead(heap, hkey, hot, omg, tacc, nonaff, tlast, rapid, count, ctr,
                                    nbr, nn, ev_kind, ev_j, ev_jc, hpos, ip, ahead, bucketed, qt,
                                    qnx, wh, qs)
                continue
            if far:
                # start loading the partners' hot rows (read by the two predictions after the
                # collision; with ``ahead`` i's were prefetched an event ago): their misses
                # overlap with the collision arithmetic
                if not ahead:
                    _prefetch_partners(i, hot, nbr, nn)
                _prefetch_partners(j, hot, nbr, nn)
                if ahead:
                    _prefetch_slot(j, heap, hkey, hpos, bucketed, qnx)
            _collide(i, j, t, pos, vel, omg, tp, tacc, nonaff, tlast, rapid, count, acc, prof,
                     cnt, diag, fp, ip, clk)
            _reschedule(i, predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk,
                                   pbuf), bucketed, heap, hkey, hpos, qt, qnx, qpv, wh, bh, qs, qf)
            _reschedule(j, predict(j, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp, clk,
                                   pbuf), bucketed, heap, hkey, hpos, qt, qnx, qpv, wh, bh, qs, qf)
            if cnt[C_STATUS] != 0:
                return LOOP_STOP
        else:
            cnt[C_HORIZON if kind == EV_HORIZON else C_CELL] += 1
            if rebuild(i, t, pos, vel, omg, tp, tb, tacc, nonaff, img, ctr, head, nxt, nbr, nn,
                       acc, prof, cnt, fp, ip, clk, scratch, pbuf):
                _reschedule(i, predict(i, t, hot, ctr, nbr, nn, ev_kind, ev_j, ev_jc, count, fp,
                                       clk, pbuf), bucketed, heap, hkey, hpos, qt, qnx, qpv, wh,
                            bh, qs, qf)
            else:
                return LOOP_LISTFULL
        if far:
            _prefetch_ahead(heap, hkey, hot, omg, tacc, nonaff, tlast, rapid, count, ctr, nbr,
                            nn, ev_kind, ev_j, ev_jc, hpos, ip, ahead, bucketed, qt, qnx, wh, qs)
        if t > fp[REBASE]:
            return LOOP_REBASE
    return LOOP_STOP


@njit(cache=True, error_model="numpy")
def run_events(max_coll, t_stop_abs, max_events, P, C, E, T, Q):
    """Process events until ``cnt[C_COLL]`` reaches ``max_coll``, ``cnt[C_EVENTS]`` reaches
    ``max_events`` (so that the caller regains control now and then) or the next event is later
    than the absolute time ``t_stop_abs`` (then the clock is set to it).  Returns the status code.

    The containers are unpacked once here: the per-event helpers take plain arrays (passing the
    containers down costs ~20 % per event)."""
    cnt, fp, clk = T.cnt, Q.fp, Q.clk
    scratch = NB.link_scratch(Q.ip, C.nbr)
    pbuf = pair_buffer(C.nbr)
    while True:
        why = _event_loop(max_coll, t_stop_abs, max_events, P.pos, P.vel, P.omg, P.hot, P.tp,
                          P.tb, P.tacc, P.nonaff, P.tlast, P.rapid, P.count, P.img, C.ctr, C.head,
                          C.nxt, C.nbr, C.nn, E.ev_kind, E.ev_j, E.ev_jc, E.heap, E.hkey,
                          E.hpos, E.qt, E.qnx, E.qpv, E.wh, E.bh, E.qs, E.qf, T.acc, T.prof, cnt,
                          T.diag, fp, Q.ip, clk, scratch, pbuf)
        if why == LOOP_STOP:
            break
        t = clk[T_NOW]
        if why == LOOP_LISTFULL:
            # a list is full: smaller shells for everyone
            cnt[C_GLOBAL] += 1
            fp[SKIN] *= SKIN_SHRINK
            if not build_lists(t, P, C, T, Q):
                break
            predict_all(t, P, C, E, Q)
        if t > fp[REBASE]:
            cnt[C_REBASE] += 1
            rebase(P, C, E, Q)
    return cnt[C_STATUS]


# -------------------------------------------------------------------------- read-out --
@njit(cache=True, error_model="numpy")
def snapshot(t, P, Q, out_pos, out_vel, out_na, out_img, out_omg):
    """Positions (wrapped, Lees–Edwards applied), velocities, non-affine displacement, image
    counts and angular velocities of all particles at relative time t, in their original order
    (``P.label``), without touching the state."""
    pos, vel, tp, nonaff, img, label = P.pos, P.vel, P.tp, P.nonaff, P.img, P.label
    fp, clk = Q.fp, Q.clk
    gamma = fp[GAMMA]
    lx = fp[LX]
    ly = fp[LY]
    lz = fp[LZ]
    delta = LE.offset(t, fp, clk)
    for i in range(pos.shape[0]):
        dt = t - tp[i]
        x = pos[i, 0] + vel[i, 0] * dt
        y = pos[i, 1] + vel[i, 1] * dt
        z = pos[i, 2] + vel[i, 2] * dt
        vx = vel[i, 0]
        ix = img[i, 0]
        iy = img[i, 1]
        iz = img[i, 2]
        o = label[i]
        for a in range(3):
            out_omg[o, a] = P.omg[i, a]
        icx, _ = _flight_integrals(vel[i, 0], vel[i, 1], vel[i, 2], pos[i, 1], dt, gamma)
        out_na[o, 0] = nonaff[i, 0] + icx
        out_na[o, 1] = nonaff[i, 1] + vel[i, 1] * dt
        out_na[o, 2] = nonaff[i, 2] + vel[i, 2] * dt
        x, y, vx, iy = LE.fold_y(x, y, vx, iy, ly, delta, gamma)
        fx = math.floor(x / lx)
        if fx != 0.0:
            x -= fx * lx
            ix += int(fx)
        fz = math.floor(z / lz)
        if fz != 0.0:
            z -= fz * lz
            iz += int(fz)
        out_pos[o, 0] = x
        out_pos[o, 1] = y
        out_pos[o, 2] = z
        out_vel[o, 0] = vx
        out_vel[o, 1] = vel[i, 1]
        out_vel[o, 2] = vel[i, 2]
        out_img[o, 0] = ix
        out_img[o, 1] = iy
        out_img[o, 2] = iz



@njit(cache=True, error_model="numpy")
def min_distance(t, P, C, Q):
    """Smallest centre distance over all pairs at relative time t, among the pairs whose shell
    centres share or neighbour a cell (every pair closer than one diameter is one of them).

    Returns (distance, i, j); the distance is inf when no pair is that close.
    """
    pos, vel, tp = P.pos, P.vel, P.tp
    ctr, head, nxt = C.ctr, C.head, C.nxt
    fp, ip, clk = Q.fp, Q.ip, Q.clk
    best = INF
    bi = -1
    bj = -1
    n = pos.shape[0]
    delta = NB.image_offset(t, fp, clk)
    cells = np.empty(9 * max(ip[NCX], 3), np.int64)
    for i in range(n):
        xi = pos[i, 0] + vel[i, 0] * (t - tp[i])
        yi = pos[i, 1] + vel[i, 1] * (t - tp[i])
        zi = pos[i, 2] + vel[i, 2] * (t - tp[i])
        nc = NB.candidate_cells(NB.epoch_x(ctr, P.tb, i, fp), np.float64(ctr[i, 1]),
                                np.float64(ctr[i, 2]), t, fp, ip, clk, cells)
        for q in range(nc):
            j = head[cells[q]]
            while j >= 0:
                if j != i:
                    dj = t - tp[j]
                    rx, ry, rz, _, _ = NB.separation(pos[j, 0] + vel[j, 0] * dj - xi,
                                                     pos[j, 1] + vel[j, 1] * dj - yi,
                                                     pos[j, 2] + vel[j, 2] * dj - zi, 0.0,
                                                     delta, fp)
                    d = math.sqrt(rx * rx + ry * ry + rz * rz)
                    if d < best:
                        best = d
                        bi = i
                        bj = j
                j = nxt[j]
    return best, bi, bj


# ----------------------------------------------------------------------- anti-drag drive --
@njit(cache=True, error_model="numpy")
def rescale_peculiar(t, gain, factor, P, T, Q):
    """Bring every particle to time t and rescale all peculiar velocities V = v − γ̇ y x̂ (y of the
    primary box, where the stored position lives) by one common factor, after removing their mean
    (zero up to rounding, which the repeated rescaling would otherwise amplify).

    The sums run in the original particle order (``P.label``), so that they do not depend on
    the spatial order the particles are kept in.

    ``gain > 0``: the factor restores the peculiar kinetic energy K plus ``gain`` (the anti-drag
    drive: ``gain`` is the energy lost to inelasticity since the last rescaling; the USF lecture,
    F = (ζ/2) m V); otherwise ``factor`` is used as given.  Returns the energy added, K' − K.
    The caller must re-predict every event.
    """
    pos, vel, omg, tp, tacc, nonaff = P.pos, P.vel, P.omg, P.tp, P.tacc, P.nonaff
    acc, prof = T.acc, T.prof
    fp, ip = Q.fp, Q.ip
    n = pos.shape[0]
    gamma = fp[GAMMA]
    order = original_order(P.label)
    for i in order:
        advance(i, t, pos, vel, omg, tp, tacc, nonaff, acc, prof, fp, ip)
    mx = 0.0
    my = 0.0
    mz = 0.0
    k0 = 0.0
    for i in order:
        cx = vel[i, 0] - gamma * pos[i, 1]
        mx += cx
        my += vel[i, 1]
        mz += vel[i, 2]
        k0 += cx * cx + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2]
    k0 *= 0.5
    mx /= n
    my /= n
    mz /= n
    k1 = k0 - 0.5 * n * (mx * mx + my * my + mz * mz)
    s = math.sqrt((k1 + gain) / k1) if gain > 0.0 else factor
    k2 = 0.0
    for i in order:
        cx = s * (vel[i, 0] - gamma * pos[i, 1] - mx)
        cy = s * (vel[i, 1] - my)
        cz = s * (vel[i, 2] - mz)
        vel[i, 0] = gamma * pos[i, 1] + cx
        vel[i, 1] = cy
        vel[i, 2] = cz
        k2 += cx * cx + cy * cy + cz * cz
    return 0.5 * k2 - k0


@njit(cache=True, error_model="numpy")
def run_driven(n_intervals, interval_coll, P, C, E, T, Q, drv):
    """``n_intervals`` anti-drag intervals: ``interval_coll`` collisions, then the rescaling that
    gives back exactly the energy dissipated in them (``acc[A_DE]`` grows during measurement),
    then a full re-prediction.  ``drv`` accumulates [rescalings, energy injected, energy lost].
    Returns the status code."""
    acc, cnt = T.acc, T.cnt
    clk = Q.clk
    for _ in range(n_intervals):
        lost0 = acc[A_DE]
        code = run_events(cnt[C_COLL] + interval_coll, INF, NO_LIMIT, P, C, E, T, Q)
        if code != 0:
            return code
        lost = acc[A_DE] - lost0
        drv[0] += 1.0
        drv[1] += rescale_peculiar(clk[T_NOW], lost, 1.0, P, T, Q)
        drv[2] += lost
        predict_all(clk[T_NOW], P, C, E, Q)
    return 0
