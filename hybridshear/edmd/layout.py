"""Index layout of the small parameter/counter/accumulator arrays shared by the EDMD kernels.

Numba kernels take plain arrays; these constants name their slots.
"""
# --- fp: float parameters ---------------------------------------------------------------
LX, LY, LZ, GAMMA, EN, ET, INERTIA, WX, WY, WZ, TC, V0, HORIZON, REBASE, SKIN, MARGIN = range(16)
N_FP = 16
# WX..WZ: width of the cells of the shell centres; SKIN: shell radius δ_s (a particle's neighbour
# list holds every particle whose centre is within 1 + 2 δ_s of its own); MARGIN: extra x reach m
# (unused); HORIZON: lifetime H of a list under shear (:mod:`hybridshear.edmd.neighbours`)
# --- ip: integer parameters -------------------------------------------------------------
NCX, NCY, NCZ, GUARD, NBINS, ROUGH, MEASURING = range(7)
N_IP = 7
# --- clk: clock -------------------------------------------------------------------------
T_NOW, DELTA0, T_OFFSET = range(3)
N_CLK = 3
# --- cnt: integer counters --------------------------------------------------------------
# C_CELL: neighbour-list rebuilds on a shell exit; C_HORIZON: rebuilds when a list expires (shear);
# C_GLOBAL: rebuilds of every list (a list was full: the shell shrinks); C_NNMAX: longest list
(C_COLL, C_EVENTS, C_OVERLAPS, C_GUARD, C_INVALID, C_CELL, C_STATUS, C_BAD, C_REBASE,
 C_HORIZON, C_RAPID, C_GLOBAL, C_NNMAX) = range(13)
N_CNT = 13
# status codes (cnt[C_STATUS])
ST_OK, ST_COLLAPSE, ST_NAN, ST_BADCONTACT, ST_LISTFULL = 0, 1, 2, 3, 4
# --- diag: float diagnostics --------------------------------------------------------------
D_MAXOVERLAP, D_MINDIST = range(2)
N_DIAG = 2
# --- acc: block accumulator (production only) -----------------------------------------
A_NCOLL = 0          # collisions in the block
A_DE = 1             # Σ ΔE (energy dissipated)
A_PC = 2             # 9: Σ (r_i − r_j) ⊗ J_i  (collisional virial, eq. 3.28 up to sign)
A_K = 11             # 9: Σ_i ∫ c c dt  (kinetic stress × V)
A_W = 20             # 3: Σ_i ∫ ω dt
A_WW = 23            # 9: Σ_i ∫ ω ω dt
A_Y6 = 32            # 14: Σ Re/Im Y_6m(k), m = 0..6 over collision bonds
A_Q6P = 46           # 2: Σ cos 6θ, sin 6θ in the x–z plane
A_TIME = 48          # block duration (set by Python)
A_GUARD = 49         # collapse-guard uses in the block
N_ACC = 50
# --- profiles (nbins, N_PROF) -------------------------------------------------------------
P_TIME, P_VX, P_C2, P_WZ, P_CX = range(5)
N_PROF = 5
# --- event kinds ------------------------------------------------------------------------
EV_NONE = -1
EV_COLLISION = 6
EV_HORIZON = 7          # rebuild: the list expires (shear: the centres drift apart)
EV_EXIT = 8             # rebuild: the particle leaves its shell

# --- hot per-particle state: position, velocity and own time in one 64-byte row -------------
#: columns of the ``hot`` array: x y z at time tp, v_x v_y v_z, tp, tb (when the particle's
#: neighbour list was built); a neighbour scan touches one cache line per particle
HOT_POS, HOT_VEL, HOT_TP, HOT_TB, N_HOT = 0, 3, 6, 7, 8


def hot_array(n: int):
    """An (n, 8) float64 array whose rows start on 64-byte boundaries (one cache line each)."""
    import numpy as np
    return _aligned_rows(n, N_HOT, np.float64)


def hot_views(s: dict) -> None:
    """Set ``pos``, ``vel``, ``tp``, ``tb`` of the state dict to views of its ``hot`` array."""
    h = s["hot"]
    s["pos"] = h[:, HOT_POS:HOT_POS + 3]
    s["vel"] = h[:, HOT_VEL:HOT_VEL + 3]
    s["tp"] = h[:, HOT_TP]
    s["tb"] = h[:, HOT_TB]


# --- rows of per-particle fields: views of one array of aligned rows -----------------------
#: (field, dtype, byte offset in the row, columns; 0 for a 1-D field) of the ``warm`` rows:
#: the fields that a collision, a prediction or a pop reads or writes besides the hot row, so
#: that a particle's event misses one line for them instead of one per array (at N = 256 000
#: the state is five times the last-level cache)
WARM = (("nonaff", "f8", 0, 3), ("tlast", "f8", 24, 0), ("tacc", "f8", 32, 0),
        ("count", "i4", 40, 0), ("rapid", "i4", 44, 0), ("ev_j", "i4", 48, 0),
        ("ev_jc", "i4", 52, 0), ("ev_kind", "i1", 56, 0), ("nn", "i1", 57, 0),
        ("wh", "i4", 60, 0))
#: the ``centre`` rows (16 bytes, four to a line): shell centre and the next particle of its
#: cell's list, which a list rebuild reads together for every candidate of the cells it scans
CENTRE = (("ctr", "f4", 0, 3), ("nxt", "i4", 12, 0))
#: bytes of a warm row (one cache line)
WARM_ROW = 64
#: row arrays of the state dict: name, fields, bytes a row
ROWS = (("warm", WARM, WARM_ROW), ("centre", CENTRE, 16))
#: the fields held in rows (their arrays are views)
ROW_NAMES = tuple(f[0] for _, fields, _ in ROWS for f in fields)


def _aligned_rows(n: int, width: int, dtype):
    """A zeroed (n, width) array of ``dtype`` whose rows start on 64-byte boundaries (the
    first row; every row when width × itemsize divides or is a multiple of 64)."""
    import numpy as np
    size = np.dtype(dtype).itemsize
    buf = np.zeros(n * width + 64 // size, dtype)
    off = (-buf.ctypes.data % 64) // size
    return buf[off:off + n * width].reshape(n, width)


def row_views(s: dict, n: int) -> None:
    """Give the state dict ``s`` fresh zeroed row arrays of n rows (:data:`ROWS`) and set their
    fields to views of them (strided arrays: row i of every field of a group in one row)."""
    import numpy as np
    for group, fields, width in ROWS:
        w = _aligned_rows(n, width, np.uint8)
        s[group] = w
        for name, dt, off, cols in fields:
            size = np.dtype(dt).itemsize
            v = w[:, off:off + size * max(cols, 1)].view(dt)
            s[name] = v if cols else v[:, 0]


def queue_rows(n: int):
    """Zeroed (n, 4) int32 rows of the bucket queue, 16 bytes each, four to a cache line."""
    import numpy as np
    return _aligned_rows(n, 4, np.int32)


def queue_views(s: dict) -> None:
    """Set ``qt``, ``qnx``, ``qpv`` of the state dict to views of its ``qrec`` rows (16 bytes a
    particle: event time and both links, so that a change of a list touches one line a
    particle)."""
    r = s["qrec"]
    s["qt"] = r.view("f8")[:, 0]
    s["qnx"] = r[:, 2]
    s["qpv"] = r[:, 3]


def relayout(s: dict) -> None:
    """Copy the hot and row fields and the queue rows of the state dict ``s`` (arrays of any
    layout, e.g. read from a checkpoint or copied) into fresh aligned rows, in place of the
    arrays."""
    n = s["hot"].shape[0]
    hot = hot_array(n)
    hot[:] = s["hot"]
    s["hot"] = hot
    hot_views(s)
    old = {k: s[k] for k in ROW_NAMES}
    row_views(s, n)
    for k in ROW_NAMES:
        s[k][...] = old[k]
    if "qrec" in s:
        q = queue_rows(s["qrec"].shape[0])
        q[:] = s["qrec"]
        s["qrec"] = q
        queue_views(s)


def state_nbytes(s: dict, names) -> int:
    """Bytes of the arrays ``names`` of the state dict, the row arrays counted whole (padding
    included) in place of their fields."""
    return sum(s[k].nbytes for k in names if k not in ROW_NAMES) + \
        sum(s[g].nbytes for g, _, _ in ROWS)


# --- the kernel state in named containers (namedtuples of arrays; Numba accepts them) ------
from collections import namedtuple  # noqa: E402

#: per-particle state (a simulation's ``tacc`` … ``count`` are views of the warm rows, :data:`ROWS`):
#: the hot rows (of which pos, vel, tp, tb are views), position at the particle's own time
#: ``tp``, lab velocity, angular velocity,
#: build time of its neighbour list ``tb``, start of its open accounting interval, non-affine
#: displacement, last collision time, run of rapid collisions, collision counter (invalidates
#: stale predictions), image counts, original number (the kernel keeps the particles in spatial
#: order, :func:`~hybridshear.edmd.kernel.resort`)
Particles = namedtuple("Particles",
                       "hot pos vel omg tp tb tacc nonaff tlast rapid count img label")
#: neighbour lists: shell centre of every particle (float32), the cells of the centres (heads and
#: singly linked lists), the lists (n, K) and their lengths (``ctr`` and ``nxt`` views of the
#: centre rows, ``nn`` of the warm rows)
Cells = namedtuple("Cells", "ctr head nxt nbr nn")
#: one scheduled event per particle (kind, partner, partner's counter) and its queue: the heap
#: (particle and key of every slot, slot of every particle: :mod:`hybridshear.edmd.calendar`;
#: the key of particle i's slot, ``hkey[hpos[i]]``, is the time of its event) or, from
#: ``BUCKET_MIN_N`` particles on, the bucket queue (:mod:`hybridshear.edmd.buckets`: ``qt``,
#: ``qnx``, ``qpv`` views of the ``qrec`` rows, ``wh`` of the warm rows: row s holds the
#: particle of window slot s); the queue not in use has empty arrays
Events = namedtuple("Events", "ev_kind ev_j ev_jc heap hkey hpos qt qnx qpv wh bh qs qf")
#: block accumulators, y-profiles, counters, float diagnostics
Tally = namedtuple("Tally", "acc prof cnt diag")
#: float and integer parameters, clock
Params = namedtuple("Params", "fp ip clk")
CONTAINERS = (Particles, Cells, Events, Tally, Params)


def pack(s: dict) -> tuple:
    """The kernel containers (Particles, Cells, Events, Tally, Params) over the arrays of the
    state dict ``s`` (keyed by the field names; the arrays are shared, not copied)."""
    return tuple(c(*(s[k] for k in c._fields)) for c in CONTAINERS)
