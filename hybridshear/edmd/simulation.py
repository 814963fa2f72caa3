"""The event-driven simulation: a thin class that owns the state arrays and drives the kernels.

:meth:`Simulation.execute` is the run loop: it advances the event loop from one firing of its
operations (:mod:`hybridshear.edmd.operations`) to the next; :meth:`Simulation.run` builds the
operations of a scene (its run plan, H5MD frames, checkpoints, a progress bar, a stop) and runs
them.  The anti-drag drive (:mod:`hybridshear.edmd.drive`) and the homogeneous cooling state
(:mod:`hybridshear.edmd.cooling`) are protocols built from the same public surface.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from hybridshear.collide import GUARD_CODES
from hybridshear.edmd import kernel as K
from hybridshear.edmd import layout as L
from hybridshear.edmd import operations as ops
from hybridshear.edmd import buckets as BQ
from hybridshear.edmd.calendar import heap_arrays, heap_build_order
from hybridshear.edmd.lattice import box_length, fcc_positions, initial_velocities
from hybridshear.edmd.observables import block_values, combine_blocks, profiles
from hybridshear.io.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from hybridshear.checks import finish
from hybridshear.io.result import cpu_seconds, make_result
from hybridshear.errors import OverlapError  # noqa: F401 (re-exported)
from hybridshear.scene import Scene, SceneError
from hybridshear.stats import standard_error

#: number of y bins of the in-run profiles (Kumaran 2009, fig. 2)
PROFILE_BINS = 20
#: at most this many cells per particle (only very dilute boxes, φ ≲ 0.008, reach it)
MAX_CELLS_PER_PARTICLE = 64
#: collapse by the clock (:meth:`Simulation._check_stall`): at least this many collisions ...
STALL_MIN_COLLISIONS = 1000
#: ... averaging less than this many time units / N each
STALL_DT = 1e-9
#: at most this many collisions per kernel call
CHUNK = 200_000
#: a kernel call lasts about this long (wall seconds; its event bound adapts to the rate), so
#: that signals and progress act within about a second in every regime
CALL_SECONDS = 0.2
#: first event bound of a kernel call, and its limits
EVENT_STEP = (50_000, 2_000, 20_000_000)
#: scene fields a resumed run may change
RESUME_MAY_CHANGE = ("equilibrate", "produce", "n_blocks", "collapse_guard", "tc_time", "v0")
#: the state arrays saved in a checkpoint, in order
STATE = ("hot", "omg", "tacc", "nonaff", "tlast", "rapid", "count", "img", "label",
         "ctr", "head", "nxt", "nbr", "nn", "ev_kind", "ev_j", "ev_jc", "heap", "hkey",
         "hpos", "qrec", "wh", "bh", "qs", "qf", "acc", "prof", "cnt", "diag", "fp", "ip", "clk")
#: the arrays of the bucket queue (absent from checkpoints of earlier versions)
QUEUE = ("qrec", "wh", "bh", "qs", "qf")
#: from this many particles on the events are kept in the bucket queue
#: (:mod:`hybridshear.edmd.buckets`) instead of the 4-ary heap (:mod:`hybridshear.edmd.calendar`):
#: both in one process, alternated stretches, collisions per CPU s of the bucket queue over the
#: heap's (median paired ratios, sheared / elastic): 0.92 / 0.91 at N = 4000, 0.97 / 0.97 at
#: 32 000, 1.00 / 0.99 at 108 000, 1.02 / 1.04 at 256 000; against main 1.14 / 1.11 at 10⁶
BUCKET_MIN_N = 200_000
#: room in every neighbour list (the lists hold ~8-14 at phi 0.5-0.63; a full one shrinks every
#: shell, :func:`hybridshear.edmd.kernel.build_lists`)
LIST_ROOM = 24
#: shell radius δ_s of the neighbour lists (lists of the centres within 1 + 2δ_s) without shear
#: (one-process interleaved runs at N = 4000 gave 1.06-1.14x elastic for 0.25 against 0.2)
SKIN_EQUILIBRIUM = 0.25
#: under shear the shell radius depends on φ (:func:`shell_radius`): (φ, δ_s) points, interpolated
#: linearly, held constant beyond the ends.  A larger shell means fewer exits (rebuilds) per
#: collision but more partners per prediction and wider cells.  The points are the optima
#: measured in one process (alternated stretches, medians; N = 500 at e_n 0.6-0.98 smooth and
#: rough, N = 4000 at φ 0.45-0.6): a dilute flight (Enskog mean free path 0.9 at φ 0.1)
#: leaves a 0.2 shell ~4 times, which a shell of 0.5 cuts to ~1.3 (0.6x the cost per
#: collision at φ 0.1, 0.7x at 0.2, 0.87x at 0.3); from φ 0.4 to 0.55 the optimum is flat
#: around 0.2-0.25 (within ±4 %; at N = 4000, 0.165-0.17 cost 1.03-1.07x at φ 0.5-0.55);
#: above, the cage holds the particle and 0.1-0.15 is best (0.87-0.96x at φ 0.6)
SHELL_TABLE = ((0.1, 0.5), (0.2, 0.4), (0.3, 0.3), (0.4, 0.25), (0.5, 0.2), (0.55, 0.2),
               (0.6, 0.12))
#: lifetime of a list under shear, in strain γ̇H: its pairs drift apart by γ̇ΔyH in x meanwhile
LIST_STRAIN = 0.5
#: the clock is rebased (all times shifted to 0, the centres put in the cells of the new epoch)
#: every REBASE_TIME / γ̇: the cells' reach grows with the time since
REBASE_TIME = 0.25


def _queue_arrays(s: dict, n: int) -> None:
    """Fresh arrays of the event queue of n particles into the state dict: the 4-ary heap
    below ``BUCKET_MIN_N``, the bucket queue from it on (the other's arrays empty)."""
    bucketed = n >= BUCKET_MIN_N
    m = 0 if bucketed else n
    s["heap"], s["hkey"] = heap_arrays(m)  # (cache-line aligned)
    s["hkey"][:] = np.inf
    s["hpos"] = np.zeros(m, dtype=np.int32)
    s["qrec"] = L.queue_rows(n if bucketed else 0)
    L.queue_views(s)
    s["qt"][:] = np.inf
    q = BQ.bq_arrays(0)
    s["bh"] = np.full(BQ.bucket_count(n) + 1 if bucketed else 0, -1, dtype=np.int32)
    s["qs"], s["qf"] = q["qs"], q["qf"]


def _saved_event_times(arrays: dict, n: int, path) -> np.ndarray:
    """The event times of a checkpoint's queue of n particles: ``qt`` of its bucket queue's
    rows, or its heap's keys (the heap a permutation of the particles)."""
    try:
        bh = arrays.get("bh")
        if bh is not None and np.shape(bh)[0] > 0:
            q = np.asarray(arrays["qrec"])
            if q.dtype != np.int32 or q.shape != (n, 4):
                raise ValueError(f"qrec is {q.dtype}{q.shape} for {n} particles")
            return np.ascontiguousarray(q).view(np.float64)[:, 0].copy()
        heap = np.asarray(arrays["heap"])
        hkey = np.asarray(arrays["hkey"], dtype=float)
        if heap.dtype.kind != "i" or heap.shape != (n,) or hkey.shape != (n,):
            raise ValueError(f"heap {heap.dtype}{heap.shape}, keys {hkey.shape} for {n} "
                             "particles")
        heap = heap.astype(np.int64)
        if not np.array_equal(np.sort(heap), np.arange(n)):
            raise ValueError("the heap is no permutation of the particles")
        ev_t = np.full(n, np.inf)
        ev_t[heap] = hkey
        return ev_t
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        raise CheckpointError(f"checkpoint {path}: event queue unreadable ({exc})") from None


def _queue_from_saved(arrays: dict, fresh: dict, ev_t: np.ndarray | None,
                      path) -> np.ndarray | None:
    """Fit, in place, the queue arrays of a checkpoint to the queue this version keeps for its
    size (``fresh``, a new state of the scene): a checkpoint of the same queue (a bucket queue
    of as many buckets) is kept (None is returned); else the queue arrays become fresh ones
    and the saved event times are returned, to be filed into them after loading — those of
    its bucket queue or heap, of a version before the bucket queue (``QUEUE`` absent; its
    heap kept if this version uses one), or ``ev_t``, those of a binary heap's checkpoint."""
    n = fresh["hot"].shape[0]
    bucketed = fresh["bh"].shape[0] > 0
    if "qrec" in arrays:
        try:
            bh_shape = np.shape(arrays["bh"])
            saved_bucketed = bh_shape[0] > 0
        except (KeyError, IndexError) as exc:
            raise CheckpointError(f"checkpoint {path}: array 'bh' unreadable ({exc})") from None
        if saved_bucketed == bucketed and (not bucketed or bh_shape == fresh["bh"].shape):
            return None
    elif not bucketed:
        for k in QUEUE:
            arrays[k] = fresh[k].copy()
        return None
    if ev_t is None:
        ev_t = _saved_event_times(arrays, n, path)
    if ev_t.shape != (n,):
        raise CheckpointError(f"checkpoint {path}: {ev_t.shape[0]} event times for {n} "
                              "particles")
    for k in QUEUE + ("heap", "hkey", "hpos"):
        arrays[k] = fresh[k].copy()
    return ev_t


class MemoryRefused(SceneError):
    """The scene needs more memory than the machine has available."""


#: bytes per particle of the state arrays (STATE): the hot row (position, velocity, own time,
#: list build time: 8 float64), the warm row (nonaff, tlast, tacc, count, rapid, ev_j, ev_jc,
#: ev_kind, nn, wh: 64 bytes in 64, :data:`~hybridshear.edmd.layout.WARM`), the centre row (ctr
#: n×3 float32, nxt int32), omg (n×3 float64), hkey (8 bytes), img (n×3 int32), label, heap,
#: hpos (int32), the neighbour list (LIST_ROOM int32); the bucket queue's rows (16 bytes) in place
#: of hkey, heap and hpos (and its bucket heads, 4 bytes a bucket, not counted here)
STATE_BYTES_PER_PARTICLE = 64 + sum(width for _, _, width in L.ROWS) + 24 + 8 + 12 + 3 * 4 + 4 * LIST_ROOM


def shell_radius(phi: float, sheared: bool = True) -> float:
    """The default shell radius δ_s at packing fraction φ (before the box's limit,
    :func:`list_geometry`): ``SHELL_TABLE`` interpolated under shear, ``SKIN_EQUILIBRIUM``
    without."""
    if not sheared:
        return SKIN_EQUILIBRIUM
    x, y = zip(*SHELL_TABLE)
    return float(np.interp(phi, x, y))


def max_shell(length: float) -> float:
    """The largest shell radius a box of edge ``length`` allows: a listed pair must stay closer
    than half a box, (1 + 4δ_s)(1 + LIST_STRAIN) < L/2 (with a margin of 10 %)."""
    return 0.9 * (0.5 * length / (1.0 + LIST_STRAIN) - 1.0) / 4.0


def list_geometry(length: float, n: int, sheared: bool = True,
                  shell: float | None = None) -> tuple[float, int]:
    """Shell radius and centre cells per side of a box of edge ``length`` with ``n`` particles.

    Separations are taken to the nearest image, so a listed pair must stay closer than half a
    box (:func:`max_shell`); the cells are at least 1 + 2δ_s wide, three or more per side (else
    one cell holds every particle), at most ``MAX_CELLS_PER_PARTICLE`` per particle.  The shell
    radius is ``shell`` if given (it must lie in (0, max_shell]), else :func:`shell_radius` of
    the box's φ, limited to :func:`max_shell`.
    """
    top = max_shell(length)
    if shell is not None:
        if not (math.isfinite(shell) and 0.0 < shell <= top):
            raise SceneError(f"shell_radius={shell!r} is invalid: allowed 0 < shell_radius <= "
                             f"{top:.6g} (this box)")
        skin = float(shell)
    else:
        phi = n * math.pi / 6.0 / length ** 3
        skin = min(shell_radius(phi, sheared), top)
    ncell = int(math.floor(length / (1.0 + 2.0 * skin + 1e-6)))
    ncell = min(ncell, max(3, int((MAX_CELLS_PER_PARTICLE * n) ** (1.0 / 3.0))))
    return skin, (ncell if ncell >= 3 else 1)


#: bytes per particle of one snapshot (position, velocity, non-affine, image, omega: n×3 × 8)
SNAPSHOT_BYTES_PER_PARTICLE = 5 * 24
#: bytes per particle of the FCC start and the initial velocities (temporary arrays)
START_BYTES_PER_PARTICLE = 6 * 24
#: bytes per particle the H5MD writer holds for a frame (one chunk per per-particle element)
H5MD_BYTES_PER_PARTICLE = 6 * 24


def cells_per_side(scene: Scene) -> int:
    """Cells per box edge: cells at least one diameter wide, at most ``MAX_CELLS_PER_PARTICLE``
    per particle (wider cells stay correct; without the cap φ → 0 asks for ~(L/d)³ cells)."""
    length = box_length(scene)
    ncell = int(math.floor(length / 1.0))
    return min(ncell, max(3, int((MAX_CELLS_PER_PARTICLE * scene.n_particles) ** (1.0 / 3.0))))


def memory_estimate(scene: Scene, h5md: bool = True) -> int:
    """Bytes a run of ``scene`` needs: the state arrays, the cell heads, a snapshot, the
    temporary arrays of the start and (``h5md``) the H5MD writer's frame buffers.  A resumed run
    also builds one fresh state to check the checkpoint against (twice the state)."""
    n = scene.n_particles
    per = STATE_BYTES_PER_PARTICLE + SNAPSHOT_BYTES_PER_PARTICLE + START_BYTES_PER_PARTICLE
    if h5md:
        per += H5MD_BYTES_PER_PARTICLE
    ncell = list_geometry(box_length(scene), n, scene.shear_rate > 0)[1]
    return int(per * n + 4 * ncell ** 3)


def available_memory() -> int | None:
    """Bytes of memory available now (psutil, else /proc/meminfo's MemAvailable; None if
    neither can tell)."""
    try:
        import psutil
        return int(psutil.virtual_memory().available)
    except Exception:  # noqa: BLE001 - psutil missing or unsupported here
        pass
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(scene: Scene, h5md: bool = True) -> int:
    """Refuse (:class:`MemoryRefused`, one line with the estimate) a scene that needs more
    memory than is available; returns the estimate in bytes."""
    need = memory_estimate(scene, h5md)
    have = available_memory()
    if have is not None and need > have:
        raise MemoryRefused(
            f"n_particles={scene.n_particles} is invalid here: the run needs about "
            f"{_gib(need)} of memory ({need / scene.n_particles:.0f} bytes per particle), "
            f"{_gib(have)} is available; allowed n_particles <= "
            f"{int(have / (need / scene.n_particles)):d} on this machine")
    return need


def _gib(x: float) -> str:
    return f"{x / 2**30:.3g} GiB" if x >= 2**30 else f"{x / 2**20:.3g} MiB"


def conserves_energy(scene: Scene) -> bool:
    """True when collisions conserve kinetic energy: e_n = 1 and smooth (e_t = −1) or perfectly
    rough (e_t = 1) spheres."""
    return scene.e_n == 1.0 and scene.e_t in (-1.0, 1.0)


def steady_state_problem(scene: Scene) -> str | None:
    """Why a plain (undriven) run of ``scene`` has no steady state, or None.

    Sheared spheres whose collisions conserve energy are heated by the shear work −P_xy γ̇ with
    nothing to remove it: T grows without bound (no steady state to average).
    """
    if scene.shear_rate > 0 and conserves_energy(scene) and \
            getattr(scene, "drive", "none") == "none":
        kind = "smooth" if scene.e_t == -1.0 else "perfectly rough (e_t = 1)"
        return (f"e_n={scene.e_n!r} is invalid with shear_rate={scene.shear_rate!r} for "
                f"{kind} spheres: elastic collisions under shear have no steady state (the "
                "shear work heats the system without bound); allowed e_n < 1, a rough "
                "-1 < e_t < 1, shear_rate=0 (equilibrium), or drive=antidrag")
    return None


def cools_homogeneously(scene: Scene) -> bool:
    """True for γ̇ = 0 with dissipative collisions: the homogeneous cooling state
    (:mod:`hybridshear.edmd.cooling`)."""
    return scene.shear_rate == 0.0 and not conserves_energy(scene)


@dataclass
class RunPlan:
    """Collision-count targets of a run (absolute, cumulative)."""

    equilibrate: int
    blocks: list[int]

    @classmethod
    def of(cls, scene: Scene) -> "RunPlan":
        # collisions per particle c → c N / 2 pair collisions (each counts for two particles)
        eq = int(round(scene.equilibrate * scene.n_particles / 2))
        prod = int(round(scene.produce * scene.n_particles / 2))
        nb = scene.n_blocks
        if prod < nb:
            raise SceneError(f"produce={scene.produce} is invalid: allowed a production run of at "
                             f"least n_blocks={nb} collisions in all (produce >= "
                             f"{2 * nb / scene.n_particles:.3g} per particle)")
        return cls(eq, [eq + int(round((b + 1) * prod / nb)) for b in range(nb)])

    @property
    def total(self) -> int:
        return self.blocks[-1]


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    """A scene dict reduced to the fields of :class:`Scene` (drive fields dropped)."""
    return {k: v for k, v in d.items() if k in Scene.field_names()}


def _from_cell_engine(arrays: dict, fresh: dict, path) -> None:
    """Complete, in place, the arrays of a checkpoint of the cell engine (before the neighbour
    lists): its particles, clock, counters and accumulators are kept; shells, lists and events
    come from ``fresh`` (a new state of the scene) and are rebuilt after loading.  The run then
    continues from the same physical state, though not bit-identically to the cell engine."""
    try:
        old_cnt = np.asarray(arrays["cnt"])
        old_ip = np.asarray(arrays["ip"])
        cnt = fresh["cnt"].copy()
        cnt[:old_cnt.shape[0]] = old_cnt
        ip = fresh["ip"].copy()
        ip[L.MEASURING] = old_ip[L.MEASURING]
    except (KeyError, ValueError, IndexError) as exc:
        raise CheckpointError(f"checkpoint {path}: cell-engine state unreadable ({exc})") from None
    arrays["cnt"] = cnt
    arrays["ip"] = ip
    arrays["fp"] = fresh["fp"].copy()
    for k in ("ctr", "head", "nxt", "nbr", "nn", "ev_kind", "ev_j", "ev_jc", "heap", "hkey",
              "hpos") + QUEUE:
        arrays[k] = fresh[k].copy()


def _checkpoint_shell(state: dict, box: np.ndarray, path) -> float:
    """The shell radius whose fresh state has the cells of a checkpoint's state (its cells per
    side ``ip[NCX:NCZ]`` and shell ``fp[SKIN]``): the state's own shell, or, when a full list
    shrank it since the start, the largest shell of the same cells (the checkpoint's arrays
    are then checked against that state's shapes).  Checkpoints of earlier versions thus
    resume with the shell and cells they were written with."""
    try:
        skin = float(state["fp"][L.SKIN])
        nc = int(state["ip"][L.NCX])
        length = float(box[0])
    except (IndexError, TypeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path}: fp/ip/box unreadable ({exc})") from None
    top = max_shell(length)
    n = state["hot"].shape[0]
    if not (math.isfinite(skin) and 0.0 < skin <= top):
        raise CheckpointError(f"checkpoint {path}: shell radius {skin!r} is invalid for its "
                              f"box: allowed 0 < radius <= {top:.6g}")
    if list_geometry(length, n, shell=skin)[1] == nc:
        return skin
    # the shell shrank after the start: a larger shell of the checkpoint's cells
    for cand in (top, (length / max(nc, 1) - 1.0 - 2e-6) / 2.0):
        if 0.0 < cand <= top and list_geometry(length, n, shell=cand)[1] == nc:
            return cand
    raise CheckpointError(f"checkpoint {path}: {nc} cells per side do not fit its box "
                          f"(edge {length!r}) and shell radius {skin!r}")


class Simulation:
    """Event-driven MD of inelastic hard spheres under Lees–Edwards shear.

    Parameters
    ----------
    scene : Scene
        The state point and run lengths.
    positions, velocities, omega : ndarray, optional
        A start other than the FCC lattice (e.g. an H5MD frame): positions in the box, lab-frame
        velocities, angular velocities.
    le_offset : float
        Lees–Edwards offset of that start (x-shift of the image above).

    Notes
    -----
    Outputs, drives and stops are operations (:mod:`hybridshear.edmd.operations`) attached to
    :attr:`operations` (or given to :meth:`run`) and fired on triggers in collisions or strain;
    the keywords of :meth:`run` build the usual ones.  A plain run of sheared spheres whose
    collisions conserve energy is refused (no steady state, :func:`steady_state_problem`); at
    γ̇ = 0 with dissipative collisions :meth:`run` is the homogeneous cooling state
    (:mod:`hybridshear.edmd.cooling`); with ``drive="antidrag"`` the driven run
    (:mod:`hybridshear.edmd.drive`).

    Examples
    --------
    >>> sim = Simulation(Scene(phi=0.5, e_n=0.9, n_particles=500, equilibrate=2000, produce=2000))
    >>> from hybridshear.edmd.operations import Periodic, Writer
    >>> class Energy(Writer):
    ...     def act(self, sim):
    ...         print(sim.collisions, sim.kinetic_energy())
    >>> _ = sim.operations.add(Energy(Periodic(strain=10.0)))
    >>> doc = sim.run()                     # doctest: +SKIP
    >>> sim.observables["T"]                # doctest: +SKIP
    """

    method = "edmd"

    def __init__(self, scene: Scene, *, positions: np.ndarray | None = None,
                 velocities: np.ndarray | None = None, omega: np.ndarray | None = None,
                 le_offset: float = 0.0, shell_radius: float | None = None) -> None:
        self.scene = scene
        self.plan = RunPlan.of(scene)
        n = scene.n_particles
        length = box_length(scene)
        ncell = cells_per_side(scene)
        if ncell < 3:
            from hybridshear.scene import fcc_sizes_near
            lo = fcc_sizes_near(int(math.ceil(27 * scene.number_density)))[1]
            raise SceneError(f"n_particles={n} is too small for phi={scene.phi}: the box edge "
                             f"{length:.3f} must be >= 3 diameters (allowed N >= {lo} here)")
        check_memory(scene)
        self.box = np.array([length, length, length])
        s = {}
        s["fp"] = np.zeros(L.N_FP)
        s["ip"] = np.zeros(L.N_IP, dtype=np.int64)
        s["clk"] = np.zeros(L.N_CLK)
        fp, ip = s["fp"], s["ip"]
        s["clk"][L.DELTA0] = float(le_offset) % length
        fp[L.LX:L.LZ + 1] = self.box
        fp[L.GAMMA] = scene.shear_rate
        fp[L.EN] = scene.e_n
        fp[L.ET] = scene.e_t
        fp[L.INERTIA] = scene.inertia
        skin, ngrid = list_geometry(length, n, scene.shear_rate > 0, shell_radius)
        fp[L.WX:L.WZ + 1] = self.box / ngrid
        fp[L.SKIN] = skin
        #: the shell radius the run started with and where it came from (it may shrink when a
        #: list is full; checkpoints keep the current one in ``fp``)
        self.shell = {"start": skin, "source": "given" if shell_radius is not None
                      else ("phi table" if scene.shear_rate > 0 else "fixed")}
        # tc_time is in 1/γ̇ and v0 in γ̇d (Scene): the kernels work in absolute time
        unit = scene.shear_rate if scene.shear_rate > 0 else 1.0
        fp[L.TC] = scene.tc_time / unit
        fp[L.V0] = scene.v0 * unit
        fp[L.HORIZON] = LIST_STRAIN / unit if scene.shear_rate > 0 else np.inf
        fp[L.REBASE] = REBASE_TIME / unit
        ip[L.NCX:L.NCZ + 1] = ngrid
        ip[L.GUARD] = GUARD_CODES[scene.collapse_guard]
        ip[L.NBINS] = PROFILE_BINS
        ip[L.ROUGH] = 1 if scene.rough else 0
        rng = np.random.default_rng(scene.seed)
        if positions is None:
            pos = fcc_positions(n, length)
            vel, omg = initial_velocities(scene, pos, rng)
        else:
            pos = np.array(positions, dtype=np.float64) % self.box
            vel = np.array(velocities, dtype=np.float64)
            omg = np.zeros((n, 3)) if omega is None else np.array(omega, dtype=np.float64)
            if pos.shape != (n, 3) or vel.shape != (n, 3) or omg.shape != (n, 3):
                raise SceneError(f"initial state has {pos.shape[0]} particles, scene "
                                 f"n_particles={n}")
        s["hot"] = L.hot_array(n)
        L.hot_views(s)
        s["pos"][:] = pos
        s["vel"][:] = vel
        pos, vel = s["pos"], s["vel"]
        s["omg"] = omg
        # tacc, nonaff, tlast, rapid, count, nn, ev_kind, ev_j, ev_jc: views of the warm rows,
        # ctr and nxt of the centre rows (zeroed; indices and counters in 32 bits, N < 2³¹)
        L.row_views(s, n)
        s["tlast"][:] = -1e300
        s["img"] = np.zeros((n, 3), dtype=np.int32)
        s["label"] = np.arange(n, dtype=np.int32)
        s["head"] = np.full(ngrid ** 3, -1, dtype=np.int32)
        s["nxt"][:] = -1
        s["nbr"] = np.zeros((n, LIST_ROOM), dtype=np.int32)
        s["ev_kind"][:] = L.EV_NONE
        s["ev_j"][:] = -1
        _queue_arrays(s, n)
        s["acc"] = np.zeros(L.N_ACC)
        s["prof"] = np.zeros((PROFILE_BINS, L.N_PROF))
        s["cnt"] = np.zeros(L.N_CNT, dtype=np.int64)
        s["diag"] = np.array([0.0, np.inf])
        self.s = s
        kp, kc, _, kt, kq = L.pack(s)
        built = K.build_lists(0.0, kp, kc, kt, kq)
        dmin, i, j = K.min_distance(0.0, kp, kc, kq)
        if dmin < 1.0 - 1e-12:
            raise OverlapError(f"initial state: particles {i} and {j} overlap (distance "
                               f"{dmin:.6g} < 1 diameter); allowed only non-overlapping states")
        if not built:
            raise SceneError(f"phi={scene.phi} is invalid for this start: more than "
                             f"{LIST_ROOM} neighbours within a shell of {K.SKIN_MIN} diameters")
        s["cnt"][L.C_GLOBAL] = 0  # shrinking the shells to fit the start is not a rebuild
        self._predict_all()
        self.blocks: list[np.ndarray] = []
        self.prof_blocks: list[np.ndarray] = []
        self.block_start = 0.0
        self.frames_written = 0
        self.wall = 0.0
        self.cpu = 0.0
        self.status = "ok"
        self.reason: str | None = None
        self.started = time.time()
        self._init_loop()

    def _init_loop(self) -> None:
        """Run-loop state (not part of the physical state; also set on a restored run)."""
        #: operations attached by the user; :meth:`run` and :meth:`execute` add their own
        self.operations = ops.Operations()
        #: outputs of the run (H5MD path and frame interval, JSON path, checkpoint interval),
        #: remembered by checkpoints so that a resumed run continues them
        self.outputs: dict[str, Any] = getattr(self, "outputs", {})
        #: the outputs a restored checkpoint remembered (None: fresh run, or a checkpoint of an
        #: earlier version that did not remember them)
        self.saved_outputs: dict[str, Any] | None = getattr(self, "saved_outputs", None)
        self.healthy = True
        self.stop_reason: str | None = None
        self._stop: Any = None
        self._event_step = EVENT_STEP[0]
        self._cost_mark: tuple[float, float] | None = None
        self._mark = (self.collisions, self.time)  # last point known free of collapse
        #: the low-k mode samples of the production run (:class:`~hybridshear.edmd.operations.
        #: ModeSamples`), kept by checkpoints
        self.mode_series: dict[str, Any] = getattr(self, "mode_series", {})

    @property
    def driven(self) -> bool:
        """True when the scene has the anti-drag drive (:class:`~hybridshear.edmd.scene.EDMDScene`)."""
        return getattr(self.scene, "drive", "none") != "none"

    @property
    def cooling(self) -> bool:
        """True for the homogeneous cooling state (γ̇ = 0, dissipative collisions)."""
        return cools_homogeneously(self.scene) and not self.driven

    # -------------------------------------------------------------------- low level --
    @property
    def kstate(self) -> tuple:
        """The kernel containers (Particles, Cells, Events, Tally, Params) over the state arrays."""
        return L.pack(self.s)

    def event_times(self) -> np.ndarray:
        """The time of every particle's scheduled event (relative, by current index)."""
        if self.s["bh"].shape[0] > 0:
            return self.s["qt"].copy()
        key = np.empty(self.s["hot"].shape[0])
        key[self.s["heap"]] = self.s["hkey"]
        return key

    def _predict_all(self) -> None:
        p, c, e, _, q = self.kstate
        K.predict_all(self.s["clk"][L.T_NOW], p, c, e, q)

    def _events(self, max_coll: int, t_stop_abs: float = np.inf,
                max_events: int = 2**62) -> int:
        return K.run_events(max_coll, t_stop_abs, max_events, *self.kstate)

    def _call(self, target: int, t_stop: float = np.inf) -> str:
        """One kernel call of at most about ``CALL_SECONDS``: to ``target`` collisions, the time
        ``t_stop`` or the event bound, whichever comes first; then the status and collapse
        checks.  Returns why it stopped: ``"collisions"``, ``"time"`` or ``"events"``."""
        cnt = self.s["cnt"]
        e0 = int(cnt[L.C_EVENTS])
        bound = e0 + self._event_step
        w0 = time.perf_counter()
        code = self._events(target, t_stop, bound)
        dt = time.perf_counter() - w0
        done = int(cnt[L.C_EVENTS]) - e0
        if done >= 1000 and dt > 1e-3:  # aim the next call at CALL_SECONDS
            lo, hi = EVENT_STEP[1], EVENT_STEP[2]
            self._event_step = int(min(hi, max(lo, done / dt * CALL_SECONDS)))
        self._check_status(code)
        self.healthy = self._check_stall(*self._mark)
        if self.healthy:
            self._mark = (self.collisions, self.time)
        if self.collisions >= target:
            return "collisions"
        if int(cnt[L.C_EVENTS]) >= bound:
            return "events"
        return "time"

    @property
    def time(self) -> float:
        """Absolute simulated time (in 1/γ̇)."""
        clk = self.s["clk"]
        return float(clk[L.T_OFFSET] + clk[L.T_NOW])

    @property
    def collisions(self) -> int:
        """Collisions processed so far."""
        return int(self.s["cnt"][L.C_COLL])

    @property
    def events(self) -> int:
        """Events (collisions, cell crossings, re-predictions) processed so far."""
        return int(self.s["cnt"][L.C_EVENTS])

    @property
    def lees_edwards_offset(self) -> float:
        """x-shift of the image box above, folded into [0, L_x)."""
        s = self.s
        d = s["clk"][L.DELTA0] + s["fp"][L.GAMMA] * s["fp"][L.LY] * s["clk"][L.T_NOW]
        return float(d % s["fp"][L.LX])

    @property
    def volume(self) -> float:
        return float(np.prod(self.box))

    def snapshot(self) -> dict[str, np.ndarray | float]:
        """Positions (wrapped), lab velocities, angular velocities, images, non-affine
        displacement and the Lees–Edwards offset at the current time (state untouched)."""
        s = self.s
        n = self.scene.n_particles
        out = {k: np.zeros((n, 3)) for k in ("position", "velocity", "nonaffine")}
        out["image"] = np.zeros((n, 3), dtype=np.int64)
        kp, _, _, _, kq = self.kstate
        out["omega"] = np.zeros((n, 3))
        K.snapshot(s["clk"][L.T_NOW], kp, kq, out["position"], out["velocity"], out["nonaffine"],
                   out["image"], out["omega"])
        out["le_offset"] = self.lees_edwards_offset
        out["time"] = self.time
        return out

    def kinetic_energy(self) -> float:
        """Total kinetic energy in the peculiar frame (translational + rotational)."""
        snap = self.snapshot()
        c = snap["velocity"].copy()
        c[:, 0] -= self.scene.shear_rate * snap["position"][:, 1]
        e = 0.5 * np.sum(c * c)
        if self.scene.rough:
            e += 0.5 * self.scene.inertia * np.sum(snap["omega"] ** 2)
        return float(e)

    def min_distance(self) -> float:
        """Smallest centre-to-centre distance now (1 = contact)."""
        s = self.s
        kp, kc, _, _, kq = self.kstate
        d, _, _ = K.min_distance(s["clk"][L.T_NOW], kp, kc, kq)
        return float(d)

    def advance(self, collisions: int) -> None:
        """Process events until ``collisions`` (absolute, pair collisions) are done or the run
        fails; no operations fire (the low level of :meth:`execute`, for protocols and tests).
        Signals are checked between kernel calls."""
        self._mark = (self.collisions, self.time)
        with ops.deferred_signals():
            while self.status == "ok" and self.collisions < collisions:
                self._call(min(int(collisions), self.collisions + CHUNK))
                ops.check_interrupt()

    def advance_collisions(self, n: int) -> None:
        """Process ``n`` more collisions (no measurement bookkeeping; for tests/benchmarks)."""
        self.advance(self.collisions + int(n))

    def rescale_velocities(self, factor: float = 1.0, gain: float = 0.0,
                           omega: bool = False) -> float:
        """Bring all particles to now and scale every peculiar velocity by ``factor`` (or, with
        ``gain > 0``, by the factor that adds ``gain`` to the peculiar kinetic energy: the
        anti-drag drive), after removing their mean; ``omega`` scales the angular velocities by
        the same factor.  Every event is re-predicted.  Returns the translational energy added.
        """
        s = self.s
        kp, _, _, kt, kq = self.kstate
        added = K.rescale_peculiar(s["clk"][L.T_NOW], gain, factor, kp, kt, kq)
        if omega:
            s["omg"] *= factor
        self._predict_all()
        return float(added)

    @property
    def dissipated(self) -> float:
        """Energy lost to inelastic collisions since measurement (re)started (accumulator)."""
        return float(self.s["acc"][L.A_DE])

    def fail(self, reason: str) -> None:
        """Mark the run failed with ``reason`` (the first failure is kept)."""
        if self.status == "ok":
            self.status = "failed"
            self.reason = reason

    def request_stop(self, by: Any = None) -> None:
        """End :meth:`execute` after the operations due now (``by``: the operation asking)."""
        self._stop = by if by is not None else True
        self.stop_reason = getattr(by, "reason", None) or type(by).__name__.lower()

    def update_cost(self) -> None:
        """Add the wall and CPU time since the last call to :attr:`wall` and :attr:`cpu`."""
        w, c = time.perf_counter(), cpu_seconds()
        if self._cost_mark is not None:
            self.wall += w - self._cost_mark[0]
            self.cpu += c - self._cost_mark[1]
        self._cost_mark = (w, c)

    def _check_status(self, code: int) -> None:
        if code == L.ST_OK or self.status != "ok":
            return
        s = self.s
        bad = int(s["label"][s["cnt"][L.C_BAD]])  # its number in the input order
        if code == L.ST_COLLAPSE:
            self.reason = (f"inelastic collapse: particle {bad} had more than {K.RAPID_MAX} "
                           f"consecutive collisions less than {K.RAPID_DT:g} apart at t = "
                           f"{self.time:.6g} (collapse_guard={self.scene.collapse_guard}); "
                           f"use collapse_guard=tc or velocity")
        elif code == L.ST_BADCONTACT:
            self.reason = (f"internal error: particle {bad} collided with a partner not at "
                           f"contact at t = {self.time:.6g} (please report)")
        else:
            self.reason = f"non-finite state at particle {bad}, t = {self.time:.6g}"
        self.status = "failed"

    def _check_stall(self, c_mark: int, t_mark: float) -> bool:
        """Inelastic collapse caught by the clock: many collisions while time stands still.

        A healthy run spends ~2/(N ν) ≳ 1e-3 t_u/N per collision (t_u = 1/γ̇, or 1 at γ̇ = 0);
        ≥ ``STALL_MIN_COLLISIONS`` collisions since the last healthy point (``c_mark``,
        ``t_mark``) averaging below ``STALL_DT`` t_u/N each are a collapse (the kernel's
        per-particle counter may not have reached its limit yet): the run fails with a
        diagnosis.  Returns True when the stretch since the mark is healthy; checkpoints are
        written only then, so the last checkpoint is the last good state.
        """
        dc = self.collisions - c_mark
        dt = self.time - t_mark
        unit = 1.0 / self.scene.shear_rate if self.scene.shear_rate > 0 else 1.0
        if dt >= STALL_DT * dc * unit / self.scene.n_particles:
            return True
        if self.status != "ok" or dc < STALL_MIN_COLLISIONS:
            return False
        rapid = np.empty_like(self.s["rapid"])
        rapid[self.s["label"]] = self.s["rapid"]  # in the input order
        top = np.argsort(rapid, kind="stable")[::-1][:4]
        who = ", ".join(f"{int(i)} ({int(rapid[i])})" for i in top)
        d = self.diagnostics
        self.status = "failed"
        self.reason = (f"inelastic collapse: {dc} collisions in {dt:.3g} time units at t = "
                       f"{self.time:.6g} (collapse_guard={self.scene.collapse_guard}); particles "
                       f"with the most consecutive collisions < {K.RAPID_DT:g} apart: {who}; "
                       f"overlaps {d['overlaps']}, deepest {d['max_overlap']:.3g}; "
                       f"use collapse_guard=tc or velocity")
        return False

    # ----------------------------------------------------------------- measurement --
    def start_measuring(self) -> None:
        """Start the production accumulators now (block start = now)."""
        s = self.s
        s["tacc"][:] = s["clk"][L.T_NOW]
        s["acc"][:] = 0.0
        s["prof"][:] = 0.0
        s["ip"][L.MEASURING] = 1
        self.block_start = self.time

    def take_stretch(self) -> tuple[np.ndarray, np.ndarray]:
        """Close the accumulators at now and return copies of them (block accumulator with its
        duration in ``A_TIME``, y-profiles); they restart empty from now."""
        s = self.s
        kp, _, _, kt, kq = self.kstate
        K.close_block(s["clk"][L.T_NOW], kp, kt, kq)
        now = self.time
        s["acc"][L.A_TIME] = now - self.block_start
        acc, prof = s["acc"].copy(), s["prof"].copy()
        s["acc"][:] = 0.0
        s["prof"][:] = 0.0
        self.block_start = now
        return acc, prof

    def close_block(self) -> None:
        """Close a production block (appended to :attr:`blocks` and :attr:`prof_blocks`)."""
        acc, prof = self.take_stretch()
        self.blocks.append(acc)
        self.prof_blocks.append(prof)

    # the names of the earlier versions
    _start_measuring = start_measuring
    _close_block = close_block

    @property
    def measuring(self) -> bool:
        return bool(self.s["ip"][L.MEASURING])

    # ------------------------------------------------------------------------- run --
    def execute(self, operations: Iterable[ops.Operation] = ()) -> None:
        """The run loop: advance from one firing of the operations (those attached in
        :attr:`operations` plus ``operations``) to the next until one asks to stop or the run
        fails.  Kernel calls are bounded (about ``CALL_SECONDS`` each); signals handled by
        :func:`~hybridshear.edmd.operations.interrupt_signals` act between them."""
        todo = ops.ordered(list(self.operations) + list(operations))
        self._stop = None
        self.stop_reason = None
        self._mark = (self.collisions, self.time)
        self._cost_mark = (time.perf_counter(), cpu_seconds())
        completed = False
        attached: list[ops.Operation] = []
        with ops.deferred_signals():
            try:
                for op in todo:
                    op.attach(self)
                    attached.append(op)
                self._fire(todo, self.time)  # due now: e.g. the frame at t = 0
                while self.status == "ok" and self._stop is None:
                    target = self.collisions + CHUNK
                    t_stop = np.inf
                    for op in todo:
                        c = op.trigger.next_collision(self)
                        if c is not None and c > self.collisions:
                            target = min(target, c)
                        t = op.trigger.next_time(self)
                        if t is not None:
                            t_stop = min(t_stop, t)
                    why = self._call(target, t_stop)
                    ops.check_interrupt()
                    if self.status != "ok":
                        break
                    self._fire(todo, t_stop if why == "time" else None)
                completed = True
            finally:
                self.update_cost()
                self._cost_mark = None
                for op in attached:
                    op.finish(self, completed)

    def _fire(self, todo: list[ops.Operation], t_stop: float | None) -> None:
        for op in todo:
            if op.trigger.due(self, t_stop):
                op.act(self)
                op.trigger.fired(self)

    def run(self, *, checkpoint: str | Path | None = None, checkpoint_every: float | None = None,
            h5md: str | Path | None = None, frame_every: float | None = None,
            progress: bool | None = None, stop_after: int | None = None,
            operations: Iterable[ops.Operation] = (),
            allow_unsteady: bool = False) -> dict[str, Any]:
        """Equilibrate and produce as the scene says, then return the result document.

        The keywords build operations (:mod:`hybridshear.edmd.operations`); more can be
        attached to :attr:`operations` or given as ``operations``.

        Parameters
        ----------
        checkpoint : path, optional
            Where to write checkpoints (atomically) every ``checkpoint_every`` collisions per
            particle (default produce/10, at least 1), and at the end.
        h5md : path, optional
            Write H5MD frames every ``frame_every`` strain units (time units if γ̇ = 0).
        progress : bool, optional
            Show a progress bar on stderr (default: when stderr is a terminal, after 2 s).
        stop_after : int, optional
            Stop (as an interruption would) once this many collisions are done, after writing
            the checkpoint; :meth:`from_checkpoint` continues the run.
        operations : iterable of Operation
            Further updaters, writers or stop conditions for this run.
        allow_unsteady : bool
            Run a scene that has no steady state (:func:`steady_state_problem`) anyway, e.g. to
            show what the checks say about it; otherwise it is refused.
        """
        if self.driven or self.cooling:
            what = (f"drive={self.scene.drive}" if self.driven else
                    f"shear_rate=0 with e_n={self.scene.e_n} (homogeneous cooling)")
            if checkpoint is not None or h5md is not None or stop_after is not None:
                raise SceneError(f"{what} is invalid with checkpoints, H5MD frames or "
                                 "stop_after: allowed only a plain run of this scene")
            if self.driven:   # a transient (its length is set by λ/l0): no mode samples
                from hybridshear.edmd.drive import DrivenRun
                self.drive_run = DrivenRun(self)
                return self.drive_run.run(progress, operations)
            operations = [ops.ModeSamples(), *operations]
            from hybridshear.edmd.cooling import RESCALE_INTERVAL, CoolingRun
            need = 2 * self.scene.n_blocks * RESCALE_INTERVAL  # two stretches per block
            if self.scene.produce < need:
                raise SceneError(f"produce={self.scene.produce:g} is invalid for {what} with "
                                 f"n_blocks={self.scene.n_blocks}: allowed produce >= {need:g}")
            self.cooling_run = CoolingRun(self)
            return self._with_modes(self.cooling_run.run(progress, operations))
        problem = steady_state_problem(self.scene)
        if problem and not allow_unsteady:
            raise SceneError(problem)
        built: list[ops.Operation] = [ops.Production(), ops.Progress(progress),
                                      ops.ModeSamples()]
        if h5md is not None:
            saved = self.outputs.get("h5md")
            if self.frames_written > 0 and saved is not None and \
                    Path(saved).resolve() != Path(h5md).resolve():
                raise SceneError(f"h5md={h5md} is invalid for this resumed run: its trajectory "
                                 f"is {saved} ({self.frames_written} frames); allowed that file")
            built.append(ops.H5MDFrames(h5md, frame_every))
        elif frame_every is not None and frame_every <= 0:
            raise SceneError("frame_every is invalid: allowed a positive strain interval")
        if checkpoint is not None:
            cpp = checkpoint_every if checkpoint_every else max(self.scene.produce / 10, 1.0)
            built.append(ops.Checkpoint(checkpoint, cpp))
        if stop_after is not None:
            built.append(ops.StopAfter(stop_after))
        self.execute([*built, *operations])
        return self.result()

    def _with_modes(self, doc: dict[str, Any]) -> dict[str, Any]:
        """A protocol's document with the mode samples in its diagnostics, judged again."""
        if self.mode_series.get("T"):
            doc.setdefault("diagnostics", {})["modes"] = self.mode_series
            finish(doc)
        return doc

    # ---------------------------------------------------------------------- results --
    @property
    def _obs_kw(self) -> dict[str, Any]:
        sc = self.scene
        return dict(n=sc.n_particles, volume=self.volume, phi=sc.phi, gamma=sc.shear_rate,
                    inertia=sc.inertia, rough=sc.rough)

    @property
    def observables(self) -> dict[str, Any]:
        """Whole-production observables (see :func:`~hybridshear.edmd.observables.block_values`)."""
        return self._combined()[0]

    @property
    def errors(self) -> dict[str, Any]:
        """Standard errors from the block scatter, same keys as :attr:`observables`."""
        return self._combined()[1]

    def _combined(self):
        if len(self.blocks) < 2:
            raise RuntimeError("fewer than two production blocks finished: no observables yet")
        return combine_blocks(self.blocks, **self._obs_kw)

    @property
    def profiles(self) -> dict[str, Any]:
        """y-profiles over the production run (20 bins): n, u_x, T, ω_z and shear_rate_fit, with
        standard errors (``*_err``) from the scatter of the block profiles."""
        area = self.box[0] * self.box[2]
        args = (self.box[1], area, self.scene.shear_rate)
        taus = [float(b[L.A_TIME]) for b in self.blocks]
        out = profiles(np.sum(self.prof_blocks, axis=0), sum(taus), *args)
        per = [profiles(pb, t, *args) for pb, t in zip(self.prof_blocks, taus)]
        nb = len(per)
        for k in ("n", "u_x", "T", "omega_z", "shear_rate_fit"):
            arr = np.array([p[k] for p in per], dtype=float)
            out[k + "_err"] = standard_error(arr, axis=0)
        return out

    @property
    def diagnostics(self) -> dict[str, Any]:
        c, d = self.s["cnt"], self.s["diag"]
        return {
            "overlaps": int(c[L.C_OVERLAPS]),
            "max_overlap": float(d[L.D_MAXOVERLAP]),
            "min_contact_distance": float(d[L.D_MINDIST]) if np.isfinite(d[L.D_MINDIST]) else None,
            "collapse_guard": self.scene.collapse_guard,
            "collapse_guard_collisions": int(c[L.C_GUARD]),
            "invalid_events": int(c[L.C_INVALID]),
            "list_rebuilds": int(c[L.C_CELL]),
            "horizon_events": int(c[L.C_HORIZON]),
            "global_list_rebuilds": int(c[L.C_GLOBAL]),
            "longest_list": int(c[L.C_NNMAX]),
            "shell_radius": float(self.s["fp"][L.SKIN]),
            "shell_radius_start": self.shell["start"],
            "shell_radius_source": self.shell["source"],
            "rebases": int(c[L.C_REBASE]),
            "list_cells_per_side": int(self.s["ip"][L.NCX]),
            "box": self.box.tolist(),
            "time": self.time,
            "strain": self.time * self.scene.shear_rate,
            "lees_edwards_offset": self.lees_edwards_offset,
            "frames_written": self.frames_written,
        }

    def result(self) -> dict[str, Any]:
        """The result document of the run so far."""
        obs: dict[str, Any] = {}
        err: dict[str, Any] = {}
        if len(self.blocks) >= 2:
            v, e = self._combined()
            for src, dst in ((v, obs), (e, err)):
                for k, x in src.items():
                    if k.startswith("stress_"):
                        continue
                    dst[k] = x
                dst["stress"] = {"total": src["stress_total"], "kinetic": src["stress_kinetic"],
                                 "collisional": src["stress_collisional"]}
            pr = self.profiles
            obs["shear_rate_fit"] = pr["shear_rate_fit"]
            err["shear_rate_fit"] = pr["shear_rate_fit_err"]
            obs["profiles"] = {k: pr[k] for k in ("y", "n", "u_x", "T", "omega_z")}
            err["profiles"] = {k: pr[k + "_err"] for k in ("n", "u_x", "T", "omega_z")}
        status, reason = self.status, self.reason
        if status == "ok" and len(self.blocks) < self.scene.n_blocks:
            status, reason = "failed", "run stopped before the production run finished"
        bad = sorted(k for k, x in obs.items() if isinstance(x, float) and not math.isfinite(x))
        if status == "ok" and bad:  # never report a non-finite observable as a good result
            status, reason = "failed", f"non-finite observables: {', '.join(bad)}"
        coll = self.collisions
        cost = {"wall_s": self.wall, "cpu_s": self.cpu, "events": int(self.s["cnt"][L.C_EVENTS]),
                "collisions": coll, "collisions_per_s": coll / self.wall if self.wall > 0 else None,
                "collisions_per_particle": 2.0 * coll / self.scene.n_particles}
        diag = self.diagnostics
        if len(self.blocks) >= 2:  # per-block series for the steady-state checks
            per = [block_values(b, **self._obs_kw) for b in self.blocks]
            diag["blocks"] = {k: [float(p[k]) for p in per] for k in ("T", "shear_stress")}
        if self.mode_series.get("T"):   # the low-k mode samples, for the homogeneity check
            diag["modes"] = self.mode_series
        return finish(make_result("edmd", self.scene.to_dict(), obs, err, diag, cost,
                                  status=status, reason=reason, started=self.started))

    @classmethod
    def from_h5md(cls, scene: Scene, path: str | Path, frame: int = -1) -> "Simulation":
        """Start from a frame of an H5MD trajectory (positions, velocities, angular velocities and
        the Lees–Edwards offset); the scene must describe the same box and N."""
        import h5py
        from hybridshear.io.h5md import particles_group
        path = Path(path)
        try:
            with h5py.File(path, "r") as f:
                part = particles_group(f)
                nfr = part["position/value"].shape[0]
                if not -nfr <= frame < nfr:
                    raise SceneError(f"frame={frame} is invalid: allowed -{nfr} <= frame < {nfr} "
                                     f"for {path}")
                pos = part["position/value"][frame]
                vel = part["velocity/value"][frame]
                omg = (part["angular_velocity/value"][frame] if "angular_velocity" in part
                       else None)
                box = np.asarray(part["box/edges/value"][frame]).reshape(-1)[:3]
                off = float(f["observables/lees_edwards_offset/value"][frame]) \
                    if "observables/lees_edwards_offset" in f else 0.0
        except SceneError:
            raise
        except (OSError, KeyError, ValueError, IndexError, RuntimeError) as exc:
            raise SceneError(f"H5MD file {path}: cannot start from it ({exc})") from None
        want = box_length(scene)
        if not np.allclose(box, want, rtol=1e-9):
            raise SceneError(f"H5MD file {path}: box {tuple(np.round(box, 6).tolist())} does not match the "
                             f"scene (phi={scene.phi}, n_particles={scene.n_particles} give edge "
                             f"{want:.6f})")
        if pos.shape != (scene.n_particles, 3):
            raise SceneError(f"H5MD file {path}: has {pos.shape[0]} particles, scene "
                             f"n_particles={scene.n_particles}")
        self = cls(scene, positions=pos, velocities=vel, omega=omg, le_offset=off)
        return self

    # ------------------------------------------------------------------ checkpoints --
    def save(self, path: str | Path) -> None:
        """Write a checkpoint of the exact state (atomic; the previous one survives a failure)."""
        arrays = {k: self.s[k] for k in STATE}
        arrays["blocks"] = np.array(self.blocks).reshape(-1, L.N_ACC)
        arrays["prof_blocks"] = np.array(self.prof_blocks).reshape(-1, PROFILE_BINS, L.N_PROF)
        header = {"scene": self.scene.to_dict(), "block_start": self.block_start,
                  "frames_written": self.frames_written, "wall": self.wall, "cpu": self.cpu,
                  "started": self.started, "box": self.box.tolist(),
                  "mode_series": self.mode_series, "shell": self.shell,
                  "plan": {"equilibrate": self.plan.equilibrate, "blocks": self.plan.blocks},
                  "outputs": {k: (str(v) if isinstance(v, Path) else v)
                              for k, v in self.outputs.items()}}
        save_checkpoint(path, "edmd", header, arrays)

    @classmethod
    def from_checkpoint(cls, path: str | Path, scene: Scene | None = None) -> "Simulation":
        """Restore a run from a checkpoint; it continues bit-identically.

        ``scene`` may change only the run lengths (e.g. to produce longer) and the collapse guard
        (``collapse_guard``, ``tc_time``, ``v0``: to continue past an inelastic collapse from the
        last good checkpoint, which then no longer matches an uninterrupted run); anything else
        is an error naming the parameter.

        A checkpoint of the other event queue than this version keeps for its size (the 4-ary
        heap or the bucket queue, :data:`BUCKET_MIN_N`), or of a bucket queue of another
        number of buckets (:data:`~hybridshear.edmd.buckets.PER_BUCKET`), has its saved event
        times filed into a fresh queue of this version (deterministically, the particles in
        their original order); the continuation then may differ from an uninterrupted run
        where events fall at exactly equal times (ties may pop in another order).  A
        checkpoint whose bucket queue is inconsistent (links, slots, counters or times out of
        range; :func:`~hybridshear.edmd.buckets.bq_fault`) is refused.
        """
        header, arrays = load_checkpoint(path, "edmd")
        try:
            saved = Scene.from_dict(header["scene"])
        except (SceneError, KeyError, TypeError) as exc:
            raise CheckpointError(f"checkpoint {path}: scene unreadable ({exc})") from None
        if scene is not None:
            for k in Scene.field_names():
                if k not in RESUME_MAY_CHANGE and \
                        getattr(scene, k) != getattr(saved, k):
                    raise CheckpointError(f"checkpoint {path}: {k}={getattr(saved, k)!r} differs "
                                          f"from the requested {getattr(scene, k)!r}")
            saved = scene
        self = cls.__new__(cls)
        self.scene = saved
        self.plan = RunPlan.of(saved)
        self.box = np.array(header.get("box", ()), dtype=float)
        arrays = dict(arrays)
        if "hot" not in arrays and all(k in arrays for k in ("pos", "vel", "tp")):
            # a checkpoint of the layout before the hot array: same state, other arrangement
            try:
                hot = np.zeros((len(arrays["tp"]), L.N_HOT))
                hot[:, L.HOT_POS:L.HOT_POS + 3] = arrays["pos"]
                hot[:, L.HOT_VEL:L.HOT_VEL + 3] = arrays["vel"]
                hot[:, L.HOT_TP] = arrays["tp"]
            except (ValueError, TypeError) as exc:
                raise CheckpointError(f"checkpoint {path}: pos/vel/tp unreadable ({exc})") from None
            arrays["hot"] = hot
        if "label" not in arrays and "tacc" in arrays:  # before the spatial order: as numbered
            arrays["label"] = np.arange(len(arrays["tacc"]), dtype=np.int32)
        cell_engine = "nbr" not in arrays and "cc" in arrays
        if cell_engine:
            _from_cell_engine(arrays, cls(saved).s, path)
        # a checkpoint of the binary heap (before the keys were kept in the heap): the same
        # events, the heap rebuilt below (events of equal times may then pop in another order);
        # checkpoints with both keep the event times twice (``ev_t``, not read)
        old_heap = "hkey" not in arrays and "ev_t" in arrays and "heap" in arrays
        if old_heap:
            try:
                ev_t = np.ascontiguousarray(arrays["ev_t"], dtype=float)
            except (TypeError, ValueError) as exc:
                raise CheckpointError(f"checkpoint {path}: ev_t unreadable ({exc})") from None
            arrays["hkey"] = np.full(np.shape(ev_t), np.inf)
        old_queue = not cell_engine and "qrec" not in arrays
        missing = [k for k in STATE if k not in arrays and not (old_queue and k in QUEUE)]
        if missing:
            raise CheckpointError(f"checkpoint {path}: lacks array {missing[0]!r}")
        if np.shape(arrays["hot"]) != (saved.n_particles, L.N_HOT):
            raise CheckpointError(f"checkpoint {path}: state does not match n_particles")
        shell = _checkpoint_shell({k: np.asarray(arrays[k]) for k in ("fp", "ip", "hot")},
                                 self.box, path)
        # the kernels do not check bounds: every array must have exactly the shape and type of a
        # fresh state of this scene (a foreign or older-layout file would corrupt memory)
        ref = cls(saved, shell_radius=shell)
        queue_t = None if cell_engine else \
            _queue_from_saved(arrays, ref.s, ev_t if old_heap else None, path)
        self.s = {k: np.ascontiguousarray(arrays[k]) for k in STATE}
        if self.s["hot"].dtype != float:
            raise CheckpointError(f"checkpoint {path}: array 'hot' is {self.s['hot'].dtype}, "
                                  "this version needs float64")
        if not np.array_equal(self.box, ref.box):
            raise CheckpointError(f"checkpoint {path}: box {self.box.tolist()} does not match the "
                                  f"scene (edge {float(ref.box[0])!r})")
        fresh = ref.s
        for k in STATE:
            a, b = self.s[k], fresh[k]
            if a.shape == b.shape and a.dtype != b.dtype and a.dtype.kind == b.dtype.kind == "i" \
                    and np.array_equal(a.astype(b.dtype), a):
                # integers of an earlier layout (64 bits): the same values in fewer bits
                a = self.s[k] = a.astype(b.dtype)
            if a.shape != b.shape or a.dtype != b.dtype:
                raise CheckpointError(f"checkpoint {path}: array {k!r} is {a.dtype}{a.shape}, "
                                      f"this version needs {b.dtype}{b.shape}")
        L.relayout(self.s)  # the hot and warm fields into their rows
        e = self.s
        if e["bh"].shape[0] > 0 and queue_t is None and not cell_engine:
            # the kernels follow the queue's links and slots unchecked
            fault = BQ.bq_fault(e["qt"], e["qnx"], e["qpv"], e["wh"], e["bh"], e["qs"], e["qf"])
            if fault:
                raise CheckpointError(f"checkpoint {path}: bucket queue inconsistent "
                                      f"({BQ.FAULTS[fault]})")
        try:
            self.blocks = [b.copy() for b in np.asarray(arrays["blocks"], dtype=float)
                           .reshape(-1, L.N_ACC)]
            self.prof_blocks = [b.copy() for b in np.asarray(arrays["prof_blocks"], dtype=float)
                                .reshape(-1, PROFILE_BINS, L.N_PROF)]
            self.block_start = float(header["block_start"])
            self.frames_written = int(header["frames_written"])
            self.wall = float(header["wall"])
            self.cpu = float(header["cpu"])
            self.started = float(header["started"])
            ms = header.get("mode_series")   # (absent from checkpoints of earlier versions)
            self.mode_series = dict(ms) if isinstance(ms, dict) else {}
            sh = header.get("shell")   # (absent before the shell followed the mean free path)
            self.shell = ({"start": float(sh["start"]), "source": str(sh["source"])}
                          if isinstance(sh, dict) else
                          {"start": None, "source": "checkpoint of an earlier version"})
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {path}: incomplete ({type(exc).__name__}: {exc})"
                                  ) from None
        heap, hkey = heap_arrays(self.s["heap"].shape[0])  # aligned as a fresh state's
        heap[:] = self.s["heap"]
        hkey[:] = self.s["hkey"]
        self.s["heap"], self.s["hkey"] = heap, hkey
        # a changed collapse guard takes effect from here on (parameters as a fresh state has them)
        self.s["fp"][L.TC] = fresh["fp"][L.TC]
        self.s["fp"][L.V0] = fresh["fp"][L.V0]
        self.s["ip"][L.GUARD] = fresh["ip"][L.GUARD]
        if cell_engine:  # the same particles, new shells and lists, every event predicted
            kp, kc, _, kt, kq = self.kstate
            if not K.build_lists(self.s["clk"][L.T_NOW], kp, kc, kt, kq):
                raise CheckpointError(f"checkpoint {path}: the neighbour lists cannot hold "
                                      "this state")
            self._predict_all()
        elif old_heap and queue_t is None:
            e = self.s
            if ev_t.shape != e["hkey"].shape:
                raise CheckpointError(f"checkpoint {path}: array 'ev_t' is float{ev_t.shape}, "
                                      f"this version needs float{e['hkey'].shape}")
            heap_build_order(e["heap"], e["hkey"], e["hpos"], ev_t, K.original_order(e["label"]))
        if queue_t is not None:  # a heap of an earlier version: its events filed into buckets
            kp, _, ke, _, _ = self.kstate
            K.build_queue(self.s["clk"][L.T_NOW], queue_t, kp, ke)
        self.status = "ok"
        self.reason = None
        outputs = header.get("outputs")
        #: None: a checkpoint of an earlier version, which did not remember its outputs
        self.saved_outputs = dict(outputs) if isinstance(outputs, dict) else None
        self.outputs = dict(outputs) if isinstance(outputs, dict) else {}
        self._init_loop()
        self._check_resume(path, header)
        return self

    def _check_resume(self, path: str | Path, header: dict[str, Any]) -> None:
        """Refuse run lengths this checkpoint cannot honour (one line naming the parameter):
        the run would otherwise never reach its next target, or report an unfinished run."""
        sc, plan = self.scene, self.plan
        old = header["scene"]
        old_plan = RunPlan.of(Scene.from_dict(_plain(old)))
        done = self.collisions
        per = 2.0 / sc.n_particles
        nb = len(self.blocks)
        if not (self.measuring or nb > 0):
            if plan.equilibrate < done:
                raise CheckpointError(
                    f"checkpoint {path}: equilibrate={sc.equilibrate:g} is invalid: "
                    f"{done * per:.6g} collisions per particle are done; allowed equilibrate "
                    f">= {done * per:.6g}")
            return
        if plan.equilibrate != old_plan.equilibrate:
            raise CheckpointError(
                f"checkpoint {path}: equilibrate={sc.equilibrate:g} is invalid: production "
                f"started after equilibrate={old['equilibrate']:g}; allowed that value")
        if sc.n_blocks != old["n_blocks"]:
            raise CheckpointError(
                f"checkpoint {path}: n_blocks={sc.n_blocks} is invalid: production started with "
                f"n_blocks={old['n_blocks']} ({nb} blocks closed); allowed that value")
        if nb >= len(plan.blocks):
            if plan.total != old_plan.total:
                raise CheckpointError(
                    f"checkpoint {path}: produce={sc.produce:g} is invalid: the production run "
                    f"of produce={old['produce']:g} is finished; allowed that value")
        elif plan.blocks[nb] < done:
            least = (done - plan.equilibrate) * sc.n_blocks / (nb + 1) * per
            raise CheckpointError(
                f"checkpoint {path}: produce={sc.produce:g} is invalid: block {nb + 1} of "
                f"{sc.n_blocks} would end at {plan.blocks[nb] * per:.6g} collisions per "
                f"particle, {done * per:.6g} are done; allowed produce >= {least:.6g}")
