"""Neighbour lists with shells, exact under Lees–Edwards shear (Numba).

Every particle i has a shell: a sphere of radius δ_s (``fp[SKIN]``) around its centre c_i, its
position when the list was last built (Smallenburg, Eur. Phys. J. E 45, 22 (2022)).  Its list holds
every j with |c_i − c_j| < 1 + 2δ_s, kept symmetric (j in i's list ⇔ i in j's).  While both stay in
their shells |r_i − r_j| ≥ |c_i − c_j| − 2δ_s, so a pair not in the lists cannot touch: the list is
rebuilt only when its particle leaves its shell (an event of that particle alone), and neither cell
crossings nor 27-cell scans are needed between rebuilds.  The centres sit in cells of width ≥
1 + 2δ_s that change only at a rebuild.

Shear: a shell moves with the flow at its centre's height, c_x(t) = c_x(t_b) + γ̇ c_y (t − t_b), so that a
particle leaves it by its peculiar motion only (not by streaming at γ̇y).  The centres of a pair then
drift apart in x at γ̇Δy, Δy their y separation; across the Lees–Edwards boundary (Lees & Edwards,
J. Phys. C 5, 1921 (1972)) the image above moves with the flow at y + L_y, so the same holds for
every pair.  A pair is therefore listed when its centres come within 1 + 2δ_s at any time of the
next H (``fp[HORIZON]``: a window stretched by γ̇ΔyH in x), and every list expires H after it was
built (``tb + H``).  The relation of a pair is set at the last rebuild of either partner, and that one
rebuilds within H, so the lists stay exact.  The cells hold the centres by their x at the start of
the clock's epoch, X = c_x(t) − γ̇ c_y t, fixed between rebuilds; in X the image above the box is
shifted by the constant δ₀ of the epoch.  Separations are taken to the nearest image with the
offset δ(t) of the moment (:func:`separation`); positions are folded back into the box at each
rebuild.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from hybridshear.edmd import lees_edwards as LE
from hybridshear.edmd.layout import (
    C_NNMAX, DELTA0, GAMMA, HORIZON, LX, LY, LZ, NCX, NCY, NCZ, SKIN, WX, WY, WZ,
)
from hybridshear.edmd.prefetch import prefetch

INF = np.inf
#: from this N on (the state far larger than the core's cache) a rebuild prefetches the first
#: candidate of every cell it scans before it walks the cells' lists
PREFETCH_LINK_MIN_N = 16384
#: centres closer than 1 + 2δ_s + LIST_TOL are listed (rounding of the centre distance)
LIST_TOL = 1e-7


# ------------------------------------------------------------------------------ geometry --
@njit(cache=True, error_model="numpy", inline="always")
def separation(rx, ry, rz, vx, delta, fp):
    """Nearest image of a separation r = r_j − r_i (and relative v_x) with Lees–Edwards in y.

    Returns (rx, ry, rz, vx, cross): cross = +1 when j's image above the box is meant (shifted
    +δ in x, moving +γ̇L_y), −1 the image below, 0 none.
    """
    ly = fp[LY]
    cross = 0
    if ry > 0.5 * ly:
        ry -= ly
        rx -= delta
        vx -= fp[GAMMA] * ly
        cross = -1
    elif ry < -0.5 * ly:
        ry += ly
        rx += delta
        vx += fp[GAMMA] * ly
        cross = 1
    lx = fp[LX]
    if rx > 0.5 * lx or rx < -0.5 * lx:
        rx -= lx * math.floor(rx / lx + 0.5)
    lz = fp[LZ]
    if rz > 0.5 * lz or rz < -0.5 * lz:
        rz -= lz * math.floor(rz / lz + 0.5)
    return rx, ry, rz, vx, cross


@njit(cache=True, error_model="numpy", inline="always")
def image_offset(t, fp, clk):
    """The Lees–Edwards offset δ(t) (0 without shear)."""
    return LE.offset(t, fp, clk) if fp[GAMMA] > 0.0 else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def centre_x(ctr, tb, i, t, fp):
    """x of particle i's shell centre at time t (it moves with the flow at its height)."""
    g = fp[GAMMA]
    if g > 0.0:
        return np.float64(ctr[i, 0]) + g * np.float64(ctr[i, 1]) * (t - tb[i])
    return np.float64(ctr[i, 0])


@njit(cache=True, error_model="numpy", inline="always")
def listed(ci0, ci1, ci2, cj0, cj1, cj2, delta, fp):
    """True when the pair of centres ci, cj (at the same time) belongs in the lists: they come
    within 1 + 2δ_s of each other within the next H as they drift apart at γ̇Δy in x."""
    rx, ry, rz, _, _ = separation(cj0 - ci0, cj1 - ci1, cj2 - ci2, 0.0, delta, fp)
    a = fp[GAMMA] * ry * fp[HORIZON] if fp[GAMMA] > 0.0 else 0.0
    # the smallest |rx + s| over s between 0 and a
    if a > 0.0:
        if rx < 0.0:
            rx = rx + a if rx < -a else 0.0
    elif a < 0.0:
        if rx > 0.0:
            rx = rx + a if rx > -a else 0.0
    r = 1.0 + 2.0 * fp[SKIN] + LIST_TOL
    return rx * rx + ry * ry + rz * rz < r * r


@njit(cache=True, error_model="numpy", inline="always")
def exit_time(px, py, pz, vx, vy, vz, t, fp):
    """When a particle at p from its centre (|p| < δ_s) moving with v relative to it leaves its
    shell."""
    v2 = vx * vx + vy * vy + vz * vz
    if v2 <= 0.0:
        return INF
    s = fp[SKIN]
    c = px * px + py * py + pz * pz - s * s
    if c >= 0.0:
        return t
    b = px * vx + py * vy + pz * vz
    d = math.sqrt(b * b - v2 * c)
    # the positive root of v² τ² + 2bτ + c = 0 (c < 0), in the form without cancellation
    # (both forms computed and one selected: the sign of b is random)
    ta = -c / (b + d)
    tb = (d - b) / v2
    return t + (ta if b > 0.0 else tb)


# --------------------------------------------------------------------------------- cells --
@njit(cache=True, error_model="numpy", inline="always")
def cell_of(x, c1, c2, fp, ip):
    """Cell of a centre with epoch x ``x`` (any real: folded) and height, depth c1, c2."""
    lx = fp[LX]
    xf = x - lx * math.floor(x / lx)
    cx = min(max(int(math.floor(xf / fp[WX])), 0), ip[NCX] - 1)
    cy = min(max(int(math.floor(c1 / fp[WY])), 0), ip[NCY] - 1)
    cz = min(max(int(math.floor(c2 / fp[WZ])), 0), ip[NCZ] - 1)
    return cx, cy, cz


@njit(cache=True, error_model="numpy", inline="always")
def epoch_x(ctr, tb, i, fp):
    """The x of i's centre at the start of the clock's epoch (t = 0): its cell coordinate."""
    g = fp[GAMMA]
    if g > 0.0:
        return np.float64(ctr[i, 0]) - g * np.float64(ctr[i, 1]) * tb[i]
    return np.float64(ctr[i, 0])


@njit(cache=True, error_model="numpy", inline="always")
def cell_id(cx, cy, cz, ip):
    return (cx * ip[NCY] + cy) * ip[NCZ] + cz


@njit(cache=True, error_model="numpy", inline="always")
def cell_insert(i, c, head, nxt):
    nxt[i] = head[c]
    head[c] = i


@njit(cache=True, error_model="numpy", inline="always")
def cell_remove(i, c, head, nxt):
    p = head[c]
    if p == i:
        head[c] = nxt[i]
        return
    while p >= 0:
        q = nxt[p]
        if q == i:
            nxt[p] = nxt[i]
            return
        p = q


@njit(cache=True, error_model="numpy", inline="always")
def _wrap(c, n):
    if c < 0:
        return c + n, -1
    if c >= n:
        return c - n, 1
    return c, 0


#: slack of the cell ranges of :func:`candidate_cells` (rounding of centres and cell edges)
CELL_EPS = 1e-6


@njit(cache=True, error_model="numpy", inline="always")
def _x_window(ylo, yhi, r, gh, gt):
    """The range (lo, hi) of epoch-x separations ΔX = X_j − X_i of the listed centres whose y
    separation Δy lies in [ylo, yhi] (γ̇H = ``gh``, γ̇t = ``gt``).  A listed pair has
    −r − max(γ̇ΔyH, 0) < Δx < r − min(γ̇ΔyH, 0) now (:func:`listed`), and Δx = ΔX + γ̇Δy t:
    both bounds are piecewise linear in Δy with a kink at 0, so their extremes over the range
    are at its ends or at 0."""
    lo = min(-r - gh * max(ylo, 0.0) - gt * ylo, -r - gh * max(yhi, 0.0) - gt * yhi)
    hi = max(r - gh * min(ylo, 0.0) - gt * ylo, r - gh * min(yhi, 0.0) - gt * yhi)
    if ylo < 0.0 < yhi:
        lo = min(lo, -r)
        hi = max(hi, r)
    return lo, hi


@njit(cache=True, error_model="numpy", inline="always")
def _gap(c, lo, w):
    """Distance from the coordinate c to the slab [lo, lo + w) of a layer of cells (0 inside),
    less the slack ``CELL_EPS``."""
    return max(lo - c, c - (lo + w), 0.0) - CELL_EPS


@njit(cache=True, error_model="numpy", inline="always")
def candidate_cells(x, c1, c2, t, fp, ip, clk, out):
    """Ids of the distinct cells that can hold a listed partner, at time t, of a centre with
    epoch x ``x``, height c1 and depth c2; returns how many were written to ``out`` (room for
    9·max(ncx, 3)).

    The cells are searched column by column (one y layer and one z layer): a column whose
    nearest point is d_y, d_z away in y and z can hold a listed partner only within
    r_c = (r² − d_y² − d_z²)^½ in x (r = 1 + 2δ_s), and none at all when r_c² ≤ 0; under shear each
    column is searched over the epoch-x range of its own y separations (:func:`_x_window`,
    with r_c for r).  The cells are at least r wide, so three layers in y and in z suffice."""
    ncx, ncy, ncz = ip[NCX], ip[NCY], ip[NCZ]
    if ncx < 3:  # one cell holds everything
        out[0] = 0
        return 1
    _, cy, cz = cell_of(x, c1, c2, fp, ip)
    r = 1.0 + 2.0 * fp[SKIN] + LIST_TOL
    g = fp[GAMMA]
    # a listed partner is within r + γ̇ r H in x now, and within γ̇ r |t| more in epoch x
    reach = r + (g * r * (fp[HORIZON] + abs(t)) if g > 0.0 else 0.0)
    gh = g * fp[HORIZON] if g > 0.0 else 0.0
    gt = g * t if g > 0.0 else 0.0
    wx = fp[WX]
    wy = fp[WY]
    wz = fp[WZ]
    k = 0
    for oy in range(-1, 2):
        ny, cross = _wrap(cy + oy, ncy)
        # the y separations Δy of this layer's centres (unwrapped: the image across the
        # boundary), of which only |Δy| < r can be listed
        ylo = max((cy + oy) * wy - c1 - CELL_EPS, -r)
        yhi = min((cy + oy + 1) * wy - c1 + CELL_EPS, r)
        if ylo > yhi:
            continue
        dy = max(_gap(c1, (cy + oy) * wy, wy), 0.0)
        # across the y boundary the layer is the opposite one, shifted by cross·δ₀ in epoch x
        x0 = x - cross * clk[DELTA0] if (cross != 0 and g > 0.0) else x
        # every listed partner is within ``reach`` in epoch x ...
        k0 = int(math.floor((x0 - reach) / wx))
        k1 = int(math.floor((x0 + reach) / wx))
        full = k1 - k0 + 1 >= ncx
        # ... and within the window of the layer's Δy (:func:`_x_window`), whose ends move
        # with the reach as lo = lo₀ − r_c, hi = hi₀ + r_c
        lo0, hi0 = _x_window(ylo, yhi, 0.0, gh, gt)
        for oz in range(-1, 2):
            dz = max(_gap(c2, (cz + oz) * wz, wz), 0.0)
            rc2 = r * r - dy * dy - dz * dz
            if rc2 <= 0.0:
                continue
            nz, _ = _wrap(cz + oz, ncz)
            if full:
                j0 = 0
                j1 = ncx - 1
            else:
                rc = math.sqrt(rc2) if (dy > 0.0 or dz > 0.0) else r
                j0 = max(k0, int(math.floor((x0 + lo0 - rc - CELL_EPS) / wx)))
                j1 = min(k1, int(math.floor((x0 + hi0 + rc + CELL_EPS) / wx)))
            # the ids of the row, its x index wrapped once (no integer division per cell)
            nx = j0 % ncx
            row = ny * ncz + nz
            step = ncy * ncz
            for _ in range(j1 - j0 + 1):
                out[k] = nx * step + row
                k += 1
                nx += 1
                if nx == ncx:
                    nx = 0
    return k


# --------------------------------------------------------------------------------- lists --
@njit(cache=True, error_model="numpy", inline="always")
def _prefetch_cells(nc, cells, head, nxt, ctr, tb, sheared):
    """Prefetch the centre row (centre, next in the cell) of the first two particles of each
    of the ``nc`` cells, and under shear their hot rows (their lists' build time ``tb``): the
    walks of the cells' lists then start without a miss each (the second particle's number
    is read from the first's row, prefetched in the first pass)."""
    for q in range(nc):
        j = head[cells[q]]
        if j >= 0:
            prefetch(ctr, j, 0)
            if sheared:
                prefetch(tb, j, 0)
    for q in range(nc):
        j = head[cells[q]]
        if j >= 0:
            j = nxt[j]
            if j >= 0:
                prefetch(ctr, j, 0)
                if sheared:
                    prefetch(tb, j, 0)



@njit(cache=True, error_model="numpy", inline="always")
def _unlist(i, j, nbr, nn):
    """Remove i from j's list (order of the rest kept but for the last entry, moved in)."""
    m = nn[j] - 1
    for k in range(m + 1):
        if nbr[j, k] == i:
            nbr[j, k] = nbr[j, m]
            nn[j] = m
            return


@njit(cache=True, error_model="numpy", inline="always")
def relist(i, t, pos, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, lbuf):
    """Give particle i (its state at time t, folded into the box) a new shell centred on its
    position and a new list; the pairs are updated on both sides.  Returns False when a list is
    full (the caller then rebuilds every list with a smaller shell).

    A partner that stays listed keeps its list as it is (most do: the shell moved by about
    its radius); only the pairs gained are entered in the partners' lists and the pairs lost
    removed from them, so that the rows of the kept partners are not written."""
    _, old, keep = _scratch_parts(scratch, nbr.shape[1])
    m_old = nn[i]
    for k in range(m_old):
        old[k] = nbr[i, k]
        keep[k] = 0
    nn[i] = 0
    ox, oy, oz = cell_of(epoch_x(ctr, tb, i, fp), ctr[i, 1], ctr[i, 2], fp, ip)
    cell_remove(i, cell_id(ox, oy, oz, ip), head, nxt)
    ctr[i, 0] = pos[i, 0]
    ctr[i, 1] = pos[i, 1]
    ctr[i, 2] = pos[i, 2]
    tb[i] = t
    if fp[GAMMA] > 0.0:
        ok = _link(i, t, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, lbuf, m_old)
    else:
        ok = _link_plain(i, t, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, m_old)
    for k in range(m_old):
        if keep[k] == 0:
            _unlist(i, old[k], nbr, nn)
    return ok


#: candidates gathered by :func:`_link` before they are tested in one loop (its buffers' size)
LINK_CHUNK = 128


@njit(cache=True)
def link_scratch(ip, nbr):
    """The int64 work array of :func:`relist` for lists ``nbr``: room for the candidate cells
    (9·max(ncx, 3)) followed by the ids of up to ``LINK_CHUNK`` gathered candidates, the old
    list and its flags (:func:`_scratch_parts`).  (Its float work buffer ``lbuf``, at least
    (4, LINK_CHUNK), is the prediction's, ``kernel.pair_buffer``.)"""
    return np.empty(9 * max(ip[NCX], 3) + LINK_CHUNK + 2 * nbr.shape[1], np.int64)


@njit(cache=True, error_model="numpy", inline="always")
def _scratch_parts(scratch, kmax):
    """The gathered ids, the old list and its kept flags in ``scratch`` (:func:`link_scratch`)
    for lists of room ``kmax``."""
    n = scratch.shape[0]
    return (scratch[n - 2 * kmax - LINK_CHUNK:n - 2 * kmax], scratch[n - 2 * kmax:n - kmax],
            scratch[n - kmax:])


@njit(cache=True, error_model="numpy", inline="always")
def _test_chunk(m, buf, delta, fp):
    """``buf[3, k]`` = 1 when the gathered separation (``buf[0:3, k]``, centre j minus centre
    i, not yet wrapped) of candidate k < m belongs in the lists, else 0: the test of
    :func:`listed` without branches, so that the loop runs several candidates at a time (SIMD).

    It gives the same answer as :func:`listed`: the y wrap compares as :func:`separation` does;
    the x and z wraps are always applied, which changes nothing inside ±L/2 and, at the edge,
    only picks the other image of a pair L/2 apart (listed by neither, L/2 exceeding the list
    range, :func:`~hybridshear.edmd.simulation.list_geometry`); the smallest |rx + s| over the
    shear window is max(lo, 0) + max(−hi, 0) over its ends lo ≤ hi (exactly the value the
    branches of :func:`listed` pick)."""
    lx = fp[LX]
    ly = fp[LY]
    lz = fp[LZ]
    ilx = 1.0 / lx
    ilz = 1.0 / lz
    g = fp[GAMMA]
    h = fp[HORIZON] if g > 0.0 else 0.0
    r = 1.0 + 2.0 * fp[SKIN] + LIST_TOL
    r2 = r * r
    for k in range(m):
        rx = buf[0, k]
        ry = buf[1, k]
        rz = buf[2, k]
        sy = (1.0 if ry > 0.5 * ly else 0.0) - (1.0 if ry < -0.5 * ly else 0.0)
        ry = ry - sy * ly
        rx = rx - sy * delta
        rx = rx - lx * math.floor(rx * ilx + 0.5)
        rz = rz - lz * math.floor(rz * ilz + 0.5)
        e = rx + g * ry * h
        lo = min(rx, e)
        hi = max(rx, e)
        d = max(lo, 0.0) + max(-hi, 0.0)
        buf[3, k] = 1.0 if d * d + ry * ry + rz * rz < r2 else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _list_chunk(i, m, ids, buf, nbr, nn, cnt, old, keep, m_old):
    """Enter the pairs of i with the listed candidates of the chunk (in the order gathered)
    (:func:`_list_ids`); False when a list was full."""
    # the listed ids moved to the front of ``ids`` without branches (which candidates are
    # listed is random), then entered
    w = 0
    for k in range(m):
        j = ids[k]
        ids[w] = j
        w += (buf[3, k] != 0.0) & (j != i)
    return _list_ids(i, w, ids, nbr, nn, cnt, old, keep, m_old)


@njit(cache=True, error_model="numpy", inline="always")
def _link_plain(i, t, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, m_old):
    """:func:`_link` without shear: the pairs rarely need a wrap and the test is cheap, so the
    candidates are tested one by one as the cells' lists are walked (faster here)."""
    delta = image_offset(t, fp, clk)
    c0 = np.float64(ctr[i, 0])
    c1 = np.float64(ctr[i, 1])
    c2 = np.float64(ctr[i, 2])
    xe = epoch_x(ctr, tb, i, fp)
    nc = candidate_cells(xe, c1, c2, t, fp, ip, clk, scratch)
    if ctr.shape[0] >= PREFETCH_LINK_MIN_N:
        _prefetch_cells(nc, scratch, head, nxt, ctr, tb, False)
    ids, old, keep = _scratch_parts(scratch, nbr.shape[1])
    ok = True
    w = 0
    for q in range(nc):
        j = head[scratch[q]]
        while j >= 0:
            # (the listed ids kept without a branch: which candidates are listed is random)
            ids[w] = j
            w += (j != i) & listed(c0, c1, c2, np.float64(ctr[j, 0]), ctr[j, 1], ctr[j, 2],
                                   delta, fp)
            if w == LINK_CHUNK:
                ok &= _list_ids(i, w, ids, nbr, nn, cnt, old, keep, m_old)
                w = 0
            j = nxt[j]
    ok &= _list_ids(i, w, ids, nbr, nn, cnt, old, keep, m_old)
    return _link_end(i, xe, c1, c2, ok, head, nxt, nn, cnt, fp, ip)


@njit(cache=True, error_model="numpy", inline="always")
def _list_ids(i, w, ids, nbr, nn, cnt, old, keep, m_old):
    """Enter the pairs of i with ``ids[:w]`` in that order: j in i's list and, unless j is one
    of i's ``m_old`` old partners ``old`` (then flagged in ``keep``: j's list still holds i), i
    in j's.  False when a list was full (that pair is skipped, the rest entered).

    One flat loop (as a loop over an inlined per-pair helper it cost about three times as
    much)."""
    kmax = nbr.shape[1]
    ok = True
    ni = nn[i]
    for k in range(w):
        j = ids[k]
        q = -1
        for p in range(m_old):  # (without a branch: where j is found is random)
            q = p if old[p] == j else q
        if ni >= kmax or (q < 0 and nn[j] >= kmax):
            ok = False
            continue
        nbr[i, ni] = j
        ni += 1
        if q >= 0:
            keep[q] = 1
        else:
            nj = nn[j]
            nbr[j, nj] = i
            nn[j] = nj + 1
            if nj + 1 > cnt[C_NNMAX]:
                cnt[C_NNMAX] = nj + 1
    nn[i] = ni
    return ok


@njit(cache=True, error_model="numpy", inline="always")
def _link(i, t, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, lbuf, m_old):
    """List i (centre built at t) against every centre in the cells (both sides; ``m_old``:
    the length of i's old list, kept in ``scratch``, :func:`_list_ids`), then put i
    in its cell (under shear; :func:`_link_plain` without).  The candidates are gathered
    ``LINK_CHUNK`` at a time (walking the cells' lists), tested in one loop and entered in the
    order found (:func:`_test_chunk`: many pairs need a wrap, which costs mispredicted branches
    in :func:`listed`)."""
    delta = image_offset(t, fp, clk)
    c0 = np.float64(ctr[i, 0])
    c1 = np.float64(ctr[i, 1])
    c2 = np.float64(ctr[i, 2])
    xe = epoch_x(ctr, tb, i, fp)
    nc = candidate_cells(xe, c1, c2, t, fp, ip, clk, scratch)
    if ctr.shape[0] >= PREFETCH_LINK_MIN_N:
        _prefetch_cells(nc, scratch, head, nxt, ctr, tb, True)
    ok = True
    ids, old, keep = _scratch_parts(scratch, nbr.shape[1])
    m = 0
    for q in range(nc):
        j = head[scratch[q]]
        while j >= 0:
            ids[m] = j
            lbuf[0, m] = centre_x(ctr, tb, j, t, fp) - c0
            lbuf[1, m] = ctr[j, 1] - c1
            lbuf[2, m] = ctr[j, 2] - c2
            m += 1
            if m == LINK_CHUNK:
                _test_chunk(m, lbuf, delta, fp)
                ok &= _list_chunk(i, m, ids, lbuf, nbr, nn, cnt, old, keep, m_old)
                m = 0
            j = nxt[j]
    _test_chunk(m, lbuf, delta, fp)
    ok &= _list_chunk(i, m, ids, lbuf, nbr, nn, cnt, old, keep, m_old)
    return _link_end(i, xe, c1, c2, ok, head, nxt, nn, cnt, fp, ip)


@njit(cache=True, error_model="numpy", inline="always")
def _link_end(i, xe, c1, c2, ok, head, nxt, nn, cnt, fp, ip):
    """The end of :func:`_link`: the longest list noted, i put in its cell."""
    if nn[i] > cnt[C_NNMAX]:
        cnt[C_NNMAX] = nn[i]
    cx, cy, cz = cell_of(xe, c1, c2, fp, ip)
    cell_insert(i, cell_id(cx, cy, cz, ip), head, nxt)
    return ok


@njit(cache=True, error_model="numpy")
def link_all(t, order, pos, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk):
    """Build every shell and list from scratch at time t (positions folded, at time t), the
    particles taken in ``order``.  Returns False when a list overflowed."""
    head[:] = -1
    nn[:] = 0
    scratch = link_scratch(ip, nbr)
    lbuf = np.empty((4, LINK_CHUNK))
    ok = True
    for i in order:
        ctr[i, 0] = pos[i, 0]
        ctr[i, 1] = pos[i, 1]
        ctr[i, 2] = pos[i, 2]
        tb[i] = t
        if not (_link(i, t, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, lbuf, 0)
                if fp[GAMMA] > 0.0 else
                _link_plain(i, t, ctr, head, nxt, nbr, nn, tb, cnt, fp, ip, clk, scratch, 0)):
            ok = False
    return ok


@njit(cache=True, error_model="numpy")
def rekey(ctr, tb, head, nxt, fp, ip):
    """Put every centre back in its cell (after the epoch changed: the cells key epoch x)."""
    head[:] = -1
    for i in range(ctr.shape[0] - 1, -1, -1):
        cx, cy, cz = cell_of(epoch_x(ctr, tb, i, fp), ctr[i, 1], ctr[i, 2], fp, ip)
        cell_insert(i, cell_id(cx, cy, cz, ip), head, nxt)
