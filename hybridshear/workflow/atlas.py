"""The speed–accuracy atlas: its design, its points in a sweep store, the references, the rows.

The library side of ``workflows/atlas.py`` (which runs the points and draws the charts and maps;
figures in :mod:`hybridshear.workflow.atlas_figures`).

* :class:`Design` — the scenes (φ, e_n, e_t), the reference protocol and every method's settings;
  :data:`FULL` (issue 14: 9 φ × 4 e_n smooth + 3 rough) and :data:`QUICK` (three scenes, minutes).
* :func:`box_limit` — the largest box (side in d) a reference may use: below the critical size of
  the stability map (``workflows/results/stability/critical.csv``, measured) and of the linear
  stability of uniform shear flow (:func:`hybridshear.theory.stability.critical_size`), times
  :data:`BOX_SAFETY`; :func:`reference_sizes` — the ≥ 3 FCC sizes of a reference below it.
* :func:`next_tasks` — the points still to run, in order, from what the store holds: the theory;
  one pilot run per scene at its smallest reference size (its per-block variance sets every size's
  production length, :func:`needed_produce`, :func:`reference_chain`); then scene by scene in
  :func:`scene_order` (cheapest remaining reference first, fitted and held-out scenes
  alternating) the cheap EDMD and DSMC settings, the reference productions and the cheap LAMMPS
  settings (and, on a held-out scene, the runs of the planner's recommendations, once its
  reference can judge them); the dear LAMMPS settings last.  The loop
  (:func:`run_all`) runs the first task, reads the store again and repeats, so that it resumes
  wherever it was stopped (EDMD points resume from their checkpoints).
* :func:`size_plan` — the sizes in use: a size whose runs say the box is not a uniform shear flow
  (a failed homogeneity check, or a failed ``shear_rate_fit``/``profile_linearity`` confirmed by
  a check run of the same length, :func:`not_uniform`) is dropped and replaced; old documents
  without low-k mode samples get a homogeneity probe (:func:`probes_needed`) where the reference
  lies off its 1/N line or is a finite box; three homogeneous sizes off their line get a fourth
  (:func:`curvature_size`).
* :func:`size_value` — what a size enters the fit with: the variance-weighted average of every
  clean run of it in the store (chain, check runs, probes, top-ups, runs of earlier plans) where
  they agree (:func:`runs_consistent`); :func:`topup_plan` — the production after the first round,
  allocated over the sizes to the variance of the extrapolated value (:func:`allocate`: most of
  it at the largest box), each size's noise and cost measured on its own runs.
* :func:`reference` — per scene and observable the reference (``reference_kind``): the 1/N
  extrapolation of the sizes in use (weighted least squares, :func:`extrapolate`) with its
  standard error and χ²; the v∞ + b/N + c/N² fit (:func:`extrapolate2`) where four sizes or more
  need it and pass it; or, where the scene has no infinite-box limit (T rising ever faster with L
  toward the critical size of uniform shear flow, :func:`finite_box_evidence`; or, with no such
  size known, a slow mode growing with L toward the unsheared heat mode's size or a broken box,
  :func:`no_limit_evidence`), the largest box in use below :data:`BOX_SAFETY` L_c as it is, with
  L/L_c (topped up to the target by :func:`finite_topup_scene`), or no infinite-box reference
  where no critical size is computed at all.
* :func:`point_rows` — every method point against its scene's reference: systematic part
  (value − reference, also in units of the combined standard error) and statistical part (the
  point's own standard error) separated; failures with the checks that failed; against a finite
  box only the EDMD and LAMMPS points of a reference box's own N are judged
  (:func:`judged_against`).

Observables: T, p, −P_xy, ν and η* = ν0 (−P_xy)/(γ̇ n T) with ν0 = (16/5)√π n d² √T (the reduced
viscosity of the DSMC and the theory; computed the same way for every method from T and −P_xy, its
error propagated without the T–P_xy covariance, which the documents do not carry: an upper bound).
"""
from __future__ import annotations

import contextlib
import csv
import functools
import hashlib
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from hybridshear import methods
from hybridshear.scene import PHI_RCP
from hybridshear.sweep.store import Store, scene_hash
from hybridshear.workflow.speed import pareto  # noqa: F401 (atlas.pareto, used by the charts)

#: the atlas observables: name → (label, document key or None for the derived η*)
OBSERVABLES = {"T": "T", "pressure": "p", "shear_stress": "−P_xy", "nu": "ν", "eta_star": "η*"}
#: FCC sizes N = 4k³ a reference may use
FCC = tuple(4 * k ** 3 for k in range(3, 13))  # 108 … 6912
#: a reference box stays below this fraction of the critical size
BOX_SAFETY = 0.85
ETA_PREFACTOR = 16.0 / 5.0 * math.sqrt(math.pi)
#: a method point "reaches" a tolerance when |Δ| + REACH_SIGMA σ_own ≤ tol (the planner's rule)
REACH_SIGMA = 2.0
#: a reference judges a tolerance when its relative error is this many times smaller
REF_MARGIN = 4.0
#: a systematic difference is resolved beyond this many combined standard errors
RESOLVED_SIGMA = 3.0
ROOT = Path(__file__).resolve().parents[2]
CRITICAL_CSV = ROOT / "workflows" / "results" / "stability" / "critical.csv"
DSMC_BIAS_JSON = ROOT / "workflows" / "results" / "dsmc_bias" / "bias.json"


# ------------------------------------------------------------------------------ the design --
@dataclass(frozen=True)
class AtlasScene:
    """One scene of the atlas (sheared, γ̇ = d = m = 1)."""

    phi: float
    e_n: float
    e_t: float = -1.0

    @property
    def rough(self) -> bool:
        return self.e_t > -1.0

    @property
    def name(self) -> str:
        return f"phi{self.phi:g}_en{self.e_n:g}" + (f"_et{self.e_t:g}" if self.rough else "")

    def label(self) -> str:
        return (f"φ = {self.phi:g}, e_n = {self.e_n:g}, "
                + (f"rough e_t = {self.e_t:g}" if self.rough else "smooth"))


@dataclass(frozen=True, eq=False)
class Design:
    """Everything the atlas runs (see :data:`FULL`, :data:`QUICK`)."""

    name: str
    scenes: tuple[AtlasScene, ...]
    held_out: tuple[AtlasScene, ...]
    target: float                  #: relative standard error of the extrapolated reference
    n_sizes: int
    n_lo: int                      #: smallest reference N (raised to the smallest disordered one)
    n_hi: int                      #: largest reference N (lowered to the box limit)
    ref_equilibrate: float
    pilot_produce: float
    max_produce: float
    rounds: int                    #: production rounds after the pilot (each sized from the last)
    safety: float                  #: the needed length is multiplied by this
    edmd: tuple[dict, ...]
    dsmc: tuple[dict, ...]
    lammps: tuple[dict, ...]
    lammps_n: int
    lammps_coll: tuple[float, float]
    lammps_eq_strain: tuple[float, float]
    lammps_prod_strain: tuple[float, float]
    n_blocks: int = 20
    check_tolerances: tuple[float, ...] = (0.01, 0.05)  #: of the planner's held-out check
    disorder_floor: bool = True    #: raise n_lo to the smallest disordered N
    probe_produce: float = 5000.0  #: longest homogeneity probe (collisions per particle)
    #: production after the first round is allocated over the sizes by the variance of the
    #: extrapolated value (:func:`topup_plan`), not per size by rounds
    allocate: bool = True


def _grid(phis, e_ns, e_t=-1.0):
    return tuple(AtlasScene(p, e, e_t) for e in e_ns for p in phis)


_PHIS = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.58, 0.6)
_EN = (0.95, 0.9, 0.8, 0.7)
#: the five held-out scenes of the full atlas (not in the planner's fit): one per φ band,
#: every e_n, one rough
HELD_OUT = (AtlasScene(0.05, 0.9), AtlasScene(0.2, 0.8), AtlasScene(0.4, 0.95),
            AtlasScene(0.55, 0.7), AtlasScene(0.3, 0.9, 1.0))

FULL = Design(
    name="full",
    scenes=_grid(_PHIS, _EN) + _grid((0.1, 0.3, 0.5), (0.9,), 1.0),
    held_out=HELD_OUT,
    target=0.002, n_sizes=3, n_lo=500, n_hi=4000, ref_equilibrate=1000.0, pilot_produce=1000.0,
    max_produce=1e6, rounds=3, safety=1.3,
    edmd=tuple(dict(n=n, equilibrate=500.0, produce=c) for n in (108, 256, 500)
               for c in (500.0, 2000.0, 8000.0)),
    dsmc=tuple(dict(n=n, dt=dt, equilibrate=100.0, produce=500.0)
               for n, dt in ((2000, 0.3), (2000, 0.1), (2000, 0.03), (2000, 0.01),
                             (20000, 0.1), (20000, 0.03))),
    lammps=(tuple(dict(k=k, dtf=50.0) for k in (1e4, 1e5, 1e6))
            + tuple(dict(k=1e5, dtf=f) for f in (4.0, 10.0, 20.0, 100.0))),
    lammps_n=500, lammps_coll=(100.0, 400.0), lammps_eq_strain=(1.0, 20.0),
    lammps_prod_strain=(4.0, 80.0),
)

QUICK = Design(
    name="quick",
    scenes=(AtlasScene(0.1, 0.9), AtlasScene(0.5, 0.8), AtlasScene(0.3, 0.9, 1.0)),
    held_out=(AtlasScene(0.5, 0.8),),
    target=0.02, n_sizes=3, n_lo=108, n_hi=500, ref_equilibrate=200.0, pilot_produce=200.0,
    max_produce=1500.0, rounds=1, safety=1.3,
    edmd=(dict(n=108, equilibrate=100.0, produce=200.0), dict(n=108, equilibrate=100.0,
                                                             produce=800.0)),
    dsmc=(dict(n=2000, dt=0.1, equilibrate=20.0, produce=100.0),
          dict(n=2000, dt=0.3, equilibrate=20.0, produce=100.0)),
    lammps=(dict(k=1e4, dtf=50.0),),
    lammps_n=108, lammps_coll=(30.0, 60.0), lammps_eq_strain=(0.5, 5.0),
    lammps_prod_strain=(1.0, 10.0), n_blocks=10, disorder_floor=False,
    check_tolerances=(0.1, 0.2),
)
DESIGNS = {d.name: d for d in (FULL, QUICK)}


# ------------------------------------------------------------------------- box sizes ------
def box_side(n: int, phi: float) -> float:
    """Side (d) of the cubic box of N spheres at packing fraction φ."""
    return (n * math.pi / (6.0 * phi)) ** (1.0 / 3.0)


def _read_critical(path: Path = CRITICAL_CSV) -> dict[tuple[float, float], dict[str, float]]:
    out = {}
    if not path.exists():
        return out
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            def f(k):
                try:
                    return float(r.get(k) or "nan")
                except ValueError:
                    return math.nan
            out[(round(float(r["alpha"]), 3), round(float(r["phi"]), 3))] = {
                "measured": f("critical_size_measured"), "upper": f("measured_upper"),
                "theory": f("critical_size_theory")}
    return out


@functools.lru_cache(maxsize=None)
def box_limit(phi: float, e_n: float) -> tuple[float, str]:
    """(largest box side in d, where it comes from) for the references of (φ, e_n).

    The smallest of the measured critical size (or the measured upper bound where only that is
    known) and the linear-stability critical size along y and z (φ > 0.58 takes φ = 0.58's),
    times :data:`BOX_SAFETY`; infinite when neither knows an instability.
    """
    from hybridshear.theory.stability import critical_size
    critical = _read_critical()
    cands: list[tuple[float, str]] = []
    row = critical.get((round(e_n, 3), round(phi, 3)))
    if row:
        for k in ("measured", "upper"):
            if math.isfinite(row[k]):
                cands.append((row[k], f"stability map ({k}) {row[k]:.1f}"))
    ph = min(phi, 0.58)
    for d in ("y", "z"):
        try:
            lc = critical_size(e_n, ph, d)
        except ValueError:
            continue
        if math.isfinite(lc):
            cands.append((lc, f"USF linear stability along {d} {lc:.1f}"))
    if not cands:
        return math.inf, "no instability known"
    lc, why = min(cands)
    return BOX_SAFETY * lc, why


def smallest_disordered_n(phi: float, e_n: float) -> int:
    """Smallest FCC N that stays disordered under shear (Q6 < 0.1; Kumaran 2009 figs 3–4)."""
    if phi > 0.49:
        return 1372 if e_n > 0.95 - 1e-9 and phi >= 0.55 else 500
    return 108


@functools.lru_cache(maxsize=None)
def reference_sizes(sc: AtlasScene, d: Design) -> tuple[int, ...]:
    """The ``d.n_sizes`` FCC sizes of the reference of ``sc``: from max(n_lo, smallest
    disordered) to min(n_hi, box limit), spread evenly in log N; fewer when the window is
    narrow (the reference then says so through ``n_sizes``)."""
    lmax, _ = box_limit(sc.phi, sc.e_n)
    lo = max(d.n_lo, smallest_disordered_n(sc.phi, sc.e_n)) if d.disorder_floor else d.n_lo
    ok = [n for n in FCC if lo <= n <= d.n_hi and box_side(n, sc.phi) <= lmax]
    if len(ok) <= d.n_sizes:
        return tuple(ok)
    want = np.geomspace(ok[0], ok[-1], d.n_sizes)
    chosen = []
    for w in want:
        n = min((n for n in ok if n not in chosen), key=lambda n: abs(math.log(n / w)))
        chosen.append(n)
    return tuple(sorted(chosen))


def inflation(sizes: Iterable[int]) -> float:
    """σ(v∞)/σ of the 1/N extrapolation with equal per-size errors σ (least squares)."""
    x = 1.0 / np.asarray(list(sizes), float)
    if x.size < 2:
        return 1.0
    den = x.size * np.sum(x * x) - np.sum(x) ** 2
    return float(math.sqrt(np.sum(x * x) / den)) if den > 0 else math.inf


# ---------------------------------------------------------------------- the scenes (dicts) --
def _seed(*parts) -> int:
    return int(hashlib.sha256(repr(parts).encode()).hexdigest()[:8], 16)


def edmd_scene(sc: AtlasScene, n: int, equilibrate: float, produce: float, seed: int,
               n_blocks: int) -> dict[str, Any]:
    return dict(_edmd_scene(sc, n, float(equilibrate), float(produce), seed, n_blocks))


@functools.lru_cache(maxsize=65536)
def _edmd_scene(sc: AtlasScene, n: int, equilibrate: float, produce: float, seed: int,
                n_blocks: int) -> dict[str, Any]:
    m = methods.get("edmd")
    return m.scene(phi=sc.phi, e_n=sc.e_n, e_t=sc.e_t, n_particles=n, equilibrate=equilibrate,
                   produce=produce, n_blocks=n_blocks, seed=seed).to_dict()


def dsmc_scene(sc: AtlasScene, s: dict) -> dict[str, Any]:
    m = methods.get("dsmc")
    return m.scene(phi=sc.phi, e_n=sc.e_n, drive="none", shear_rate=1.0,
                   n_particles=s["n"], dt=s["dt"], equilibrate=s["equilibrate"],
                   produce=s["produce"], n_blocks=10, seed=_seed(sc, "dsmc")).to_dict()


def lammps_scene(sc: AtlasScene, s: dict, d: Design, rate: float) -> dict[str, Any]:
    """LAMMPS at the design's run length in collisions per particle, converted to strain with
    the collision rate ``rate`` (per particle per unit strain) of the scene's EDMD pilot."""
    (ce, cp), (e0, e1), (p0, p1) = d.lammps_coll, d.lammps_eq_strain, d.lammps_prod_strain
    m = methods.get("lammps")
    return m.scene(phi=sc.phi, e_n=sc.e_n, e_t=sc.e_t, n_particles=d.lammps_n,
                   stiffness=s["k"], dt_fraction=s["dtf"],
                   equilibrate_strain=float(np.clip(ce / rate, e0, e1)),
                   produce_strain=float(np.clip(cp / rate, p0, p1)), n_blocks=10,
                   seed=_seed(sc, "lammps")).to_dict()


def theory_scene(sc: AtlasScene) -> dict[str, Any]:
    """The scene dict the theory's document holds (its store key)."""
    from hybridshear.theory.method import scene_dict, usf_scene
    return scene_dict(usf_scene(sc.phi, sc.e_n))


# --------------------------------------------------------------------------- the ledger ----
class Ledger:
    """The store's documents by key, read once and updated as points finish."""

    def __init__(self, store: Store) -> None:
        self.store = store
        self.docs: dict[str, dict] = {}
        good, self.bad = store.scan()   # bad: empty, truncated or foreign documents, skipped
        for k, doc in good:
            self.docs[k] = _slim(doc)

    def get(self, scene: dict[str, Any]) -> dict | None:
        return self.docs.get(scene_hash(scene))

    def refresh(self, key: str) -> None:
        doc = self.store.read(key)
        if doc is not None:
            self.docs[key] = _slim(doc)
        self.memo.clear()

    @functools.cached_property
    def memo(self) -> dict:
        """Results of the size and reference functions for the documents as they are now."""
        return {}


def _memoized(fn: Callable) -> Callable:
    """``fn(*args, led)`` remembered on the :class:`Ledger` ``led`` (its last argument)."""
    @functools.wraps(fn)
    def wrapper(*args):
        return _memo(args[-1], (fn.__name__,) + args[:-1], lambda: fn(*args))
    return wrapper


def _memo(led: Any, key: tuple, fn: Callable[[], Any]) -> Any:
    """``fn()``, remembered in the ``memo`` dict of a ledger (a :class:`Ledger` clears it when its
    documents change; a ledger without one computes every time)."""
    memo = getattr(led, "memo", None)
    if not isinstance(memo, dict):
        return fn()
    if key not in memo:
        memo[key] = fn()
    return memo[key]


def _slim(doc: dict) -> dict:
    doc = dict(doc)
    obs = dict(doc.get("observables") or {})
    for k in ("profiles", "marginal", "time_series"):
        obs.pop(k, None)
    doc["observables"] = obs
    return doc


def usable(doc: dict | None) -> bool:
    """A finished document whose numbers may be used (``ok``, or ``warning``: said so)."""
    return doc is not None and doc.get("status") in ("ok", "warning")


# -------------------------------------------------------------------------- the values -----
def value(doc: dict, key: str) -> tuple[float, float]:
    """(value, standard error) of one atlas observable of any method's document."""
    o, e = doc.get("observables") or {}, doc.get("errors") or {}
    if key == "eta_star":
        t, et = value(doc, "T")
        s, es = value(doc, "shear_stress")
        if not (math.isfinite(t) and math.isfinite(s)) or t <= 0:
            return math.nan, math.nan
        rate = float((doc.get("scene") or {}).get("shear_rate", 1.0) or 1.0)
        v = ETA_PREFACTOR * s / (rate * math.sqrt(t))
        rel = math.hypot(es / s if s else 0.0, 0.5 * et / t)
        return v, abs(v) * rel
    v = o.get(key)
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return math.nan, math.nan
    err = e.get(key)
    return float(v), float(err) if isinstance(err, (int, float)) else 0.0


def needed_produce(doc: dict, target: float, safety: float, cap: float) -> float:
    """Production (collisions per particle) at which the relative standard error of every atlas
    observable is ≤ ``target``: σ² ∝ 1/length from the document's per-block variance
    (σ_rel² × its production), times ``safety``, rounded up to two significant digits,
    at most ``cap``."""
    prod = float(doc["scene"]["produce"])
    need = prod
    for k in OBSERVABLES:
        v, e = value(doc, k)
        if math.isfinite(v) and v and math.isfinite(e):
            need = max(need, (e / abs(v) / target) ** 2 * prod * safety)
    return _round_up(need, prod, cap)


def rel_se(doc: dict) -> float:
    """Largest relative standard error over the atlas observables of a document."""
    out = 0.0
    for k in OBSERVABLES:
        v, e = value(doc, k)
        if math.isfinite(v) and v:
            out = max(out, abs(e / v))
    return out


# --------------------------------------------------------------------------- the tasks ------
@dataclass
class Task:
    """One point to run: method, scene dict, why (for the log) and its priority."""

    method: str
    scene: dict[str, Any]
    what: str
    priority: tuple
    estimate_s: float = math.nan

    @property
    def key(self) -> str:
        return scene_hash(self.scene)


def _round_up(x: float, lo: float, cap: float) -> float:
    """``x`` rounded up to two significant digits, within [lo, cap]."""
    x = max(x, lo)
    digits = 10 ** max(0, int(math.floor(math.log10(x))) - 1)
    return float(min(cap, math.ceil(x / digits) * digits))


#: checks whose failure says a run is not a uniform shear flow (bands, a bent u_x profile, low-k
#: density, velocity or temperature modulations beyond those of a homogeneous fluid)
UNIFORM_FLOW_CHECKS = ("shear_rate_fit", "profile_linearity", "homogeneity")
#: the uniform-flow checks one failure of which a second run of the size must confirm before the
#: size is dropped: each is a single test at ~3.9 σ of a slope or a profile whose error the block
#: averages underestimate in a box with slow low-k fluctuations (a fitted rate of 1.001 ± 0.0003
#: failed at φ = 0.5 and 0.2), so one failure among a hundred reference runs is expected by chance;
#: a state of the box (bands, a bent profile) shows again in an independent run
CONFIRM_CHECKS = ("shear_rate_fit", "profile_linearity")
#: runs of one size failing a check of :data:`CONFIRM_CHECKS` that drop the size (unless a longer
#: run of the size passed them: :func:`not_uniform`)
CONFIRMATIONS = 2


def uniform_flow(doc: dict) -> bool:
    """False when a run failed a check of :data:`UNIFORM_FLOW_CHECKS`."""
    return not any(c.get("passed") is False and c.get("name") in UNIFORM_FLOW_CHECKS
                   for c in doc.get("checks", []))


def flow_failures(doc: dict | None) -> list[str]:
    """The checks of :data:`CONFIRM_CHECKS` that ``doc`` failed."""
    return [c["name"] for c in (doc or {}).get("checks", [])
            if c.get("passed") is False and c.get("name") in CONFIRM_CHECKS]


def not_uniform(docs: Iterable[dict | None]) -> str | None:
    """Why the runs ``docs`` of one size say that box is not a uniform shear flow, or None: a run
    failed the ``homogeneity`` check (:func:`inhomogeneous`), or :data:`CONFIRMATIONS` runs
    failed a check of :data:`CONFIRM_CHECKS` and no run of the size that passed those checks is
    longer than every failed one.

    A band or a bent profile is a state of the box, which a longer run measures more precisely,
    so it fails the longer run too.  A slope whose block error misses the slow drift of the box's
    lowest shear modes fails at random, in either direction, in short runs and passes in a long
    one (φ 0.3, e_n 0.7, N 4000: du_x/dy −5.6 σ and +7.1 σ in runs of 1700, +1.6 σ in one of 4700;
    φ 0.55, e_n 0.7, N 4000: +4.2 σ and +6.1 σ at 3400, −0.5 σ at 22 000): the longest runs
    decide."""
    docs = [x for x in docs if x is not None]
    for x in docs:
        why = inhomogeneous(x)
        if why:
            return "not homogeneous (" + why.split("; largest")[0] + ")"
    fails = [(x, flow_failures(x)) for x in docs]
    bad = [(x, f) for x, f in fails if f]
    longest_bad = max((_produce(x) for x, _ in bad), default=0.0)
    if bad and any(usable(x) and not f and _produce(x) > longest_bad for x, f in fails):
        return None
    if len(bad) >= CONFIRMATIONS:
        names = sorted({n for _, f in bad for n in f})
        first = next(c for c in bad[-1][0]["checks"] if c["name"] in names
                     and c.get("passed") is False)
        return (f"not a uniform shear flow ({' and '.join(names)} failed in {len(bad)} runs; "
                f"last: {str(first.get('why') or '')[:120]})")
    return None


def _produce(doc: dict) -> float:
    return float((doc.get("scene") or {}).get("produce") or 0.0)


@_memoized
def reference_chain(sc: AtlasScene, n: int, d: Design, led: Ledger
                    ) -> tuple[list[dict], dict | None, bool]:
    """The runs of one reference size so far: (scene dicts that exist or are next, the next
    scene to run or None, done).

    The pilot is a run of ``d.pilot_produce`` at the smallest size N0; the first production of
    every size N is sized from the pilot's per-block variance (:func:`needed_produce` for the
    per-size target ``d.target / inflation(sizes)``), scaled by N0/N (the variance of an intensive
    mean falls as 1/(N c)); each later round (up to ``d.rounds`` productions) is sized from the
    longest finished run of that size.  The chain stops when its runs say the box is not a
    uniform shear flow (:func:`not_uniform`: a longer run would only measure that other state
    more precisely; the size is dropped, :func:`size_plan`).  With ``d.allocate`` the rounds
    after the first production stop here unless their run is in the store or under way (a
    checkpoint): what the reference still needs is then allocated over the sizes by
    :func:`topup_plan`.  A run that failed a check of
    :data:`CONFIRM_CHECKS` once is followed by a check run of the same length (one more than
    ``d.rounds`` if need be), even where its error is small enough: that run decides.  Nothing
    runs at N > N0 before the pilot."""
    sizes = reference_sizes(sc, d)
    per = d.target / inflation(sizes)
    n0 = sizes[0]
    pilot = edmd_scene(sc, n0, d.ref_equilibrate, d.pilot_produce, _seed(sc, n0, 0),
                       d.n_blocks)
    pdoc = led.get(pilot)
    if pdoc is None:
        return ([pilot], pilot, False) if n == n0 else ([], None, False)
    if not usable(pdoc):
        return ([pilot] if n == n0 else []), None, True
    chain: list[dict] = [pilot] if n == n0 else []
    doc = pdoc if n == n0 else None
    docs = [pdoc] if n == n0 else []
    prod = d.pilot_produce
    for rnd in range(1, d.rounds + 2):
        if doc is not None:
            if not_uniform(docs):
                return chain, None, True
            pending = bool(flow_failures(doc))   # one failure: the next run decides
            if not pending and (rnd > d.rounds or rel_se(doc) <= per):
                return chain, None, True
            if pending:   # the check run: as long as the failed one (check_run_scene)
                nxt = float(doc["scene"]["produce"])
            else:
                nxt = needed_produce(doc, per, d.safety, d.max_produce)
                if nxt <= prod:
                    return chain, None, True   # at the cap
        else:
            nxt = _round_up(needed_produce(pdoc, per, d.safety, d.max_produce) * n0 / n,
                            d.pilot_produce, d.max_produce)
        prod = nxt
        s = edmd_scene(sc, n, d.ref_equilibrate, prod, _seed(sc, n, rnd), d.n_blocks)
        if doc is not None and pending and led.get(s) is None and not _has_checkpoint(led, s):
            s = check_run_scene(sc, n, doc, rnd, d)
        if (d.allocate and rnd >= 2 and doc is not None and not pending
                and led.get(s) is None and not _has_checkpoint(led, s)):
            return chain, None, True   # later production: topup_plan allocates it
        chain.append(s)
        doc = led.get(s)
        if doc is None:
            return chain, s, False
        if not usable(doc):
            return chain, None, True   # a failed reference run: not retried
        docs.append(doc)
    return chain, None, True


def check_run_scene(sc: AtlasScene, n: int, failed: dict, rnd: int, d: Design) -> dict:
    """The check run after ``failed`` (a run of size ``n`` that failed a check of
    :data:`CONFIRM_CHECKS`): as long as the failed run, with a seed of its own, and equilibrated
    for as long as the failed run lasted in all (its equilibration and production), so that it
    starts where the failed one ended.  A start-up transient that outlasted the failed run's
    equilibration (the φ ≥ 0.55 pilots: sheared out of their FCC start, 1000 + 1000 collisions
    per particle are still partly ordered or banded in 5 of 33 runs at φ 0.6) has then had
    twice its time and is gone; a state of the box (bands, a bent profile) shows again.  (The
    check runs already in the store, equilibrated as the failed run was, keep their keys.)"""
    eq = float(failed["scene"]["equilibrate"]) + float(failed["scene"]["produce"])
    return edmd_scene(sc, n, eq, float(failed["scene"]["produce"]), _seed(sc, n, rnd),
                      d.n_blocks)


def _has_checkpoint(led: Any, scene: dict) -> bool:
    """True when the store behind ``led`` holds a checkpoint of ``scene`` (a run under way)."""
    store = getattr(led, "store", None)
    return bool(store is not None and store.checkpoint_path(scene_hash(scene)).exists())


def _longest(sc: AtlasScene, n: int, d: Design, led: Ledger) -> dict | None:
    """The longest usable finished run (pilot or production) of one reference size."""
    docs = [x for x in (led.get(s) for s in reference_chain(sc, n, d, led)[0]) if usable(x)]
    return max(docs, key=lambda x: float(x["scene"]["produce"])) if docs else None


def _protocol(scene: dict[str, Any]) -> str:
    """A run's scene without its length and seed: the runs of one reference size share it."""
    return repr(sorted((k, v) for k, v in scene.items() if k not in ("produce", "seed")))


def _protocol_index(led: Any) -> dict[str, list[dict]]:
    """The documents of a ledger by :func:`_protocol` (empty for a ledger without ``docs``);
    the method is part of the key, so a query for an EDMD size finds only EDMD runs."""
    def build():
        out: dict[str, list[dict]] = {}
        for doc in (getattr(led, "docs", None) or {}).values():
            out.setdefault(_protocol(doc.get("scene") or {}), []).append(doc)
        return out
    return _memo(led, ("protocol_index",), build)


def clean_run(doc: dict | None) -> bool:
    """True when a usable run failed no check but, at most, a ``homogeneity`` check on
    transverse-velocity amplitudes alone (:func:`inhomogeneous`): its numbers may join its
    size's average.  A run that failed a steady-state, equilibration, decorrelation, ordering
    or flow check (the short φ = 0.6 pilots, partly ordered and 4–20 % off the later runs, or a
    single shear_rate_fit failure) is left out."""
    if not usable(doc):
        return False
    failed = [c["name"] for c in doc.get("checks", []) if c.get("passed") is False]
    return all(n == "homogeneity" for n in failed) and inhomogeneous(doc) is None


#: runs of one size are averaged only where they agree: the χ² of their scatter about the
#: weighted mean has at least this probability in every observable
CONSISTENT_P = 0.01


def runs_consistent(docs: list[dict]) -> bool:
    """True when the runs ``docs`` of one size agree within their own errors in every atlas
    observable (χ² probability of their scatter about the weighted mean ≥
    :data:`CONSISTENT_P`).  Runs that disagree (a box near its instability heats slowly, so a
    short run is cooler than a long one: φ = 0.1 e_n = 0.7, N = 2048, T 1.874, 1.890, 1.894 at
    9 300, 38 000, 120 000 collisions per particle) are not averaged."""
    from scipy.stats import chi2 as chi2_dist
    for k in OBSERVABLES:
        wm = _weighted_mean(docs, k)
        if wm is not None and wm[3] >= 2 and chi2_dist.sf(wm[2], wm[3] - 1) < CONSISTENT_P:
            return False
    return True


def _weighted_mean(docs: list[dict], k: str) -> tuple[float, float, float, int] | None:
    """Observable ``k`` of the runs ``docs`` averaged with weights 1/σ² (runs with a finite
    value and a positive finite error): (mean, its error 1/√Σw, χ² of the scatter about the
    mean, number of runs); None where no run has one."""
    ve = [value(x, k) for x in docs]
    ve = [(v, e) for v, e in ve if math.isfinite(v) and math.isfinite(e) and e > 0]
    if not ve:
        return None
    w = np.array([1.0 / e ** 2 for _, e in ve])
    y = np.array([v for v, _ in ve])
    m = float(np.sum(w * y) / np.sum(w))
    return m, 1.0 / math.sqrt(float(np.sum(w))), float(np.sum(w * (y - m) ** 2)), len(ve)


def combine_runs(docs: list[dict]) -> dict:
    """One document for several runs of one size: per observable the mean weighted by each run's
    own variance (1/σ²) and its error 1/√Σw; ``scene.produce`` the summed production,
    ``checks`` every run's, ``cost`` the summed CPU, ``combined_runs`` the count.  One document
    is returned as it is.  (η* is derived from the averaged T and −P_xy by :func:`value`.)"""
    if len(docs) == 1:
        return docs[0]
    longest = max(docs, key=lambda x: float(x["scene"]["produce"]))
    obs, errs = {}, {}
    for k in OBSERVABLES:
        if k == "eta_star":
            continue
        wm = _weighted_mean(docs, k)
        if wm is not None:
            obs[k], errs[k] = wm[0], wm[1]
    scene = dict(longest["scene"], produce=float(sum(float(x["scene"]["produce"])
                                                     for x in docs)))
    return {"scene": scene, "observables": obs, "errors": errs,
            "status": "ok" if all(x.get("status") == "ok" for x in docs) else "warning",
            "checks": [c for x in docs for c in x.get("checks", [])],
            "cost": {"cpu_s": float(sum(float(x["cost"].get("cpu_s") or 0.0) for x in docs))},
            "combined_runs": len(docs)}


@_memoized
def size_value(sc: AtlasScene, n: int, d: Design, led: Ledger) -> dict | None:
    """The document a reference size enters its fit with: the variance-weighted average
    (:func:`combine_runs`) of every clean run of the size in the store (:func:`clean_run`:
    pilot, production rounds, check runs, homogeneity probes and runs of earlier plans alike —
    independent runs of one box) where they agree (:func:`runs_consistent`; else the longest
    clean run), or, where none is clean, its longest usable run that failed
    no flow or ordering check; None where there is none (a size whose only run is a failed
    pilot waits for its check run)."""
    runs = [x for x in size_docs(sc, n, d, led) if usable(x)]
    if not runs:
        return None
    clean = [x for x in runs if clean_run(x)]
    if clean:
        if runs_consistent(clean):
            return combine_runs(clean)
        return max(clean, key=lambda x: float(x["scene"]["produce"]))
    steady = [x for x in runs if not flow_failures(x) and not _failed(x, ORDERING_CHECKS)]
    return max(steady, key=lambda x: float(x["scene"]["produce"])) if steady else None


#: checks whose failure says a run had not reached the disordered steady state
ORDERING_CHECKS = ("ordering_Q6", "ordering_q6")


def _failed(doc: dict, names: Iterable[str]) -> bool:
    return any(c.get("passed") is False and c.get("name") in names
               for c in doc.get("checks", []))


def inhomogeneous(doc: dict | None) -> str | None:
    """Why a reference run is not a homogeneous box, or None (passed, skipped — documents
    written before the mode samples were recorded — or failed on transverse-velocity amplitudes
    alone).

    A box counts as broken when its ``homogeneity`` check fails on a density or temperature
    amplitude: the banded or clustered states of the USF instability, as the stability map
    defines them (:data:`hybridshear.workflow.stability.THRESHOLD`).  An excess of the velocity
    amplitudes with the density and temperature at their homogeneous level is kept: dense,
    strongly inelastic flows carry velocity correlations well beyond a particle's own
    (correlated, vortex-like motion near jamming: Radjai & Roux, PRL 89, 064302 (2002)), so
    V_1 grows with φ and with L below the instability size, with the density flat.  Measured
    (φ, e_n 0.7, transverse V_1 over its self level): φ 0.55 2.1 at L 6.2 → 7.2 at L 21.9;
    φ 0.6 8.1–9.1 at L 9.1–15.2 (L/L_c ≤ 0.55 by the USF linear analysis), S_1 ≤ 1.8 and T
    flat in N within 0.4 %.  Such a box's
    failed check stays in its document and in the reference's ``failed_checks``."""
    failed = next((c for c in (doc or {}).get("checks", [])
                   if c.get("name") == "homogeneity" and c.get("passed") is False), None)
    if failed is None:
        return None
    why = str(failed.get("why") or "homogeneity failed")
    from hybridshear.checks import homogeneity_judgement
    r = homogeneity_judgement(doc)
    amps = r.get("amplitudes") if r.get("passed") is False else None
    if not amps:
        return why      # no samples to tell which amplitude failed: the check's verdict stands
    if any(a["ratio"] > a["bound"] for k, a in amps.items() if not k.startswith("V")):
        return why
    return None


def mode_judged(doc: dict | None) -> bool:
    """True when the ``homogeneity`` check of ``doc`` judged its mode samples (passed or not)."""
    return any(c.get("name") == "homogeneity" and c.get("passed") is not None
               for c in (doc or {}).get("checks", []))


@_memoized
def probe_scene(sc: AtlasScene, n: int, d: Design, led: Ledger) -> dict | None:
    """The homogeneity probe of one reference size: a run with its own seed, as long as the
    size's longest run (at most ``d.probe_produce``), that records the low-k mode samples the
    old documents lack (:func:`size_plan` reads its verdict; its numbers join no fit).  None while
    the size has no finished run."""
    docs = [x for x in (led.get(s) for s in reference_chain(sc, n, d, led)[0]) if usable(x)]
    if not docs:
        return None
    longest = max(float(x["scene"]["produce"]) for x in docs)
    return edmd_scene(sc, n, d.ref_equilibrate, min(longest, d.probe_produce),
                      _seed(sc, n, "modes"), d.n_blocks)


@_memoized
def size_docs(sc: AtlasScene, n: int, d: Design, led: Ledger) -> list[dict]:
    """Every finished run of one reference size: its chain, its probe (if run) and every other
    document of the same protocol in the store (the reference's equilibration and blocks, any
    length and seed: check runs, top-up runs, runs of an earlier size plan)."""
    out = [x for x in (led.get(s) for s in reference_chain(sc, n, d, led)[0]) if x]
    pr = probe_scene(sc, n, d, led)
    x = led.get(pr) if pr is not None else None
    out += [x] if x else []
    seen = {id(x) for x in out}
    key = _protocol(edmd_scene(sc, n, d.ref_equilibrate, d.pilot_produce, 0, d.n_blocks))
    out += [x for x in _protocol_index(led).get(key, []) if id(x) not in seen]
    return out


def homogeneity_known(sc: AtlasScene, n: int, d: Design, led: Ledger) -> bool:
    """True when a run of size ``n`` (chain or probe) judged its mode samples."""
    return any(mode_judged(x) for x in size_docs(sc, n, d, led))


@_memoized
def size_plan(sc: AtlasScene, d: Design, led: Ledger) -> tuple[tuple[int, ...], dict[int, str]]:
    """(the reference sizes in use, the dropped ones with the reason) of ``sc``.

    Starts from :func:`reference_sizes`; a size whose runs (chain and probe) say that box is not
    a uniform shear flow (:func:`not_uniform`: a failed ``homogeneity`` check, or a failure of
    :data:`CONFIRM_CHECKS` confirmed by a second run and not contradicted by a longer run that
    passed — the state of that box) is dropped from the extrapolation, and while fewer than ``d.n_sizes`` remain, the
    next smaller FCC size below the dropped one that is not yet used (at least the smallest
    disordered N) is planned instead — or, where there is none (the smallest disordered N was
    dropped), the unused FCC size inside the window of :func:`reference_sizes` nearest to the
    dropped one in log N.  A size is never dropped for lying off the 1/N line, nor for a
    failure of another check."""
    sizes = list(reference_sizes(sc, d))
    dropped: dict[int, str] = {}
    floor = smallest_disordered_n(sc.phi, sc.e_n)
    lmax, _ = box_limit(sc.phi, sc.e_n)
    changed = True
    while changed:
        changed = False
        for n in sorted(sizes):
            why = not_uniform(size_docs(sc, n, d, led))
            if why is None:
                continue
            sizes.remove(n)
            dropped[n] = why
            changed = True
            if len(sizes) < d.n_sizes:
                free = [m for m in FCC if m not in sizes and m not in dropped]
                spare = [m for m in free if floor <= m < n]
                if spare:
                    sizes.append(max(spare))
                else:
                    lo = max(d.n_lo, floor) if d.disorder_floor else d.n_lo
                    up = [m for m in free if lo <= m <= d.n_hi and box_side(m, sc.phi) <= lmax]
                    if up:
                        sizes.append(min(up, key=lambda m: abs(math.log(m / n))))
            break
    return tuple(sorted(sizes)), dropped


def curvature_size(sc: AtlasScene, d: Design, led: Ledger) -> int | None:
    """The extra reference size that tests a curvature in 1/N, or None.

    Planned when the reference of the sizes of :func:`size_plan` lies off its 1/N line in some
    observable (χ² probability below :data:`FIT_P_MIN`) without the signs of a box nearing its
    instability (:func:`finite_box_evidence`), once every one of those sizes is done and its
    homogeneity judged (so that no size in another state explains it): with three sizes a
    v∞ + b/N + c/N² fit has no degree of freedom, a fourth size gives it one, and its χ² is the
    test (:func:`reference` uses that fit where it passes).  The size: the unused FCC size inside
    the window of :func:`reference_sizes` nearest in log N to the middle of the widest gap."""
    def compute():
        used, _ = size_plan(sc, d, led)
        if len(used) < 3 or len(used) >= 4:
            return None
        ref = reference(sc, d, led, _base=True)
        if not ref or any(r["reference_kind"] != KIND_LINE for r in ref.values()):
            return None
        if not any(r["fit_p"] < FIT_P_MIN for r in ref.values()):
            return None
        if not all(reference_chain(sc, n, d, led)[2] and homogeneity_known(sc, n, d, led)
                   for n in used):
            return None
        lmax, _ = box_limit(sc.phi, sc.e_n)
        lo = max(d.n_lo, smallest_disordered_n(sc.phi, sc.e_n)) if d.disorder_floor else d.n_lo
        _, dropped = size_plan(sc, d, led)
        free = [m for m in FCC if lo <= m <= d.n_hi and box_side(m, sc.phi) <= lmax
                and m not in used and m not in dropped]
        if not free:
            return None
        gaps = sorted(zip(used[:-1], used[1:]), key=lambda g: g[1] / g[0])
        a, b = gaps[-1]
        mid = math.sqrt(a * b)
        return min(free, key=lambda m: abs(math.log(m / mid)))
    return _memo(led, ("curvature_size", sc, id(d)), compute)


def sizes_in_use(sc: AtlasScene, d: Design, led: Ledger, _base: bool = False
                 ) -> tuple[int, ...]:
    """The sizes of :func:`size_plan`, the :func:`curvature_size` (unless ``_base``, or
    unless its runs say it is not a uniform shear flow: then it tests nothing) and every other
    size of the window (:func:`window_sizes`) whose clean runs are in the store and say it is a
    uniform shear flow (a size of an earlier plan, or a curvature size whose test is over:
    independent data of the same scene, free precision)."""
    def compute():
        used, dropped = size_plan(sc, d, led)
        extra = None if _base else curvature_size(sc, d, led)
        if extra and not_uniform(size_docs(sc, extra, d, led)):
            extra = None
        out = set(used) | ({extra} if extra else set())
        index = _protocol_index(led)
        if not _base and index:
            for n in window_sizes(sc, d):
                key = _protocol(edmd_scene(sc, n, d.ref_equilibrate, d.pilot_produce, 0,
                                           d.n_blocks))
                if n in out or n in dropped or not any(clean_run(x) for x in index.get(key, [])):
                    continue
                if not not_uniform(size_docs(sc, n, d, led)):
                    out.add(n)
        return tuple(sorted(out))
    return _memo(led, ("sizes_in_use", sc, id(d), _base), compute)


def window_sizes(sc: AtlasScene, d: Design) -> list[int]:
    """Every FCC size a reference of ``sc`` may use: from max(n_lo, smallest disordered) to
    min(n_hi, box limit)."""
    lmax, _ = box_limit(sc.phi, sc.e_n)
    lo = max(d.n_lo, smallest_disordered_n(sc.phi, sc.e_n)) if d.disorder_floor else d.n_lo
    return [m for m in FCC if lo <= m <= d.n_hi and box_side(m, sc.phi) <= lmax]


def all_reference_sizes(sc: AtlasScene, d: Design, led: Ledger) -> tuple[int, ...]:
    """Every size the reference of ``sc`` has run or plans: in use and dropped."""
    _, dropped = size_plan(sc, d, led)
    return tuple(sorted(set(sizes_in_use(sc, d, led)) | set(dropped)))


def reference_docs(sc: AtlasScene, d: Design, led: Ledger, _base: bool = False
                   ) -> dict[int, dict]:
    """Per reference size in use (:func:`sizes_in_use`) the document it enters the fit with
    (:func:`size_value`: the average of its clean runs)."""
    out = {}
    for n in sizes_in_use(sc, d, led, _base):
        doc = size_value(sc, n, d, led)
        if doc is not None:
            out[n] = doc
    return out


def probes_needed(sc: AtlasScene, d: Design, led: Ledger) -> list[dict]:
    """The homogeneity probes (:func:`probe_scene`) still to run for ``sc``, largest size first.

    Documents written before the mode samples were recorded leave a size's homogeneity unknown.
    It is asked only where it decides something: where the reference lies off its 1/N line in
    some observable (a box in another state is one explanation) or is a finite box (the reference
    box must be known homogeneous); one probe per size in use whose runs are done and none of
    which judged its mode samples."""
    ref = reference(sc, d, led)
    if not ref or not any(r.get("reference_kind") == KIND_FINITE or r["fit_p"] < FIT_P_MIN
                          for r in ref.values()):
        return []
    out = []
    for n in sorted(sizes_in_use(sc, d, led), reverse=True):
        if not reference_chain(sc, n, d, led)[2] or homogeneity_known(sc, n, d, led):
            continue
        pr = probe_scene(sc, n, d, led)
        if pr is not None and led.get(pr) is None:
            out.append(pr)
    return out


def pilot_rate(sc: AtlasScene, d: Design, led: Ledger) -> float | None:
    """Collisions per particle per unit strain of the scene's pilot (None before it ran)."""
    sizes = reference_sizes(sc, d)
    if not sizes:
        return None
    n = sizes[0]
    doc = led.get(edmd_scene(sc, n, d.ref_equilibrate, d.pilot_produce, _seed(sc, n, 0),
                             d.n_blocks))
    r = (doc or {}).get("observables", {}).get("collision_rate") if usable(doc) else None
    return float(r) if r else None


def kappa(doc: dict) -> float:
    """CPU seconds per particle collision of an EDMD document (equilibration included)."""
    s = doc["scene"]
    return float(doc["cost"].get("cpu_s") or math.nan) / (
        s["n_particles"] * (s["equilibrate"] + s["produce"]))


def scene_kappa(sc: AtlasScene, d: Design, led: Ledger) -> float | None:
    """CPU seconds per particle collision of the scene's reference runs longer than the pilot
    (median; the pilot's where none is: a short run carries the start-up, 4–5 × the cost per
    collision of a long one at φ = 0.6), None before the pilot ran."""
    ks = [kappa(x) for n in all_reference_sizes(sc, d, led) for x in size_docs(sc, n, d, led)
          if usable(x) and float(x["scene"]["produce"]) > d.pilot_produce
          and x["cost"].get("cpu_s")]
    if ks:
        return float(np.median(ks))
    sizes = reference_sizes(sc, d)
    pilot = led.get(edmd_scene(sc, sizes[0], d.ref_equilibrate, d.pilot_produce,
                               _seed(sc, sizes[0], 0), d.n_blocks)) if sizes else None
    return kappa(pilot) if usable(pilot) else None


def reference_estimate(sc: AtlasScene, d: Design, led: Ledger) -> float:
    """Estimated CPU seconds still needed by the reference of ``sc``
    (:func:`reference_estimate_parts`, summed)."""
    return sum(reference_estimate_parts(sc, d, led))


def reference_estimate_parts(sc: AtlasScene, d: Design, led: Ledger) -> tuple[float, float]:
    """(CPU seconds of the next run of every chain and of every probe, at the scene's cost per
    particle collision (:func:`scene_kappa`) — sized from the pilot's variance; CPU seconds of
    the whole :func:`topup_plan` from the data as they are — sized from the runs' own variance,
    an upper estimate while chain runs are still to come); (inf, 0) while the pilot is
    missing."""
    total = 0.0
    sizes = reference_sizes(sc, d)
    if not sizes:
        return 0.0, 0.0
    chain0 = reference_chain(sc, sizes[0], d, led)[0]
    if not chain0 or led.get(chain0[0]) is None:
        return math.inf, 0.0
    kap = scene_kappa(sc, d, led)
    if kap is None:
        return math.inf, 0.0
    for n in (sizes[0],) + tuple(m for m in sizes_in_use(sc, d, led) if m != sizes[0]):
        chain, nxt, done = reference_chain(sc, n, d, led)
        if done or nxt is None:
            continue
        total += kap * n * (d.ref_equilibrate + float(nxt["produce"]))
    for pr in probes_needed(sc, d, led):
        total += kap * pr["n_particles"] * (d.ref_equilibrate + float(pr["produce"]))
    plan_ = topup_plan(sc, d, led, waiting=True)
    fin = finite_topup_scene(sc, d, led)
    top = kap * fin["n_particles"] * (d.ref_equilibrate + float(fin["produce"])) if fin else 0.0
    return total, (plan_["cpu_s"] if plan_ is not None else top)


#: a reference whose :func:`topup_plan` needs more CPU seconds than this plans no top-up (it is
#: reported as not reachable within the atlas's budget)
TOPUP_MAX_CPU = 3.0e4


def _intercept_variance(ns: list[int], var: list[float], degree: int) -> float:
    """Variance of v∞ of the weighted least-squares fit v∞ + b/N (+ c/N²) with per-size
    variances ``var``."""
    x = 1.0 / np.asarray(ns, float)
    a = np.vstack([x ** j for j in range(degree + 1)]).T
    w = 1.0 / np.asarray(var, float)
    return float(np.linalg.inv(a.T @ (a * w[:, None]))[0, 0])


def allocate(ns: list[int], var: dict[str, list[float]], amp: dict[str, list[float]],
             kap: list[float], target: dict[str, float], degree: int = 1,
             max_cpu: float = math.inf) -> dict[int, float] | None:
    """The cheapest extra production (collisions per particle, per size) after which the
    extrapolated value of every observable has a variance ≤ ``target[k]``: greedy, in steps of
    CPU, each to the size that lowers max_k Var_k/target_k the most per CPU second.

    ``var[k]`` are the per-size variances now, ``amp[k]`` the per-size variance × collisions
    (N c σ², σ² falling as 1/(N c)), ``kap`` the CPU seconds per particle collision.  The
    variance of v∞ depends on how the CPU is spread over 1/N, not on N (σ² ∝ 1/(N c) at a cost
    ∝ N c): the optimum puts most of it at the largest box, whose value the intercept rests on
    (the Elfving design of an extrapolation: the share at each end ∝ the other end's 1/N).
    None when more than ``max_cpu`` would be needed."""
    keys = list(var)

    def worst(extra):
        out = 0.0
        for k in keys:
            v = [1.0 / (1.0 / var[k][i] + ns[i] * extra[i] / amp[k][i]) for i in range(len(ns))]
            out = max(out, _intercept_variance(ns, v, degree) / target[k])
        return out

    extra = [0.0] * len(ns)
    w = worst(extra)
    if w <= 1.0:
        return {}
    step = 1.0          # CPU s; doubled until the walk takes at most ~200 steps
    while True:
        extra, spent, cur = [0.0] * len(ns), 0.0, w
        for _ in range(400):
            if cur <= 1.0:
                break
            best = None
            for i in range(len(ns)):
                t = list(extra)
                t[i] += step / (kap[i] * ns[i])
                v = worst(t)
                if best is None or v < best[0]:
                    best = (v, i, t)
            cur, _, extra = best
            spent += step
            if spent > max_cpu:
                return None
        if cur <= 1.0:
            return {n: c for n, c in zip(ns, extra) if c > 0}
        step *= 2.0


def topup_plan(sc: AtlasScene, d: Design, led: Ledger, waiting: bool = False
               ) -> dict[str, Any] | None:
    """The extra production that brings the reference of ``sc`` to ``d.target``, allocated
    over its sizes (:func:`allocate`, each size's variance and cost per collision measured on
    its own runs), or None: ``{"produce": {N: the next run's collisions per particle},
    "total_produce": {N: all of it}, "runs": {N: runs of at most d.max_produce}, "cpu_s": …}``.

    Planned (``d.allocate``) once every chain is done and no probe is pending, for a reference
    that is extrapolated (a line or a curvature fit) from ≥ 3 sizes, lies on its line (χ²
    probability ≥ :data:`FIT_P_MIN` in every observable) and is above its target; not where
    the allocation would exceed :data:`TOPUP_MAX_CPU` (times ``d.safety``).  ``waiting``:
    the allocation from the data as they are, while chains or probes are still to run (the
    cost estimate's)."""
    return _memo(led, ("topup_plan", sc, id(d), waiting),
                 lambda: _topup_plan(sc, d, led, waiting))


def _topup_plan(sc: AtlasScene, d: Design, led: Ledger, waiting: bool) -> dict[str, Any] | None:
    if not d.allocate:
        return None
    ref = reference(sc, d, led)
    if not ref or all(r["converged"] for r in ref.values()):
        return None
    if any(r["reference_kind"] == KIND_FINITE or r["fit_p"] < FIT_P_MIN
           or r["n_sizes"] < min(3, d.n_sizes) for r in ref.values()):
        return None
    used = sizes_in_use(sc, d, led)
    if not waiting and (not all(reference_chain(sc, n, d, led)[2] for n in used)
                        or probes_needed(sc, d, led)):
        return None
    docs = reference_docs(sc, d, led)
    ns = sorted(docs)
    if len(ns) < min(3, d.n_sizes):
        return None
    kap, var, amp, target = [], {}, {}, {}
    for n in ns:
        runs = [x for x in size_docs(sc, n, d, led) if clean_run(x)
                and x["cost"].get("cpu_s")] or [docs[n]]
        kap.append(sum(float(x["cost"]["cpu_s"]) for x in runs)
                   / sum(n * (float(x["scene"]["equilibrate"]) + float(x["scene"]["produce"]))
                         for x in runs))
    for k, r in ref.items():
        if r["reference_kind"] not in (KIND_LINE, KIND_QUADRATIC):
            return None
        vs = [value(docs[n], k) for n in ns]
        if not all(math.isfinite(v) and math.isfinite(e) and e > 0 for v, e in vs):
            return None
        var[k] = [e ** 2 for _, e in vs]
        amp[k] = [e ** 2 * n * float(docs[n]["scene"]["produce"])
                  for (_, e), n in zip(vs, ns)]
        target[k] = (d.target * abs(r["value"])) ** 2
    degree = 2 if any(r["reference_kind"] == KIND_QUADRATIC for r in ref.values()) else 1
    alloc = allocate(ns, var, amp, kap, target, degree, TOPUP_MAX_CPU / d.safety)
    if not alloc:
        return None
    total = {n: _round_up(c * d.safety, d.pilot_produce, math.inf) for n, c in alloc.items()}
    runs = {n: math.ceil(c / d.max_produce) for n, c in total.items()}
    cpu = sum(kap[ns.index(n)] * n * (runs[n] * d.ref_equilibrate + c)
              for n, c in total.items())
    return {"produce": {n: min(c, d.max_produce) for n, c in total.items()},
            "total_produce": total, "runs": runs, "cpu_s": cpu}


def topup_scene(sc: AtlasScene, d: Design, led: Ledger) -> dict | None:
    """The next run of :func:`topup_plan`: its largest allocation (in CPU), with a seed of its
    own (the number of runs the size has)."""
    plan_ = topup_plan(sc, d, led)
    if not plan_:
        return None
    n = max(plan_["total_produce"], key=lambda m: m * plan_["total_produce"][m])
    return edmd_scene(sc, n, d.ref_equilibrate, plan_["produce"][n],
                      _seed(sc, n, "topup", len(size_docs(sc, n, d, led))), d.n_blocks)


@_memoized
def finite_topup_scene(sc: AtlasScene, d: Design, led: Ledger) -> dict | None:
    """The next run of a finite-box reference above its target, or None: at the reference
    box, with a seed of its own, as long as the variance of its clean runs says the box still
    needs (σ² ∝ 1/c: (rel/target)² × the production so far × ``d.safety``, less it), at least
    ``d.pilot_produce``, at most ``d.max_produce``.  None where the reference is converged or
    no finite box, the box's homogeneity is not yet judged (a probe comes first) or its clean
    runs disagree (a box that heats slowly: one more run would not be averaged)."""
    ref = reference(sc, d, led)
    rs = [r for r in ref.values() if r.get("reference_kind") == KIND_FINITE]
    if not rs or all(r["converged"] for r in ref.values()) \
            or not all(r.get("homogeneity_verified") for r in rs):
        return None
    n = rs[0]["reference_size"]
    clean = [x for x in size_docs(sc, n, d, led) if clean_run(x)]
    if not clean or not runs_consistent(clean):
        return None
    have = float(sum(_produce(x) for x in clean))
    worst = max(r["rel_error"] for r in rs if r["reference_size"] == n)
    need = (worst / d.target) ** 2 * have * d.safety - have
    if not need > 0:
        return None
    return edmd_scene(sc, n, d.ref_equilibrate, _round_up(need, d.pilot_produce, d.max_produce),
                      _seed(sc, n, "topup", len(size_docs(sc, n, d, led))), d.n_blocks)


def pilot_estimate(sc: AtlasScene, d: Design, led: Ledger) -> tuple[float, float] | None:
    """(CPU seconds of the first production round of every size as the pilot predicted it, CPU
    seconds all production rounds took) for a scene whose reference runs are all done; None
    otherwise.  Their ratio measures how far the pilot's per-block variance underestimates (the
    prediction at the cost per collision of the scene's long runs, :func:`scene_kappa`: the
    pilot's own carries its start-up)."""
    sizes = reference_sizes(sc, d)
    if not sizes:
        return None
    chains = [reference_chain(sc, n, d, led) for n in sizes]
    if not all(done for _, _, done in chains):
        return None
    pilot = led.get(chains[0][0][0])
    if not usable(pilot):
        return None
    per = d.target / inflation(sizes)
    c0 = needed_produce(pilot, per, d.safety, d.max_produce)
    kap = scene_kappa(sc, d, led) or kappa(pilot)
    pred, actual = 0.0, 0.0
    for n, (chain, _, _) in zip(sizes, chains):
        c = c0 if n == sizes[0] else _round_up(c0 * sizes[0] / n, d.pilot_produce, d.max_produce)
        if n != sizes[0] or rel_se(pilot) > per:
            pred += kap * n * (d.ref_equilibrate + c)
        runs = chain[1:] if n == sizes[0] else chain
        actual += sum(float((led.get(s) or {}).get("cost", {}).get("cpu_s") or 0.0)
                      for s in runs)
    return pred, actual


def scene_tasks(sc: AtlasScene, d: Design, led: Ledger) -> dict[str, list[Task]]:
    """The tasks of one scene not yet in the store, by stage."""
    out: dict[str, list[Task]] = {"theory": [], "pilot": [], "cheap": [], "reference": [],
                                  "lammps": []}
    if not sc.rough:
        s = theory_scene(sc)
        if led.get(s) is None:
            out["theory"].append(Task("theory", s, f"{sc.name} theory", ()))
    for n in sorted(set(reference_sizes(sc, d)[:1]) | set(sizes_in_use(sc, d, led))):
        chain, nxt, done = reference_chain(sc, n, d, led)
        if nxt is None:
            continue
        pilot = n == reference_sizes(sc, d)[0] and len(chain) == 1
        rnd = len(chain) - 1 if n == reference_sizes(sc, d)[0] else len(chain)
        out["pilot" if pilot else "reference"].append(Task(
            "edmd", nxt, f"{sc.name} reference N={n} c={nxt['produce']:g} (round {rnd})", ()))
    for pr in probes_needed(sc, d, led):
        out["reference"].append(Task("edmd", pr, f"{sc.name} homogeneity probe N="
                                     f"{pr['n_particles']} c={pr['produce']:g}", ()))
    top = topup_scene(sc, d, led) or finite_topup_scene(sc, d, led)
    if top is not None and led.get(top) is None:
        out["reference"].append(Task("edmd", top, f"{sc.name} reference N="
                                     f"{top['n_particles']} c={top['produce']:g} (top-up)", ()))
    for s in d.edmd:
        sd = edmd_scene(sc, s["n"], s["equilibrate"], s["produce"], _seed(sc, "edmd", s["n"],
                                                                         s["produce"]), 20)
        if led.get(sd) is None:
            out["cheap"].append(Task("edmd", sd, f"{sc.name} edmd N={s['n']} "
                                     f"c={s['produce']:g}", ()))
    if not sc.rough:
        for s in d.dsmc:
            sd = dsmc_scene(sc, s)
            if led.get(sd) is None:
                out["cheap"].append(Task("dsmc", sd, f"{sc.name} dsmc N={s['n']} dt={s['dt']:g}",
                                         ()))
    rate = pilot_rate(sc, d, led)
    if rate is not None and d.lammps:
        for s in d.lammps:
            sd = lammps_scene(sc, s, d, rate)
            if led.get(sd) is None:
                out["lammps"].append(Task("lammps", sd, f"{sc.name} lammps k={s['k']:.0e} "
                                          f"t_c/{s['dtf']:g}", ()))
    return out


def _started(sc: AtlasScene, d: Design, led: Ledger) -> bool:
    """True when a setting or a production round of ``sc`` is in the store."""
    if any(led.get(edmd_scene(sc, s["n"], s["equilibrate"], s["produce"],
                              _seed(sc, "edmd", s["n"], s["produce"]), 20)) for s in d.edmd):
        return True
    return any(led.get(s) for n in reference_sizes(sc, d)
               for s in reference_chain(sc, n, d, led)[0][(1 if n == reference_sizes(sc, d)[0]
                                                           else 0):])


#: CPU seconds of remaining reference above which a started scene no longer goes first
DEFER_CPU = 1800.0


def scene_order(d: Design, led: Ledger) -> list[AtlasScene]:
    """The scenes in the order their blocks run: the started ones first (cheapest remaining
    reference first), then the others by remaining reference cost, fitted and held-out scenes
    alternating while both remain (the planner's held-out check needs both), the group with the
    smaller share of its scenes begun first.  A started scene
    is finished before the next one begins, so that the references converge one by one — unless
    what its reference still needs is above :data:`DEFER_CPU`: then it waits its turn among the
    scenes not started, by that cost (a box whose variance falls slower than 1/N asks for a round
    of hours, and would hold back every cheaper scene behind it)."""
    key = {sc: reference_estimate(sc, d, led) for sc in d.scenes}
    started = [sc for sc in d.scenes if _started(sc, d, led) and key[sc] <= DEFER_CPU]
    out = sorted(started, key=key.get)  # what is started is finished first
    fit = sorted((sc for sc in d.scenes if sc not in d.held_out and sc not in started),
                 key=key.get)
    held = sorted((sc for sc in d.scenes if sc in d.held_out and sc not in started),
                  key=key.get)
    # the group behind in its share of started scenes goes first: starting with the fitted one
    # every time starved the held-out scenes (each fitted scene started jumps ahead of them)
    n_fit = sum(sc not in d.held_out for sc in d.scenes)
    n_held = len(d.scenes) - n_fit
    begun_fit = n_fit - len(fit)
    begun_held = n_held - len(held)
    groups = (held, fit) if n_held and begun_held * n_fit < begun_fit * n_held else (fit, held)
    while fit or held:
        for group in groups:
            if group:
                out.append(group.pop(0))
    return out


def next_tasks(d: Design, led: Ledger, lammps: bool = True,
               extra: Callable[[Design, Ledger], list[Task]] | None = None) -> list[Task]:
    """Every task that can run now, in the atlas's order (module docstring): theory, pilots,
    then scene by scene in :func:`scene_order` the cheap EDMD and DSMC settings, the reference
    rounds, the cheap LAMMPS settings and ``extra`` (tasks whose priority starts with a scene's
    name: the planner's recommendations on that held-out scene); then the dear LAMMPS
    settings."""
    per_scene = {sc: scene_tasks(sc, d, led) for sc in d.scenes}
    tasks: list[Task] = []
    for i, sc in enumerate(d.scenes):
        st = per_scene[sc]
        tasks += [Task(t.method, t.scene, t.what, (0, i)) for t in st["theory"]]
        tasks += [Task(t.method, t.scene, t.what, (1, i)) for t in st["pilot"]]
    order = scene_order(d, led)
    for i, sc in enumerate(order):
        st = per_scene[sc]
        if st["pilot"]:
            continue
        tasks += [Task(t.method, t.scene, t.what, (3, i, 0, j)) for j, t in enumerate(st["cheap"])]
        tasks += [Task(t.method, t.scene, t.what, (3, i, 1, j))
                  for j, t in enumerate(st["reference"])]
        if lammps:  # the dear LAMMPS settings (stiff or small dt) after every reference
            tasks += [Task(t.method, t.scene, t.what,
                           (3, i, 2, j) if _cheap_lammps(t.scene) else (5, i, j))
                      for j, t in enumerate(st["lammps"])]
    if extra is not None:  # after the block of their scene (priority = (scene name, j))
        at = {sc.name: i for i, sc in enumerate(order)}
        tasks += [Task(t.method, t.scene, t.what, (3, at.get(t.priority[0], len(order)), 3)
                       + tuple(t.priority[1:])) for t in extra(d, led)]
    return sorted(tasks, key=lambda t: t.priority)


def _cheap_lammps(s: dict) -> bool:
    """LAMMPS settings whose steps per strain are at most those of k = 1e5 at t_c/50."""
    return s["stiffness"] * (s["dt_fraction"] / 50.0) ** 2 <= 1e5 * (1 + 1e-9)


def run_task(t: Task, store: Store, checkpoint_every: float | None = None) -> dict[str, Any]:
    """Run one task into the store; returns a summary ``{"key", "outcome", "reason"}``.

    A resumable method goes through the sweep's point runner (lock, checkpoint, failure
    handling); the others are run here under the point's lock, and the inputs their documents
    add to the scene (LAMMPS writes its derived time step, block strain …) are moved to
    ``diagnostics.scene_derived``, so that the document's scene hashes to its store key."""
    from hybridshear.sweep.point import failed_document, run_point
    m = methods.get(t.method)
    if m.resumable:
        return run_point(t.method, t.scene, str(store.root), checkpoint_every=checkpoint_every)
    key = t.key
    with store.lock(key) as mine:
        if not mine:
            return {"key": key, "outcome": "busy"}
        if store.read(key) is not None:
            return {"key": key, "outcome": "done"}
        started = time.time()
        try:
            fields = set(_fields(m.scene_class))
            sc = m.scene_class(**{k: v for k, v in t.scene.items() if k in fields})
            doc = dict(m.run(sc, progress=False))
        except Exception as exc:  # a crash is a failed point with its reason
            doc = dict(failed_document(t.method, t.scene, f"{type(exc).__name__}: {exc}",
                                       started))
        extra = {k: v for k, v in (doc.get("scene") or {}).items() if k not in t.scene}
        doc["scene"] = dict(t.scene)
        doc.setdefault("diagnostics", {})["scene_derived"] = extra
        store.write(key, doc)
        with contextlib.suppress(FileNotFoundError):
            store.lock_path(key).unlink()
        return {"key": key, "outcome": doc["status"], "reason": doc.get("reason")}


def _fields(cls) -> list[str]:
    import dataclasses
    return [f.name for f in dataclasses.fields(cls)]


#: collisions per particle between two checkpoints of a running EDMD point (under a minute of a
#: reference run at N = 4000): an interrupted or killed atlas loses at most that much
CHECKPOINT_EVERY = 2000.0


def run_all(d: Design, store: Store, *, lammps: bool = True, deadline: float | None = None,
            log: Callable[[str], None] = print,
            extra: Callable[[Design, Ledger], list[Task]] | None = None,
            poll_s: float = 10.0) -> int:
    """Run the atlas's tasks one at a time until none is left (or ``deadline``, a
    ``time.time()``); returns the number of points run.

    Several processes may run it on one store (one per core): a task whose lock another
    process holds is passed over for the next ready one, and when every ready task is held
    elsewhere the process waits ``poll_s`` and looks again (the tasks that follow depend on
    the held ones)."""
    led = Ledger(store)
    if led.bad:
        log(f"atlas: {len(led.bad)} unusable document(s) in the store skipped (a point of "
            f"the atlas whose document it was runs again; the file goes to store/quarantine), "
            f"e.g. {led.bad[0].line()}")
    n = 0
    held: set[str] = set()
    while deadline is None or time.time() < deadline:
        tasks = next_tasks(d, led, lammps, extra)
        if not tasks:
            break
        free = [t for t in tasks if t.key not in held]
        if not free:
            time.sleep(poll_s)
            held.clear()
            continue
        t = free[0]
        t0 = time.time()
        summ = run_task(t, store, checkpoint_every=CHECKPOINT_EVERY)
        led.refresh(t.key)
        if summ.get("outcome") == "busy":
            held.add(t.key)
            continue
        n += 1
        log(f"{time.strftime('%H:%M:%S')} {t.what}: {summ.get('outcome')} "
            f"({time.time() - t0:.0f} s wall; {len(tasks) - 1} ready)")
    return n


# --------------------------------------------------------------------------- the reference --
def extrapolate(ns: list[int], vals: list[float], errs: list[float]) -> dict[str, float]:
    """Weighted least squares v(N) = v∞ + b/N: v∞, its standard error, b, χ² and its dof.

    With two sizes the line goes through both; with one, v∞ is that value (b = 0)."""
    x = 1.0 / np.asarray(ns, float)
    y = np.asarray(vals, float)
    s = np.maximum(np.asarray(errs, float), 1e-300)
    if x.size == 1:
        return {"value": float(y[0]), "error": float(s[0]), "slope": 0.0, "slope_err": math.nan,
                "chi2": 0.0, "dof": 0}
    w = 1.0 / s ** 2
    a = np.array([[np.sum(w), np.sum(w * x)], [np.sum(w * x), np.sum(w * x * x)]])
    b = np.array([np.sum(w * y), np.sum(w * x * y)])
    cov = np.linalg.inv(a)
    v0, slope = cov @ b
    chi2 = float(np.sum(w * (y - v0 - slope * x) ** 2))
    return {"value": float(v0), "error": float(math.sqrt(cov[0, 0])), "slope": float(slope),
            "slope_err": float(math.sqrt(cov[1, 1])), "chi2": chi2, "dof": int(x.size - 2)}


#: smallest χ² probability of the 1/N line through the sizes for a converged reference: below it
#: the sizes do not lie on v∞ + b/N (a box near a finite-size breakdown, say), and the intercept's
#: error says nothing
FIT_P_MIN = 1e-3


def fit_p(fit: dict[str, Any]) -> float:
    """P(χ² ≥ the fit's χ²) for its degrees of freedom; nan without any (two sizes or one)."""
    from scipy.stats import chi2
    return float(chi2.sf(fit["chi2"], fit["dof"])) if fit.get("dof", 0) > 0 else math.nan


def extrapolate2(ns: list[int], vals: list[float], errs: list[float]) -> dict[str, float]:
    """Weighted least squares v(N) = v∞ + b/N + c/N² (at least three sizes): v∞, its standard
    error, b, c, χ² and its dof (sizes − 3)."""
    x = 1.0 / np.asarray(ns, float)
    y = np.asarray(vals, float)
    w = 1.0 / np.maximum(np.asarray(errs, float), 1e-300) ** 2
    a = np.vstack([np.ones_like(x), x, x * x]).T
    cov = np.linalg.inv(a.T @ (a * w[:, None]))
    coef = cov @ (a.T @ (w * y))
    chi2 = float(np.sum(w * (y - a @ coef) ** 2))
    return {"value": float(coef[0]), "error": float(math.sqrt(cov[0, 0])),
            "slope": float(coef[1]), "slope_err": float(math.sqrt(cov[1, 1])),
            "curvature": float(coef[2]), "chi2": chi2, "dof": int(x.size - 3)}


@functools.lru_cache(maxsize=None)
def critical_length(phi: float, e_n: float) -> tuple[float, str]:
    """(L_c, where it comes from): the smallest critical box side (d) of uniform shear flow
    known for (φ, e_n) — the stability map's measured size (or its measured upper bound), the
    linear stability along y and z (:func:`box_limit` without the safety factor); inf where
    neither knows an instability."""
    lim, why = box_limit(phi, e_n)
    return (lim / BOX_SAFETY if math.isfinite(lim) else math.inf), why


def _rise_steepening(ns: list[int], vals: list[float], errs: list[float], fit: dict
                     ) -> tuple[float, float] | None:
    """(1/N chord between the two largest boxes, between the two smallest) where ``vals`` lie
    off their v∞ + b/N line (χ² probability below :data:`FIT_P_MIN`), rise from the smallest
    box to the largest by more than :data:`RESOLVED_SIGMA` combined errors and rise ever
    faster with L (the chord steepens toward 1/N → 0); None otherwise."""
    if len(ns) < 3 or not fit.get("fit_p", 1.0) < FIT_P_MIN:
        return None
    o = np.argsort(ns)
    n_, v, e = (np.asarray(a, float)[o] for a in (ns, vals, errs))
    x = 1.0 / n_
    if not v[-1] - v[0] > RESOLVED_SIGMA * math.hypot(e[-1], e[0]):
        return None
    hi = (v[-1] - v[-2]) / (x[-1] - x[-2])
    lo = (v[1] - v[0]) / (x[1] - x[0])
    return (hi, lo) if hi < lo else None


def finite_box_evidence(ns: list[int], vals: list[float], errs: list[float], fit: dict,
                        phi: float, lc: float) -> str | None:
    """Why the sizes ``ns`` of a scene have no infinite-box limit, or None.

    Uniform shear flow beyond the critical size L_c is not homogeneous (the shear and heat
    modes of wavelength L grow), so an infinite box has no homogeneous state to extrapolate to;
    below L_c the soft mode is ever less damped as L nears L_c and its fluctuations heat the box.
    A scene is read so when (i) an instability is known (L_c finite: the stability map or the
    linear theory), (ii) its temperatures lie off the v∞ + b/N line (χ² probability below
    :data:`FIT_P_MIN`), (iii) T rises with L beyond :data:`RESOLVED_SIGMA` combined errors from
    the smallest box to the largest and (iv) ever faster: the 1/N slope between the two largest
    boxes is steeper than between the two smallest (an ordinary finite-size series flattens as
    1/N → 0; a box nearing its instability steepens).  (:func:`no_limit_evidence` adds the
    scenes whose critical size only the unsheared heat mode or a broken box of their own gives.)"""
    if not math.isfinite(lc):
        return None
    chords = _rise_steepening(ns, vals, errs, fit)
    if chords is None:
        return None
    hi, lo = chords
    v = np.asarray(vals, float)[np.argsort(ns)]
    ls = [box_side(int(m), phi) for m in sorted(ns)]
    return (f"T rises with L ({', '.join(f'{t:.4g}' for t in v)} at L = "
            f"{', '.join(f'{q:.1f}' for q in ls)}), ever faster toward L_c = {lc:.1f} "
            f"(1/N slope {hi:.3g} between the two largest boxes against {lo:.3g} between the "
            f"two smallest; χ² {fit['chi2']:.3g} for the 1/N line): no infinite-box limit")


#: the slow-mode signature of a box nearing its instability: N·c·σ_rel² of T (the variance of
#: the box-mean temperature times the particle collisions behind it, constant for a homogeneous
#: box, since the variance of an intensive mean falls as 1/(N c)) grows by at least this factor
#: from the smallest box in use to the largest.  Measured (atlas store, 1240 documents): ×17 and
#: ×41 at φ 0.1 e_n 0.8 and 0.7 (USF critical size known), ×20 and ×8.2 at φ 0.2 e_n 0.7 and
#: 0.8; at most ×5.6 in the scenes whose 1/N line passes (φ 0.05 e_n 0.7), flat within ×1.4 at
#: φ 0.6.  (The ratio of two block-variance estimates of 20 blocks scatters by ≈ ±45 %.)
SLOW_MODE_GROWTH = 4.0


def slow_mode_growth(ns: list[int], docs: dict[int, dict]) -> float:
    """N·c·σ_rel(T)² of the largest size in ``ns`` over that of the smallest (``docs``: the
    document each size enters the fit with, its ``produce`` the summed production of the
    runs averaged); nan where either is missing."""
    def amp(n):
        v, e = value(docs[n], "T")
        if not (math.isfinite(v) and v and math.isfinite(e) and e > 0):
            return math.nan
        return n * float(docs[n]["scene"]["produce"]) * (e / v) ** 2
    lo, hi = amp(min(ns)), amp(max(ns))
    return hi / lo if lo > 0 else math.nan


@functools.lru_cache(maxsize=None)
def heat_mode_length(phi: float, e_n: float) -> float:
    """L_c (d) of the heat (clustering) mode of the unsheared homogeneous cooling state at
    α = e_n (:func:`hybridshear.theory.hcs_stability.critical_sizes`), inf where none."""
    from hybridshear.theory.hcs_stability import critical_sizes
    try:
        return float(critical_sizes(e_n, min(phi, 0.58))[1])
    except ValueError:
        return math.inf


def instability_length(sc: AtlasScene, dropped: dict[int, str]) -> tuple[float, str]:
    """(L_c, where it comes from) that a scene with the slow-mode signature is judged against:
    the smallest of the critical size of uniform shear flow (:func:`critical_length`), the
    side of the smallest box of the scene dropped as not homogeneous in a density or
    temperature amplitude (a measured upper bound, ``dropped`` from :func:`size_plan`) and the
    heat-mode critical size of the unsheared cooling state (:func:`heat_mode_length`; smooth
    spheres).  The last two are no critical sizes of the sheared flow (the shear stabilises
    the heat mode: the dense scenes' boxes exceed it with their 1/N lines intact), so they
    count only with the box's own evidence (:func:`no_limit_evidence`)."""
    cands = []
    lc, why = critical_length(sc.phi, sc.e_n)
    if math.isfinite(lc):
        cands.append((lc, why))
    for n, reason in dropped.items():
        if reason.startswith("not homogeneous"):
            cands.append((box_side(n, sc.phi), f"N = {n} not homogeneous (measured)"))
    if not sc.rough:
        lh = heat_mode_length(sc.phi, sc.e_n)
        if math.isfinite(lh):
            cands.append((lh, f"heat mode of the unsheared cooling state {lh:.1f}"))
    return min(cands) if cands else (math.inf, "no instability known")


def no_limit_evidence(sc: AtlasScene, ns: list[int], docs: dict[int, dict], fit: dict,
                      dropped: dict[int, str]) -> tuple[str, float, str] | None:
    """Why the sizes ``ns`` of ``sc`` (T fit ``fit``, documents ``docs``) have no valid
    infinite-box limit although no critical size of uniform shear flow is known, or None:
    (why, L_c, its source); L_c inf where none is computed at all.

    The box's own evidence: T off its 1/N line, rising beyond :data:`RESOLVED_SIGMA` and ever
    faster with L (as :func:`finite_box_evidence`), and a slow mode growing with L (N·c·σ² of
    T up by :data:`SLOW_MODE_GROWTH`: :func:`slow_mode_growth`).  With it, the critical size is
    the smallest of :func:`instability_length` (the unsheared heat mode: φ 0.2 e_n 0.7, L_c
    16.9, crossed between N 1372 and 2916, where T starts to rise fast)."""
    chords = _rise_steepening(ns, fit["size_values"], fit["size_errors"], fit)
    if chords is None:
        return None
    growth = slow_mode_growth(ns, docs)
    if not growth >= SLOW_MODE_GROWTH:
        return None
    lc, src = instability_length(sc, dropped)
    hi, lo = chords
    v = np.asarray(fit["size_values"], float)[np.argsort(ns)]
    ls = [box_side(int(m), sc.phi) for m in sorted(ns)]
    why = (f"T rises with L ({', '.join(f'{t:.4g}' for t in v)} at L = "
           f"{', '.join(f'{q:.1f}' for q in ls)}) ever faster (1/N slope {hi:.3g} between the "
           f"two largest boxes against {lo:.3g} between the two smallest; χ² {fit['chi2']:.3g} "
           f"for the 1/N line) and a slow mode grows with L (N·c·σ² of T ×{growth:.3g} from "
           f"the smallest box to the largest)"
           + (f"; L_c = {lc:.1f} ({src})" if math.isfinite(lc) else
              "; no critical size computed") + ": no infinite-box limit")
    return why, lc, src


KIND_LINE = "1/N extrapolation"
KIND_QUADRATIC = "1/N + 1/N² extrapolation"
KIND_FINITE = "finite box"


def reference(sc: AtlasScene, d: Design, led: Ledger, _base: bool = False
              ) -> dict[str, dict[str, Any]]:
    """Per observable the reference of ``sc`` with the sizes used, their production lengths,
    the failed checks of warning runs and the CPU seconds; {} while no size has a usable run.

    Its kind (``reference_kind``): the v∞ + b/N extrapolation (:func:`extrapolate`) of the sizes
    in use; with four sizes or more whose 1/N line fails (χ² probability below
    :data:`FIT_P_MIN`) and a v∞ + b/N + c/N² fit that passes, that fit (:func:`extrapolate2`);
    and where the scene has no infinite-box limit (:func:`finite_box_evidence`, judged on T) the
    finite box: the largest size in use (below :data:`BOX_SAFETY` L_c by construction), its own
    value and error, no extrapolation, converged only once a run of that size judged its mode
    samples homogeneous (a probe is planned where none did).  ``L_over_Lc`` is the largest box
    used over L_c (0 where no instability is known)."""
    return _memo(led, ("reference", sc, id(d), _base), lambda: _reference(sc, d, led, _base))


def _reference(sc: AtlasScene, d: Design, led: Ledger, _base: bool) -> dict[str, dict[str, Any]]:
    docs = reference_docs(sc, d, led, _base)
    if not docs:
        return {}
    ns = sorted(docs)
    _, dropped = size_plan(sc, d, led)
    used = sizes_in_use(sc, d, led, _base)
    cpu = sum(float(x["cost"].get("cpu_s") or 0.0) for n in sorted(set(used) | set(dropped))
              for x in size_docs(sc, n, d, led))
    warn = sorted({c["name"] for n in ns for c in docs[n].get("checks", [])
                   if c.get("passed") is False})
    lc, lc_why = critical_length(sc.phi, sc.e_n)
    fits = {}
    for k in OBSERVABLES:
        vs = [value(docs[n], k) for n in ns]
        keep = [i for i, (v, e) in enumerate(vs) if math.isfinite(v)]
        if not keep:
            continue
        fit = extrapolate([ns[i] for i in keep], [vs[i][0] for i in keep],
                          [vs[i][1] for i in keep])
        fit.update(sizes=[ns[i] for i in keep], produce=[docs[ns[i]]["scene"]["produce"]
                                                        for i in keep],
                   size_values=[vs[i][0] for i in keep], size_errors=[vs[i][1] for i in keep],
                   n_sizes=len(keep), cpu_s=cpu, failed_checks=warn,
                   planned_sizes=used,
                   dropped_sizes=" | ".join(f"N={n} {why}" for n, why in sorted(dropped.items())))
        fit["fit_p"] = fit_p(fit)
        fit["reference_kind"] = KIND_LINE
        fits[k] = fit
    t = fits.get("T")   # the physics first: a box nearing its instability is no curvature
    why_fb = (finite_box_evidence(t["sizes"], t["size_values"], t["size_errors"], t, sc.phi, lc)
              if t else None)
    lc_fb, n_lim, why_none = lc, math.inf, None
    if t and not why_fb:   # no critical size of USF known: the box's own evidence
        ev = no_limit_evidence(sc, t["sizes"], docs, t, dropped)
        if ev is not None:
            why, lc_ev, _ = ev
            below = [n for n in t["sizes"] if box_side(n, sc.phi) <= BOX_SAFETY * lc_ev]
            if below and math.isfinite(lc_ev):   # the reference box stays below BOX_SAFETY L_c, as box_limit keeps it
                lc_fb, n_lim = lc_ev, max(below)
                why_fb = (why + f"; the reference is the largest box below {BOX_SAFETY:g} L_c, "
                          f"N = {n_lim}")
            else:
                why_none = (why + ("" if not math.isfinite(lc_ev) else
                                   f"; no box in use below {BOX_SAFETY:g} L_c")
                            + ": no infinite-box reference")
    for k, fit in fits.items():
        if not (why_fb or why_none) and fit["n_sizes"] >= 4 and fit["fit_p"] < FIT_P_MIN:
            q = extrapolate2(fit["sizes"], fit["size_values"], fit["size_errors"])
            if fit_p(q) >= FIT_P_MIN:
                fit.update(line_value=fit["value"], line_error=fit["error"], value=q["value"],
                           error=q["error"], slope=q["slope"], slope_err=q["slope_err"],
                           curvature=q["curvature"], chi2=q["chi2"], dof=q["dof"],
                           fit_p=fit_p(q), reference_kind=KIND_QUADRATIC)
        if why_fb and any(n <= n_lim for n in fit["sizes"]):
            n_ref = max(n for n in fit["sizes"] if n <= n_lim)
            i = fit["sizes"].index(n_ref)
            known = homogeneity_known(sc, n_ref, d, led)
            fit.update(line_value=fit["value"], line_error=fit["error"],
                       value=fit["size_values"][i], error=fit["size_errors"][i],
                       reference_kind=KIND_FINITE, reference_size=n_ref,
                       homogeneity_verified=known, finite_box_why=why_fb,
                       L_over_Lc=box_side(n_ref, sc.phi) / lc_fb)
            fit["rel_error"] = abs(fit["error"] / fit["value"]) if fit["value"] else math.nan
            fit["converged"] = bool(known and fit["rel_error"] <= d.target * (1 + 1e-9))
        else:
            fit["rel_error"] = abs(fit["error"] / fit["value"]) if fit["value"] else math.nan
            fit["L_over_Lc"] = box_side(max(fit["sizes"]), sc.phi) / lc
            fit["converged"] = bool(fit["n_sizes"] >= min(3, d.n_sizes)
                                    and fit["rel_error"] <= d.target * (1 + 1e-9)
                                    and not fit["fit_p"] < FIT_P_MIN and not why_none)
            if why_none:
                fit["finite_box_why"] = why_none
    return fits


REFERENCE_COLUMNS = ("phi", "e_n", "e_t", "observable", "value", "error", "rel_error", "n_sizes",
                     "converged", "sizes", "produce", "size_values", "size_errors", "slope",
                     "chi2", "dof", "fit_p", "cpu_s", "failed_checks", "planned_sizes",
                     "dropped_sizes", "reference_kind", "L_over_Lc", "reference_size",
                     "homogeneity_verified", "line_value", "line_error", "finite_box_why")


def reference_rows(d: Design, led: Ledger) -> list[dict[str, Any]]:
    rows = []
    for sc in d.scenes:
        for k, f in reference(sc, d, led).items():
            r = {"phi": sc.phi, "e_n": sc.e_n, "e_t": sc.e_t, "observable": k}
            for c in REFERENCE_COLUMNS[4:]:
                v = f.get(c)
                r[c] = " ".join(f"{x:.7g}" if isinstance(x, float) else str(x) for x in v) \
                    if isinstance(v, list) else v
            rows.append(r)
    return rows


# ----------------------------------------------------------------------------- the points ---
def _load_dsmc_bias(path: Path = DSMC_BIAS_JSON) -> dict:
    import json
    try:
        return json.loads(path.read_text()).get("points", {})
    except (OSError, ValueError):
        return {}


def dsmc_dt_bias(bias: dict, phi: float, e_n: float, dt: float, key: str) -> float:
    """The DSMC time-step bias (relative) of ``key`` at δt from ``bias.json``; nan where it was
    not measured (its fit X0 + b δt or X0 + b δt² scaled from δt = 0.1)."""
    p = bias.get(f"alpha={e_n:g},phi={phi:g}", {}).get(key)
    if not p:
        return math.nan
    power = 2.0 if p.get("fit") == "dt2" else 1.0
    return float(p["dt_bias_rel_at_0.1"]) * (dt / 0.1) ** power


_LABEL = {
    "edmd": lambda s: f"EDMD N={s['n_particles']} c={s['produce']:g}",
    "dsmc": lambda s: f"DSMC N={s['n_particles']} δt={s['dt']:g}",
    "lammps": lambda s: f"LAMMPS k={s['stiffness']:.0e} t_c/{s['dt_fraction']:g}",
    "theory": lambda s: "theory (Enskog, Gaussian)",
}


def scene_points(sc: AtlasScene, d: Design, led: Ledger) -> list[tuple[str, str, dict, bool]]:
    """(method, label, document or a stub, is_reference_run) of every point of ``sc`` in the
    store (a point not yet run is left out)."""
    out = []
    if not sc.rough:
        doc = led.get(theory_scene(sc))
        if doc:
            out.append(("theory", _LABEL["theory"]({}), doc, False))
    for n in sorted(set(reference_sizes(sc, d)) | set(all_reference_sizes(sc, d, led))):
        seen = set()
        for s in reference_chain(sc, n, d, led)[0]:
            doc = led.get(s)
            if doc:
                seen.add(id(doc))
                out.append(("edmd", _LABEL["edmd"](s) + " (ref. size)", doc, True))
        pr = probe_scene(sc, n, d, led)
        doc = led.get(pr) if pr is not None else None
        if doc:
            seen.add(id(doc))
            out.append(("edmd", _LABEL["edmd"](pr) + " (homogeneity probe)", doc, True))
        for doc in size_docs(sc, n, d, led):   # top-up runs, runs of earlier plans
            if id(doc) not in seen:
                seen.add(id(doc))
                out.append(("edmd", _LABEL["edmd"](doc["scene"]) + " (ref. size)", doc, True))
    for s in d.edmd:
        sd = edmd_scene(sc, s["n"], s["equilibrate"], s["produce"],
                        _seed(sc, "edmd", s["n"], s["produce"]), 20)
        doc = led.get(sd)
        if doc:
            out.append(("edmd", _LABEL["edmd"](sd), doc, False))
    if not sc.rough:
        for s in d.dsmc:
            sd = dsmc_scene(sc, s)
            doc = led.get(sd)
            if doc:
                out.append(("dsmc", _LABEL["dsmc"](sd), doc, False))
    rate = pilot_rate(sc, d, led)
    if rate is not None:
        for s in d.lammps:
            sd = lammps_scene(sc, s, d, rate)
            doc = led.get(sd)
            if doc:
                out.append(("lammps", _LABEL["lammps"](sd), doc, False))
    return out


def judged_against(r: dict, method: str, n: int | None) -> tuple[float, float, bool]:
    """(reference value, its error, comparable) a point of ``method`` at N particles is judged
    against, from the reference ``r`` of one observable.

    A 1/N-extrapolated reference judges every point.  A finite-box reference (no infinite-box
    limit) is a property of its box: a point of a spatial method (registry ``spatial``: EDMD,
    LAMMPS) is compared with the reference size of its own N (that size's value and error) and
    with nothing where the reference has no run of its N; DSMC and theory model an infinite
    homogeneous system, which this scene does not have, so their difference from the reference
    box is given (``sys``, ``z``) but it is not their error alone (the box's own finite-size
    excess is in it) and judges nothing (``bound`` nan)."""
    rv, re_ = r.get("value", math.nan), r.get("error", math.nan)
    if r.get("reference_kind") != KIND_FINITE:
        return rv, re_, True
    if methods.get(method).spatial:   # a box of N particles: comparable at its own N
        sizes = list(r.get("sizes") or [])
        if n in sizes:
            i = sizes.index(n)
            return r["size_values"][i], r["size_errors"][i], True
        return math.nan, math.nan, False
    return rv, re_, False


def failed_checks(doc: dict) -> str:
    return " ".join(c["name"] for c in doc.get("checks", []) if c.get("passed") is False)


def point_rows(sc: AtlasScene, d: Design, led: Ledger, ref: dict | None = None,
               bias: dict | None = None) -> list[dict[str, Any]]:
    """One row per (point, observable) of ``sc``: the value and its standard error, the reference,
    ``sys`` = value/ref − 1 (systematic part), ``stat`` = σ/ref (statistical part), ``z`` =
    (value − ref)/√(σ² + σ_ref²), ``resolved`` (|z| > :data:`RESOLVED_SIGMA`), ``bound`` =
    |sys| + REACH_SIGMA·stat, cost and status; DSMC rows add the time-step part of bias.json."""
    ref = reference(sc, d, led) if ref is None else ref
    bias = _load_dsmc_bias() if bias is None else bias
    rows = []
    for method, label, doc, is_ref in scene_points(sc, d, led):
        status = doc.get("status", "failed")
        base = {"phi": sc.phi, "e_n": sc.e_n, "e_t": sc.e_t, "scene": sc.name, "method": method,
                "setting": label, "reference_run": is_ref, "status": status,
                "reason": (doc.get("reason") or "")[:200], "failed_checks": failed_checks(doc),
                "cpu_s": float(doc.get("cost", {}).get("cpu_s") or math.nan),
                "n_particles": doc["scene"].get("n_particles"),
                "produce": doc["scene"].get("produce"),
                "equilibrate": doc["scene"].get("equilibrate"), "dt": doc["scene"].get("dt"),
                "stiffness": doc["scene"].get("stiffness"),
                "equilibrate_strain": doc["scene"].get("equilibrate_strain"),
                "produce_strain": doc["scene"].get("produce_strain"),
                "dt_fraction": doc["scene"].get("dt_fraction"),
                "Q6": (doc.get("observables") or {}).get("Q6")}
        for k in OBSERVABLES:
            v, e = value(doc, k) if usable(doc) else (math.nan, math.nan)
            r = ref.get(k, {})
            rv, re_, comparable = judged_against(r, method, doc["scene"].get("n_particles"))
            row = dict(base, observable=k, value=v, error=e, ref=rv, ref_error=re_,
                       ref_converged=r.get("converged", False),
                       reference_kind=r.get("reference_kind", ""), comparable=comparable)
            ok = math.isfinite(v) and math.isfinite(rv) and rv != 0
            row["sys"] = v / rv - 1.0 if ok else math.nan
            row["stat"] = abs(e / rv) if ok else math.nan
            comb = math.hypot(e, re_) if ok else math.nan
            row["z"] = (v - rv) / comb if ok and comb > 0 else math.nan
            row["resolved"] = bool(ok and math.isfinite(row["z"]) and abs(row["z"]) >
                                   RESOLVED_SIGMA)
            row["bound"] = (abs(row["sys"]) + REACH_SIGMA * row["stat"] if ok and comparable
                            else math.nan)
            row["dsmc_dt_bias"] = (dsmc_dt_bias(bias, sc.phi, sc.e_n, float(doc["scene"]["dt"]),
                                                k) if method in _HAS_DT_BIAS else math.nan)
            rows.append(row)
    return rows


_HAS_DT_BIAS = {"dsmc": True}
POINT_COLUMNS = ("phi", "e_n", "e_t", "scene", "method", "setting", "reference_run", "status",
                 "failed_checks", "reason", "cpu_s", "n_particles", "produce", "equilibrate", "dt",
                 "stiffness", "equilibrate_strain", "produce_strain",
                 "dt_fraction", "Q6", "observable", "value", "error", "ref", "ref_error",
                 "ref_converged", "reference_kind", "comparable", "sys", "stat", "z",
                 "resolved", "bound", "dsmc_dt_bias")




def cheapest(rows: list[dict[str, Any]], tol: float) -> dict[str, Any] | None:
    """The cheapest non-reference point of one scene whose ``bound`` ≤ ``tol`` for all five
    atlas observables, or None (whether the reference is precise enough to judge ``tol`` is the
    caller's: :data:`REF_MARGIN`)."""
    by: dict[str, list[dict]] = {}
    for r in rows:
        if not r["reference_run"]:
            by.setdefault(r["setting"], []).append(r)
    best = None
    for label, rs in by.items():
        if len(rs) < len(OBSERVABLES):
            continue
        if all(math.isfinite(r["bound"]) and r["bound"] <= tol for r in rs) and \
                rs[0]["status"] == "ok":
            if best is None or rs[0]["cpu_s"] < best["cpu_s"]:
                best = {"setting": label, "method": rs[0]["method"], "cpu_s": rs[0]["cpu_s"],
                        "bound": max(r["bound"] for r in rs)}
    return best


def write_csv(rows: list[dict], path: Path, columns: Iterable[str]) -> None:
    cols = list(columns)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.8g}" if isinstance(v, float) else v) for k, v in r.items()
                        if k in cols})


# ------------------------------------------------------------------------------ the cost -----
def cost_summary(d: Design, led: Ledger, lammps: bool = True) -> dict[str, Any]:
    """CPU seconds spent (every document in the store) and an estimate of what remains: the
    references from their pilots (:func:`reference_estimate`), the EDMD settings at the scene
    pilot's cost per particle collision, the other settings at the median CPU seconds of the same
    setting where it already ran; ``scene_order`` is the order of the scenes after the pilots
    (cheapest remaining reference first) with their estimates."""
    spent = sum(float(x.get("cost", {}).get("cpu_s") or 0.0) for x in led.docs.values())
    done_by: dict[str, list[float]] = {}
    done = 0
    for sc in d.scenes:
        for method, label, doc, is_ref in scene_points(sc, d, led):
            done += 1
            if not is_ref:
                done_by.setdefault(label, []).append(float(doc["cost"].get("cpu_s") or 0.0))
    remain_ref = 0.0
    remain_other = 0.0
    unknown = 0
    planned = 0
    order = []
    remain_top = 0.0
    for sc in d.scenes:
        chain_part, top_part = reference_estimate_parts(sc, d, led)
        est = chain_part + top_part
        remain_ref += est
        remain_top += top_part
        st = scene_tasks(sc, d, led)
        pilot = None
        sizes = reference_sizes(sc, d)
        if sizes:
            pilot = led.get(edmd_scene(sc, sizes[0], d.ref_equilibrate, d.pilot_produce,
                                       _seed(sc, sizes[0], 0), d.n_blocks))
        other = 0.0
        for stage in ("cheap", "lammps", "theory"):
            for t in st[stage]:
                planned += 1
                label = _LABEL[t.method](t.scene)
                if t.method in _PER_COLLISION and usable(pilot):
                    other += kappa(pilot) * t.scene["n_particles"] * (
                        t.scene["equilibrate"] + t.scene["produce"])
                elif label in done_by:
                    other += float(np.median(done_by[label]))
                else:
                    unknown += 1
        if lammps and pilot_rate(sc, d, led) is None:
            unknown += len(d.lammps)
            planned += len(d.lammps)
        remain_other += other
        planned += sum(1 for n in sizes if not reference_chain(sc, n, d, led)[2])
        order.append((sc.name, est, other))
    order.sort(key=lambda x: x[1])
    return {"spent_cpu_s": spent, "remaining_reference_cpu_s": remain_ref,
            "remaining_topup_cpu_s": remain_top,
            "remaining_other_cpu_s": remain_other, "points_done": done,
            "points_still_planned": planned, "points_of_unknown_cost": unknown,
            "documents": len(led.docs),
            "scene_order": [{"scene": n, "reference_cpu_s": e, "settings_cpu_s": o}
                            for n, e, o in order]}


_PER_COLLISION = {"edmd": True}
