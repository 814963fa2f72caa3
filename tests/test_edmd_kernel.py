"""Numba kernels of the event-driven engine against independent implementations."""
import math

import numpy as np
import pytest
from numba import njit
from scipy.special import sph_harm_y

from hybridshear.edmd import layout as L
from hybridshear.edmd.calendar import heap_build, heap_check, heap_update
from hybridshear.edmd.kernel import _bond_order
from hybridshear.edmd.prefetch import prefetch


def test_bond_order_matches_scipy_spherical_harmonics():
    rng = np.random.default_rng(0)
    for _ in range(50):
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        acc = np.zeros(L.N_ACC)
        _bond_order(k[0], k[1], k[2], acc)
        theta = math.acos(k[2])
        phi = math.atan2(k[1], k[0])
        for m in range(7):
            y = sph_harm_y(6, m, theta, phi)
            assert acc[L.A_Y6 + 2 * m] == pytest.approx(y.real, abs=1e-12)
            assert acc[L.A_Y6 + 2 * m + 1] == pytest.approx(y.imag, abs=1e-12)
        th = math.atan2(k[2], k[0])
        assert acc[L.A_Q6P] == pytest.approx(math.cos(6 * th), abs=1e-12)
        assert acc[L.A_Q6P + 1] == pytest.approx(math.sin(6 * th), abs=1e-12)


@njit(cache=True)
def _sum_prefetched(hot, nbr, rows):
    """Sum of hot[rows, 0] with every row (and one past the end of each array) prefetched
    first, as the event loop does."""
    total = 0.0
    for r in rows:
        prefetch(hot, r, 0)
        prefetch(nbr, r, 64)
    prefetch(hot, hot.shape[0] + 1000, 0)
    prefetch(nbr, -1, 0)
    for r in rows:
        total += hot[r, 0]
    return total


def test_prefetch_is_only_a_hint():
    rng = np.random.default_rng(3)
    hot = L.hot_array(300)
    hot[:] = rng.random(hot.shape)
    before = hot.copy()
    nbr = np.zeros((300, 24), dtype=np.int32)
    rows = rng.integers(0, 300, 50).astype(np.int32)
    assert _sum_prefetched(hot, nbr, rows) == pytest.approx(hot[rows, 0].sum(), rel=1e-15)
    assert np.array_equal(hot, before) and not nbr.any()


def test_bond_order_closed_forms_match_the_legendre_recurrence():
    """The closed-form P_6^m against the upward recurrence in l (exact bond counting: Σ over a
    set of bonds equals the sum of the single-bond values)."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        k = rng.normal(size=3)
        k /= np.linalg.norm(k)
        x = k[2]
        acc = np.zeros(L.N_ACC)
        _bond_order(k[0], k[1], k[2], acc)
        s = math.sqrt(max(0.0, 1.0 - x * x))
        phi = math.atan2(k[1], k[0])
        for m in range(7):
            # P_m^m = (−1)^m (2m − 1)!! s^m, then
            # (l − m) P_l^m = (2l − 1) x P_(l−1)^m − (l + m − 1) P_(l−2)^m
            p_prev, p = 0.0, (-1) ** m * math.prod(range(1, 2 * m, 2)) * s ** m
            for ll in range(m + 1, 7):
                p_prev, p = p, ((2 * ll - 1) * x * p - (ll + m - 1) * p_prev) / (ll - m)
            norm = math.sqrt(13 / (4 * math.pi) * math.factorial(6 - m) / math.factorial(6 + m))
            assert acc[L.A_Y6 + 2 * m] == pytest.approx(norm * p * math.cos(m * phi), abs=1e-11)
            assert acc[L.A_Y6 + 2 * m + 1] == pytest.approx(norm * p * math.sin(m * phi), abs=1e-11)


def test_heap_keeps_order_under_random_updates():
    rng = np.random.default_rng(1)
    for n in (1, 2, 5, 257):
        key = rng.random(n)
        heap = np.zeros(n, dtype=np.int32)
        hpos = np.zeros(n, dtype=np.int32)
        hkey = np.zeros(n)
        heap_build(heap, hkey, hpos, key)
        assert heap_check(heap, hkey, key)
        for _ in range(2000):
            i = rng.integers(n)
            key[i] = rng.random() if rng.random() < 0.9 else np.inf
            heap_update(heap, hkey, hpos, i, key[i])
            assert key[heap[0]] == key.min()
        assert heap_check(heap, hkey, key)
        assert np.all(heap[hpos] == np.arange(n))


def test_heap_pops_in_the_order_of_a_sort():
    # popping and re-keying the top to +inf gives the keys in sorted order
    rng = np.random.default_rng(4)
    n = 1000
    key = np.round(rng.exponential(1.0, n), 3)
    heap, hpos, hkey = np.zeros(n, np.int32), np.zeros(n, np.int32), np.zeros(n)
    heap_build(heap, hkey, hpos, key)
    popped = []
    for _ in range(n):
        i = heap[0]
        popped.append(key[i])
        key[i] = np.inf
        heap_update(heap, hkey, hpos, i, np.inf)
    assert popped == sorted(popped)


def test_heap_build_order_is_the_heap_of_the_renumbered_particles():
    # building from slots filled in a given order gives, in original numbers, the same heap
    rng = np.random.default_rng(2)
    n = 300
    key = np.round(rng.random(n), 2)  # many ties
    heap, hpos, hkey = np.zeros(n, np.int32), np.zeros(n, np.int32), np.zeros(n)
    heap_build(heap, hkey, hpos, key)
    perm = rng.permutation(n)          # new index k holds original particle perm[k]
    inv = np.argsort(perm)
    from hybridshear.edmd.calendar import heap_build_order
    h2, p2, k2 = np.zeros(n, np.int32), np.zeros(n, np.int32), np.zeros(n)
    heap_build_order(h2, k2, p2, key[perm], inv)
    assert np.array_equal(perm[h2], heap)
    assert np.array_equal(k2, hkey)
    assert np.all(h2[p2] == np.arange(n))


def test_calendar_queue_always_gives_the_earliest_event():
    # against a plain argmin over all keys, while keys move on, jump far ahead or go to +inf
    from hybridshear.edmd.calendar import cq_build, cq_top, cq_update
    rng = np.random.default_rng(3)
    n = 301
    key = rng.exponential(1.0, n)
    key[:3] = np.inf
    nxt, prv, b = (np.zeros(n, np.int32) for _ in range(3))
    head = np.zeros(n // 2 + 1, np.int32)
    cqf, cqi = np.zeros(2), np.array([0, n // 2], np.int64)
    cq_build(0.0, key, np.arange(n), nxt, prv, b, head, cqf, cqi)
    for step in range(5000):
        i = cq_top(key, nxt, head, cqf, cqi)
        assert key[i] == key.min()
        r = rng.random()
        # the popped particle's next event (never before now), sometimes far off or at +inf
        key[i] += rng.exponential(1.0) if r < 0.9 else (1e3 if r < 0.95 else np.inf)
        cq_update(i, key, nxt, prv, b, head, cqf, cqi)
        j = rng.integers(n)  # another particle re-predicted to a time after now
        if np.isfinite(key[j]) and rng.random() < 0.5:
            key[j] = key[i] if np.isfinite(key[i]) else key[j]
            cq_update(j, key, nxt, prv, b, head, cqf, cqi)
    # every particle sits in exactly one bucket list
    seen = []
    for h in head:
        j = h
        while j >= 0:
            seen.append(j)
            j = nxt[j]
    assert sorted(seen) == list(range(n))


def _sim(**kw):
    from hybridshear.edmd.simulation import Simulation
    from hybridshear.scene import Scene
    # equilibrate (7500 collisions) beyond the 6000 advanced by hand before run()
    base = dict(phi=0.5, e_n=0.9, e_t=0.4, n_particles=500, shear_rate=1.0, equilibrate=30,
                produce=10, seed=21)
    base.update(kw)
    return Simulation(Scene(**base))


def test_resort_is_a_pure_relabelling():
    # renumbering in cell order (done by the kernel at every clock rebase) changes no event:
    # extra renumberings between chunks leave the trajectory and every accumulator bit-identical
    from hybridshear.edmd import kernel as K
    a, b = _sim(), _sim()
    for _ in range(6):
        a.advance_collisions(1000)
        b.advance_collisions(1000)
        p, c, e, _, q = b.kstate
        K.resort(p, c, e, q)
        assert not np.array_equal(b.s["label"], np.arange(500))
    sa, sb = a.snapshot(), b.snapshot()
    for k in ("position", "velocity", "omega", "image", "nonaffine"):
        assert np.array_equal(sa[k], sb[k]), k
    def original(sim, k):  # a per-particle array in the input order (the kernel resorts too)
        out = np.empty_like(sim.s[k])
        out[sim.s["label"]] = sim.s[k]
        return out

    assert np.array_equal(original(a, "count"), original(b, "count"))
    a2 = a.run(progress=False)
    b2 = b.run(progress=False)
    assert a2["observables"] == b2["observables"] and a2["errors"] == b2["errors"]
    # in memory, cell-ordered particles follow the cells of their shell centres
    p, c, e, _, q = a.kstate
    K.resort(p, c, e, q)
    rank = np.empty(len(a.s["head"]), int)
    rank[K.morton_cells(a.s["ip"])] = np.arange(len(rank))
    assert np.all(np.diff(rank[_centre_cells(a)]) >= 0)


def _centre_cells(sim):
    """Cell ids of the shell centres, computed here from their definition (epoch x)."""
    s = sim.s
    fp, ip = s["fp"], s["ip"]
    g = fp[L.GAMMA]
    ctr = s["ctr"].astype(float)
    x = ctr[:, 0] - g * ctr[:, 1] * s["tb"] if g > 0 else ctr[:, 0]
    x = x % fp[L.LX]
    cx = np.clip(np.floor(x / fp[L.WX]).astype(int), 0, ip[L.NCX] - 1)
    cy = np.clip(np.floor(ctr[:, 1] / fp[L.WY]).astype(int), 0, ip[L.NCY] - 1)
    cz = np.clip(np.floor(ctr[:, 2] / fp[L.WZ]).astype(int), 0, ip[L.NCZ] - 1)
    return (cx * ip[L.NCY] + cy) * ip[L.NCZ] + cz


def _nearest(d, box, delta):
    """Nearest Lees–Edwards image of separations d (n, 3) (written here, not the kernel's)."""
    d = d.copy()
    up = d[:, 1] > box[1] / 2
    dn = d[:, 1] < -box[1] / 2
    d[up, 1] -= box[1]
    d[up, 0] -= delta
    d[dn, 1] += box[1]
    d[dn, 0] += delta
    for a in (0, 2):
        d[:, a] -= box[a] * np.round(d[:, a] / box[a])
    return d


@pytest.mark.parametrize("kw", [dict(phi=0.5, e_n=0.9, e_t=-1.0, n_particles=500, seed=3),
                                dict(phi=0.62, e_n=0.95, e_t=0.4, n_particles=256, seed=4),
                                dict(phi=0.45, e_n=1.0, shear_rate=0.0, n_particles=500,
                                     seed=5)])
def test_neighbour_lists_hold_every_pair_that_can_meet(kw):
    # brute force over all pairs at several moments: every particle is inside its shell, the
    # lists are symmetric and hold every pair whose centres are closer than 1 + 2 δ_s (through
    # the Lees–Edwards boundary too), so no pair closer than one diameter can be missed
    from hybridshear.edmd.simulation import Simulation
    from hybridshear.scene import Scene
    sim = Simulation(Scene(equilibrate=10, produce=10, **kw))
    n = sim.scene.n_particles
    iu, ju = np.triu_indices(n, 1)
    for _ in range(4):
        sim.advance_collisions(3 * n)
        s = sim.s
        t = s["clk"][L.T_NOW]
        g = s["fp"][L.GAMMA]
        skin = s["fp"][L.SKIN]
        box = s["fp"][[L.LX, L.LY, L.LZ]]
        delta = sim.lees_edwards_offset if g > 0 else 0.0
        x = s["pos"] + s["vel"] * (t - s["tp"])[:, None]
        ctr = s["ctr"].astype(float)
        c = ctr.copy()
        if g > 0:
            c[:, 0] += g * ctr[:, 1] * (t - s["tb"])
        assert np.max(np.linalg.norm(x - c, axis=1)) <= skin * (1 + 1e-9)
        nbr, nn = s["nbr"], s["nn"]
        lists = [set(nbr[i, :nn[i]].tolist()) for i in range(n)]
        for i in range(n):
            assert len(lists[i]) == nn[i] and i not in lists[i]
            assert all(i in lists[j] for j in lists[i])
        dc = np.linalg.norm(_nearest(c[ju] - c[iu], box, delta), axis=1)
        close = np.nonzero(dc < 1 + 2 * skin)[0]
        assert close.size > n  # the test sees many such pairs
        for k in close:
            assert ju[k] in lists[iu[k]], (iu[k], ju[k], dc[k])
        dx = np.linalg.norm(_nearest(x[ju] - x[iu], box, delta), axis=1)
        assert dx.min() > 1 - 1e-9
    assert sim.diagnostics["overlaps"] == 0


def test_lees_edwards_fold_and_unwrap_are_inverse():
    # a position above the box folds to x − δ, v_x − γ̇L_y, i_y + 1; unwrap_x undoes the x part
    from hybridshear.edmd import lees_edwards as LE
    lx, ly, gamma, delta = 7.0, 7.0, 0.8, 2.5
    for y, f in ((8.0, 1), (-0.5, -1), (3.0, 0), (15.0, 2)):
        x, yy, vx, iy = LE.fold_y(1.0, y, 0.3, 0, ly, delta, gamma)
        assert iy == f and 0.0 <= yy < ly
        assert vx == pytest.approx(0.3 - f * gamma * ly)
        assert LE.unwrap_x(np.array([x]), 0, iy, lx, delta)[0] == pytest.approx(1.0)


def _reference_tool():
    import importlib.util
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("edmd_engine_reference",
                                                  root / "tools" / "edmd_engine_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, root / "tests" / "data" / "edmd_cell_engine_reference.json"


@pytest.mark.slow
def test_agrees_with_the_cell_engine():
    # the neighbour-list engine against the numbers the cell engine (commit cf58396, 27-cell
    # predictions and cell-crossing events) gave on the same scenes: T, pressure, P_xy and the
    # collision rate within 2 combined standard errors (another seed path, the same physics)
    import json
    tool, ref_path = _reference_tool()
    ref = json.loads(ref_path.read_text())["scenes"]
    new = tool.run()
    z = tool.z_scores(new, ref)
    assert set(z) == set(tool.SCENES)
    bad = {(s, k): round(v, 2) for s, row in z.items() for k, v in row.items() if abs(v) >= 2}
    assert not bad, z
    assert all(new[s]["overlaps"] == 0 for s in new)


def test_a_cell_engine_checkpoint_resumes():
    # tests/data/edmd_cell_engine.ck: written by the cell engine (commit cf58396) mid-production
    # (N = 108, phi = 0.5, e_n = 0.9, seed 3).  Its particles continue with new shells and lists:
    # the same positions and velocities at the same time, then a run that finishes cleanly
    from pathlib import Path
    from hybridshear.edmd.simulation import Simulation
    from hybridshear.io.checkpoint import load_checkpoint
    path = Path(__file__).parent / "data" / "edmd_cell_engine.ck"
    _, arrays = load_checkpoint(path, "edmd")
    hot = arrays["hot"]
    t = arrays["clk"][L.T_NOW]
    x = hot[:, 0:3] + hot[:, 3:6] * (t - hot[:, 6])[:, None]  # old layout: pos, vel, tp
    order = np.empty(len(x), int)
    order[arrays["label"]] = np.arange(len(x))
    sim = Simulation.from_checkpoint(path)
    snap = sim.snapshot()
    assert sim.collisions == int(arrays["cnt"][L.C_COLL])
    # the cell engine kept every particle in the box: its positions are the wrapped ones
    np.testing.assert_allclose(snap["position"], x[order], atol=1e-9)
    np.testing.assert_allclose(snap["velocity"], hot[order, 3:6], atol=1e-12)
    doc = sim.run(progress=False)
    assert doc["status"] != "failed" and doc["diagnostics"]["overlaps"] == 0
    assert doc["cost"]["collisions"] == sim.plan.total


@pytest.mark.parametrize("gamma", [1.0, 0.0])
def test_chunked_list_test_agrees_with_listed(gamma):
    # the rebuild's branch-free test of a gathered chunk gives listed()'s answer for every
    # separation: inside the box, across the Lees–Edwards boundary, drifted several boxes in x
    # and within rounding of the list range
    from hybridshear.edmd import neighbours as NB
    fp = np.zeros(L.N_FP)
    fp[[L.LX, L.LY, L.LZ]] = 7.3
    fp[L.GAMMA] = gamma
    fp[L.HORIZON] = 0.5 / gamma if gamma > 0 else np.inf
    fp[L.SKIN] = 0.2
    rng = np.random.default_rng(8)
    m = NB.LINK_CHUNK
    r = 1.0 + 2.0 * fp[L.SKIN] + NB.LIST_TOL
    for delta in (0.0, 2.9, 6.1):
        buf = np.zeros((4, m))
        buf[0] = rng.uniform(-2.5, 2.5, m) * 7.3
        buf[1] = rng.uniform(-1.0, 1.0, m) * 7.3
        buf[2] = rng.uniform(-1.0, 1.0, m) * 7.3
        near = rng.random(m) < 0.5  # half of them close to the list range
        u = rng.normal(size=(m, 3))
        u *= (r * (1 + rng.uniform(-1e-12, 1e-12, m)) / np.linalg.norm(u, axis=1))[:, None]
        buf[0:3, near] = (u[near] + rng.integers(-2, 3, (near.sum(), 3)) * 7.3).T
        NB._test_chunk(m, buf, delta, fp)
        want = [NB.listed(0.0, 0.0, 0.0, buf[0, k], buf[1, k], buf[2, k], delta, fp)
                for k in range(m)]
        assert buf[3].tolist() == [1.0 if w else 0.0 for w in want]
        assert 0 < sum(want) < m


@pytest.mark.parametrize("skin, ncell", [(0.2, 6), (0.4, 5)])
@pytest.mark.parametrize("gamma", [1.0, 0.0])
def test_candidate_cells_hold_every_listed_partner(gamma, skin, ncell):
    # the cells searched by a rebuild (under shear one x window per column of cells, from its
    # y separations and reach) hold every centre that belongs in the lists, at any time of the
    # epoch, through the Lees–Edwards boundary too: brute force over centres near the range,
    # the list criterion written here from its definition (the centres, drifting apart at
    # γ̇Δy in x, come within 1 + 2δ_s of each other at some time of the next H)
    from hybridshear.edmd import neighbours as NB
    length = 9.6
    fp = np.zeros(L.N_FP)
    fp[[L.LX, L.LY, L.LZ]] = length
    fp[[L.WX, L.WY, L.WZ]] = length / ncell
    fp[L.GAMMA] = gamma
    fp[L.HORIZON] = 0.5 / gamma if gamma > 0 else np.inf
    fp[L.SKIN] = skin
    ip = np.zeros(L.N_IP, dtype=np.int64)
    ip[[L.NCX, L.NCY, L.NCZ]] = ncell
    clk = np.zeros(L.N_CLK)
    clk[L.DELTA0] = 3.7
    rng = np.random.default_rng(11)
    r = 1.0 + 2.0 * fp[L.SKIN]
    h = fp[L.HORIZON] if gamma > 0 else 0.0
    out = np.empty(9 * ncell, np.int64)
    s = np.linspace(0.0, 1.0, 41)
    w = fp[L.WX]
    for _ in range(300):
        t = rng.uniform(0.0, 0.25)
        xe, y, z = rng.uniform(0, length, 3)      # centre i: epoch x, height, depth
        x = xe + gamma * y * t                    # its x now
        cand = out[:NB.candidate_cells(xe, y, z, t, fp, ip, clk, out)]
        # separations of centres j now, near the list range stretched by the shear window
        d = rng.uniform(-1, 1, (1000, 3)) * [r * (1 + gamma), r, r]
        path = d[:, 0:1] + gamma * d[:, 1:2] * h * s      # Δx over the next H
        near = (path ** 2 + (d[:, 1:2] ** 2 + d[:, 2:3] ** 2)).min(axis=1) < (r - 1e-9) ** 2
        d = d[near]
        # j's own coordinates in the box (its image through the y boundary shifted by δ)
        cross = np.floor((y + d[:, 1]) / length)
        delta = clk[L.DELTA0] + gamma * length * t if gamma > 0 else 0.0  # no shift at rest
        yj = y + d[:, 1] - cross * length
        xj = x + d[:, 0] - cross * delta - gamma * yj * t  # epoch x
        zj = (z + d[:, 2]) % length
        cells = ((np.floor((xj % length) / w).astype(int) * ncell
                  + np.minimum(np.floor(yj / w).astype(int), ncell - 1)) * ncell
                 + np.minimum(np.floor(zj / w).astype(int), ncell - 1))
        missed = ~np.isin(cells, cand)
        assert not missed.any(), (t, xe, y, z, d[missed][:3])


def _cache_check():
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    import edmd_cache_check
    return edmd_cache_check


def test_the_cache_check_finds_what_the_kernel_compiles_in():
    # the files whose code the kernel's compiled functions hold, read off kernel.py's imports
    # (and theirs): neighbours.py (NB), the heap, the Lees–Edwards map, the collision rule, the
    # prefetch intrinsic and the layout constants
    from pathlib import Path
    from hybridshear.edmd import kernel
    pkg = Path(kernel.__file__).parent
    deps = _cache_check().imported_sources(Path(kernel.__file__))
    for name in ("neighbours.py", "calendar.py", "lees_edwards.py", "prefetch.py", "layout.py"):
        assert pkg / name in deps, name
    assert pkg.parent / "collide.py" in deps
    assert Path(kernel.__file__) not in deps


def test_no_numba_cache_is_older_than_its_code():
    # Numba keys a cached function on its own file only, yet a compiled kernel holds the code
    # of the helpers it calls from other files: after an edit to neighbours.py alone the cached
    # kernel.py functions would run the old helpers.  When this fails, delete the stale
    # entries (``python tools/edmd_cache_check.py --clear``, or NUMBA_CACHE_DIR /
    # hybridshear/**/__pycache__/*.nb[ic]) and run again.
    stale = _cache_check().stale_entries()
    assert not stale, (f"{len(stale)} stale Numba cache entries, e.g. {stale[0][0]} is older "
                       f"than {stale[0][1]}: run python tools/edmd_cache_check.py --clear")


def test_heap_arrays_put_every_group_of_grandchildren_on_whole_cache_lines():
    # slot s's 16 grandchildren are 16s + 5 ... 16s + 20: two 64-byte lines of keys, one of
    # particles, and each group of 4 children inside one line
    from hybridshear.edmd.calendar import heap_arrays
    for n in (1, 100, 4001):
        heap, hkey = heap_arrays(n)
        assert heap.shape == hkey.shape == (n,) and heap.dtype == np.int32 \
            and hkey.dtype == np.float64 and not heap.any() and not hkey.any()
        for s in range(3):
            assert (hkey.ctypes.data + 8 * (16 * s + 5)) % 64 == 0
            assert (heap.ctypes.data + 4 * (16 * s + 5)) % 64 == 0
        for c in (1, 5, 9):  # a group of children never straddles a line
            assert (hkey.ctypes.data + 8 * c) // 64 == (hkey.ctypes.data + 8 * (c + 3)) // 64


def test_row_fields_share_their_particles_row_without_overlap():
    # every field of a row group lies inside its particle's row, and writing one field leaves
    # the others as they were (the byte offsets of layout.ROWS do not overlap)
    s = {}
    n = 9
    L.row_views(s, n)
    rng = np.random.default_rng(2)
    want = {}
    for group, fields, width in L.ROWS:
        rows = s[group]
        assert rows.shape == (n, width) and rows.ctypes.data % 64 == 0
        for name, dt, off, cols in fields:
            a = s[name]
            assert a.dtype == np.dtype(dt) and a.shape == ((n, cols) if cols else (n,))
            for i in (0, 4, n - 1):
                lo = a[i:i + 1].ctypes.data
                assert rows[i].ctypes.data <= lo and lo + a.dtype.itemsize * max(cols, 1) \
                    <= rows[i].ctypes.data + width
            v = rng.integers(-100, 100, a.shape).astype(dt)
            a[...] = v
            want[name] = v
    for name, v in want.items():
        assert np.array_equal(s[name], v), name
    # relayout copies the fields of any layout into fresh rows
    t = {k: v.copy() for k, v in want.items()}
    t["hot"] = rng.random((n, L.N_HOT))
    hot = t["hot"].copy()
    L.relayout(t)
    assert np.array_equal(t["hot"], hot) and t["hot"].ctypes.data % 64 == 0
    for name, v in want.items():
        assert np.array_equal(t[name], v) and t[name].base is not None, name
