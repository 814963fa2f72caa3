"""The dynamics of seed 001 (Kumaran 2009) by EDMD: trajectories, their analysis and the checks.

The library side of ``workflows/kumaran2009_dynamics.py`` (which declares the points, the figures
and the report):

* :class:`Point` — one trajectory (state point, kind "D" for MSD + F_s or "fine" for the VACF, the
  figures it feeds); :func:`point_scene` — its identity in the sweep store (the EDMD scene plus
  the trajectory protocol, hashed by :func:`hybridshear.sweep.scene_hash`);
* :func:`run_point` — one point of the store, both stages: equilibrate, write the production
  trajectory ``trajectories/NAME.h5``, analyse it and store the result document with its analysis
  (``diagnostics.analysis``) under the store's lock (resumable: a stored point is not rerun);
* :func:`melt_start` — a fluid start where the FCC lattice stays crystalline (``Point.start =
  "melt"``): the lattice sheared as an inelastic fluid, then relaxed at the point's own e_n; the
  VACF windows of such a run count until the first that orders (:func:`_window_order`), and
  replicas of one state are pooled (:func:`pooled_vacf`);
* :func:`is_valid` and :func:`point_reason` — whether a point counts (ok, or ordered where the
  paper shows ordering, ``Point.ordered``) and, if it is not plainly ok, why (never None);
* :func:`analyse_point` — the stored analysis (re-made from the trajectory when the analysis
  version changed and the trajectory is at hand); :mod:`hybridshear.analysis` (``msd``, ``isf``,
  ``vacf``) does the work;
* :func:`check_isf_vs_msd`, :func:`check_advection`, :func:`check_enskog` — two independent
  routes to one number each (D from the MSD and from F_s; |F_s(k_x)| against advection; D against
  Enskog/Speedy and Green–Kubo), collected by :func:`run_checks`;
* :func:`write_csv` (``diffusion.csv``) and :func:`run_workflow` (run, analyse, check, draw, write).
"""
from __future__ import annotations

import contextlib
import csv
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridshear.edmd.scene import Scene
from hybridshear.io.result import cpu_seconds
from hybridshear.io.trajectory import open_trajectory
from hybridshear.sweep.store import Store, scene_hash
from hybridshear.theory import enskog_self_diffusion, speedy_self_diffusion
from hybridshear.workflow.protocol import run_points

#: the sweep store (one result document per point, with its analysis) and the trajectories,
#: inside the output folder
STORE, TRAJECTORIES = "store", "trajectories"
#: bump when the stored analysis changes meaning
ANALYSIS_VERSION = 5
#: older cache versions still valid for points that do not draw F_s(k_x) (fig. 11): version 3
#: predates the per-origin reference of the flow-direction F_s (hybridshear.analysis.isf);
#: version 4 but for a melted start that it failed (a replica then needed two fluid windows)
_COMPATIBLE = {3: lambda p, a: "fig11" not in p.figs and p.start == "fcc",
               4: lambda p, a: p.start == "fcc" or a.get("status") != "failed"}
#: seed 001 Table 1, φ_max without overlaps (the D families are run up to it)
#: the (e_n, e_t) families of Figs 6–8
D_FAMILIES = [(0.95, -1.0), (0.80, -1.0), (0.60, -1.0), (0.95, 1.0), (0.80, 1.0), (0.60, 1.0)]
#: seed 001 fig. 10/11/12 wavenumbers (k = 2πn/L for N = 500)
PAPER_K = {"fig10_phi0.45": 0.752652, "fig10_phi0.50": 0.779555, "phi0.57": 0.814358,
           "phi0.55": 0.80477, "phi0.50": 0.77955}
#: the VACF windows (default): each window's VACF is one block of the average
VACF_WINDOWS = 4
#: the order of the φ passes of the sweeps
#: blocks of the MSD / F_s errors
N_BLOCKS = 5


@dataclass(frozen=True)
class Point:
    """One trajectory: the state point, its kind and the figures it feeds."""

    phi: float
    e_n: float
    e_t: float
    n: int = 500
    shear_rate: float = 1.0
    #: "D": MSD + F_s (uniform frames over the production); "fine": VACF (frames τ_c/3)
    kind: str = "D"
    frames: int = 1000
    figs: tuple[str, ...] = ()
    #: the seed of the run (None: the protocol's)
    seed: int | None = None
    #: the start: "fcc" (the lattice) or "melt" (the lattice sheared into an inelastic melt first,
    #: then relaxed at the point's own e_n, γ̇: a fluid start where the lattice stays crystalline;
    #: :func:`melt_start`)
    start: str = "fcc"
    #: ordering is the physics the paper shows here (seed 001: Fig. 5's N = 256 box, Fig. 10's
    #: elastic φ = 0.50), so a point whose only failed checks are the ordering ones is valid
    #: (:func:`is_valid`); not part of the point's identity
    ordered: bool = False

    @property
    def name(self) -> str:
        g = "g1" if self.shear_rate > 0 else "eq"
        s = "" if self.seed is None else f"_s{self.seed}"
        m = "" if self.start == "fcc" else f"_{self.start}"
        return (f"{self.kind}_phi{self.phi:.3f}_en{self.e_n:.2f}_et{self.e_t:+.2f}_N{self.n}_{g}{s}"
                f"{m}".replace("+", "p").replace("-", "m"))

    @property
    def family(self) -> str:
        kind = "smooth" if self.e_t == -1.0 else f"rough e_t={self.e_t:g}"
        eq = "" if self.shear_rate > 0 else " equilibrium"
        return f"{kind} e_n={self.e_n:g}{eq}"



def _scene(p: Point, pr: dict[str, Any], **run) -> Scene:
    return Scene(phi=p.phi, e_n=p.e_n, e_t=p.e_t, n_particles=p.n, shear_rate=p.shear_rate,
                 seed=pr["seed"] if p.seed is None else p.seed, **run)


def point_scene(p: Point, pr: dict[str, Any]) -> dict[str, Any]:
    """The store identity of a point: its EDMD scene (the protocol's run lengths) and the
    trajectory protocol (frames, or the VACF windows); the figures it feeds are not part of it."""
    d = _scene(p, pr, equilibrate=pr["equilibrate"], produce=pr["produce"],
               n_blocks=pr["n_blocks"]).to_dict()
    d.update(workflow="kumaran2009_dynamics", kind=p.kind)
    if p.start != "fcc":  # written only when not the default, so the FCC points keep their keys
        d.update(start=p.start, melt=dict(pr["melt"]))
    if p.kind == "D":
        d.update(frames=p.frames, min_span=pr["min_span"])
    else:
        d.update(vacf_windows=pr["vacf_windows"],
                 vacf_lag=pr["vacf_lag"]["sheared" if p.shear_rate > 0 else "eq"],
                 vacf_window_max=pr.get("vacf_window_max"))
    return d


def point_key(p: Point, pr: dict[str, Any]) -> str:
    """The point's key in the sweep store."""
    return scene_hash(point_scene(p, pr))


#: the figures drawn from sampled curves (MSD, F_s, VACF), which a migrated point lacks
CURVE_FIGS = frozenset({"fig05", "fig05_seed1", "fig10", "fig11", "fig12", "fig13", "fig14"})


def is_migrated(doc: dict | None) -> bool:
    """Whether a stored document was moved from the old per-point cache (no curves)."""
    a = (doc or {}).get("diagnostics", {}).get("analysis") or {}
    return a.get("version") == "migrated"


def run_point(p: Point, pr: dict[str, Any], store: Store, traj: Path,
              progress: bool = False, rerun_migrated: bool = False) -> dict | None:
    """Compute one point into the store unless it is there: both stages, then the analysis.

    Under the store's lock of the point (a second process skips it: returns None); the
    trajectory ``traj/NAME.h5`` is written under a temporary name and renamed once complete.
    With ``rerun_migrated``, a migrated point (:func:`is_migrated`) feeding a curve figure
    (:data:`CURVE_FIGS`) is computed again and its document replaced, so that it holds curves.
    Returns the stored result document.
    """
    key = point_key(p, pr)
    with store.lock(key) as mine:
        if not mine:
            return None
        doc = store.read(key)
        if rerun_migrated and is_migrated(doc) and CURVE_FIGS & set(p.figs):
            doc = None
        if doc is None:
            traj.mkdir(parents=True, exist_ok=True)
            h5 = traj / f"{p.name}.h5"
            doc = _two_stages(p, pr, h5, progress)
            doc["diagnostics"]["stage_scene"] = doc["scene"]
            doc["scene"] = point_scene(p, pr)
            if doc["status"] != "failed":
                doc["diagnostics"]["analysis"] = _analyse(p, doc, h5)
            store.write(key, doc)
        with contextlib.suppress(FileNotFoundError):
            store.lock_path(key).unlink()
    return doc


def configuration_Q6(positions: np.ndarray, box: np.ndarray, shift: float,
                     cutoff: float = 1.4) -> float:
    """Steinhardt Q6 of one configuration over its neighbour bonds (centres closer than
    ``cutoff``; 1.4 d is about the first minimum of g(r) of the dense fluid): 0.5745 for a
    perfect FCC lattice, a few 10⁻² for a fluid of 500 spheres."""
    from hybridshear.analysis.order import bond_order, neighbour_bonds
    return float(bond_order(neighbour_bonds(positions, box, shift, cutoff))[0])


def melt_start(p: Point, pr: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                       dict[str, Any]]:
    """A fluid start for ``p``: the FCC lattice sheared (γ̇ = 1) as an inelastic fluid of
    e_n = ``pr["melt"]["e_n"]`` for ``pr["melt"]["strain"]`` strain units, which melts it (the
    sheared e_n = 0.9 fluid stays random up to φ ≈ 0.6 at N = 500).

    The melt stops at a whole strain, where the Lees–Edwards offset is a whole box length, so
    the configuration is also one of the ordinary periodic box.  The velocities are the peculiar
    ones (v − γ̇ y x̂), with zero total momentum, scaled to the point's temperature unit (T = 1
    at γ̇ = 0, (γ̇d)² sheared).  Returns positions, velocities, angular velocities and a record
    (strain, collisions per particle, Q6 of the melt, CPU s).
    """
    from hybridshear.edmd import operations as ops
    from hybridshear.edmd.simulation import Simulation
    from hybridshear.edmd.triggers import Periodic
    mp = pr["melt"]
    c0 = cpu_seconds()
    seed = pr["seed"] if p.seed is None else p.seed
    sim = Simulation(Scene(phi=p.phi, e_n=mp["e_n"], e_t=p.e_t, n_particles=p.n, shear_rate=1.0,
                           seed=seed, equilibrate=0.0, produce=1e6, n_blocks=2))
    strain = float(round(mp["strain"]))
    if strain < 1:
        raise ValueError(f"melt strain={mp['strain']!r} is invalid: allowed a whole number >= 1")
    sim.execute([ops.Stop(Periodic(strain=strain, index=1), reason="melted")])
    snap = sim.snapshot()
    L = float(sim.box[0])
    off = float(snap["le_offset"]) % L
    if min(off, L - off) > 1e-9 * L:
        raise RuntimeError(f"melt of {p.name}: Lees–Edwards offset {off:.3g} at strain {strain:g} "
                           "is not a whole box length")
    c = np.array(snap["velocity"], dtype=np.float64)
    c[:, 0] -= snap["position"][:, 1]
    c -= c.mean(axis=0)
    c *= math.sqrt(3.0 * p.n / np.sum(c * c)) * (p.shear_rate or 1.0)
    v = c.copy()
    v[:, 0] += p.shear_rate * snap["position"][:, 1]
    w = np.array(snap["omega"], dtype=np.float64)
    if p.e_t != -1.0:
        w -= w.mean(axis=0)
    rec = {"e_n": mp["e_n"], "strain": strain, "q6_max": mp.get("q6_max", Q6_FLUID),
           "collisions_per_particle": 2.0 * sim.collisions / p.n,
           "Q6_melt": configuration_Q6(snap["position"], sim.box, 0.0),
           "relax": mp["relax"], "cpu_s": cpu_seconds() - c0}
    return np.array(snap["position"]), v, w, rec


def _two_stages(p: Point, pr: dict[str, Any], h5: Path, progress: bool) -> dict:
    """Equilibrate, then write the production trajectory ``h5``; the production's document.

    A point with ``start="melt"`` starts from :func:`melt_start` and equilibrates for
    ``pr["melt"]["relax"]`` collisions per particle instead of ``pr["equilibrate"]`` (a
    metastable fluid would crystallise in the protocol's long equilibration)."""
    c0 = cpu_seconds()
    from hybridshear.edmd.operations import FrameCap
    from hybridshear.edmd.simulation import Simulation
    start: dict[str, Any] = {}
    melt = None
    if p.start == "melt":
        pos, vel, omg, melt = melt_start(p, pr)
        start = dict(positions=pos, velocities=vel, omega=omg)
        eq_len = float(pr["melt"]["relax"])
    elif p.start == "fcc":
        eq_len = pr["equilibrate"]
    else:
        raise ValueError(f"start={p.start!r} is invalid: allowed 'fcc' or 'melt'")
    tail = max(2.0, 0.05 * eq_len)  # the last 5 %: collision rate and T for the frame spacing
    sim = Simulation(_scene(p, pr, equilibrate=eq_len - tail, produce=tail, n_blocks=2), **start)
    eq = sim.run(progress=progress)
    if eq["status"] == "failed":  # the melt's own checks may warn (it is not a steady state yet)
        eq["diagnostics"]["stage"] = "equilibration"
        return eq
    rate = float(eq["observables"]["collision_rate"])     # per particle per unit time
    unit = 1.0 / p.shear_rate if p.shear_rate > 0 else 1.0  # 1/γ̇, or d/√T at T = 1
    if p.kind == "D":
        produce = max(pr["produce"], pr["min_span"] * unit * rate)
        frame_dt = produce / rate / p.frames
    else:  # VACF windows of twice the longest lag, frames a third of a collision time apart
        frame_dt = 1.0 / (3.0 * rate)
        lag = pr["vacf_lag"]["sheared" if p.shear_rate > 0 else "eq"] * unit
        frames = pr["vacf_windows"] * min(int(math.ceil(2 * lag / frame_dt)),
                                          pr.get("vacf_window_max", 10 ** 9))
        produce = (frames + 0.5) * frame_dt * rate
    snap = sim.snapshot()
    prod = Simulation(_scene(p, pr, equilibrate=0.0, produce=produce, n_blocks=pr["n_blocks"]),
                      positions=snap["position"], velocities=snap["velocity"],
                      omega=snap["omega"], le_offset=snap["le_offset"])
    tmp = h5.with_suffix(".h5.part")
    # a production whose collision rate fell below the equilibration's would write frames past
    # the plan: stop at twice the planned frames and keep the blocks closed by then
    cap = FrameCap(2 * (p.frames if p.kind == "D" else frames) + 1)
    doc = prod.run(h5md=tmp, frame_every=frame_dt * (p.shear_rate or 1.0), progress=progress,
                   operations=[cap])
    if prod.stop_reason == cap.reason:
        if len(prod.blocks) >= 2 and prod.status == "ok":
            doc["status"], doc["reason"] = "ok", None
        doc["diagnostics"]["note"] = (f"production stopped at {prod.frames_written} frames after "
                                      f"{len(prod.blocks)} of {prod.scene.n_blocks} blocks (the "
                                      "collision rate fell below the equilibration estimate)")
    doc["diagnostics"]["equilibration"] = {
        "collisions_per_particle": eq_len, "collision_rate_end": rate,
        "T_end": eq["observables"]["T"], "Q6_end": eq["observables"].get("Q6"),
        "overlaps": eq["diagnostics"]["overlaps"], "cpu_s": eq["cost"]["cpu_s"],
        "start": p.start}
    if melt is not None:
        doc["diagnostics"]["melt"] = melt
    doc["diagnostics"]["frame_dt"] = frame_dt
    doc["diagnostics"]["vacf_windows"] = pr["vacf_windows"]
    doc["diagnostics"]["protocol"] = pr["name"]
    doc["diagnostics"]["figures"] = list(p.figs)
    doc["cost"]["cpu_s_total"] = cpu_seconds() - c0
    os.replace(tmp, h5)
    return doc


# -------------------------------------------------------------------------------- analysis
def _fit_range(doc: dict, n_blocks: int, shear_rate: float) -> tuple[float, float]:
    """MSD fit window: lags from one time unit (1/γ̇, where the VACF has decayed; seed 001
    fig. 14) — or 10 % of a block if that is later — to half a block."""
    span = float(doc["diagnostics"]["time"])
    block = span / n_blocks
    unit = 1.0 / shear_rate if shear_rate > 0 else 1.0
    lo = min(max(0.1 * block, unit), 0.25 * block)
    return lo, 0.5 * block


def _sample(n: int, points: int = 400) -> np.ndarray:
    """Indices for storing a curve: every lag up to ``points``, then log-spaced."""
    if n <= points:
        return np.arange(n)
    head = np.arange(points // 2)
    tail = np.unique(np.geomspace(points // 2, n - 1, points // 2).astype(int))
    return np.unique(np.concatenate((head, tail)))


def _analyses(h5: Path, what: tuple[str, ...], *, start: int | None = None,
              stop: int | None = None, n_blocks: int = 5, fit_range=None) -> dict[str, Any]:
    """``ShearMSD`` / ``SelfISF`` (k = 2πn/L, n = 1, 2, 3) / ``VACF`` of frames ``start:stop`` of
    one trajectory in one pass (a frame written twice, at the same time, is used once)."""
    from hybridshear.analysis.base import AnalysisCollection
    from hybridshear.analysis.isf import SelfISF
    from hybridshear.analysis.msd import ShearMSD
    from hybridshear.analysis.vacf import VACF

    u, meta = open_trajectory(h5)
    try:
        sel = np.arange(meta.n_frames)[slice(start, stop)]
        keep = np.concatenate(([True], np.diff(meta.times[sel]) > 0)) if sel.size else sel
        if sel.size and not np.all(keep):
            sel = sel[keep]
        make = {"msd": lambda: ShearMSD(u, meta, n_blocks=n_blocks, fit_range=fit_range),
                "isf": lambda: SelfISF(u, meta, multiples=(1, 2, 3), n_blocks=n_blocks),
                "vacf": lambda: VACF(u, meta)}
        coll = AnalysisCollection(u, meta, {w: make[w]() for w in what}, verbose=False)
        coll.run(frames=sel)
        return dict(coll.results)
    finally:
        meta.close()


def analyse_point(p: Point, pr: dict[str, Any], store: Store,
                  traj: Path) -> dict[str, Any] | None:
    """The analysis of one stored point (None if not run); re-made from the trajectory and
    stored again when its version is stale and the trajectory is at hand."""
    key = point_key(p, pr)
    doc = store.read(key)
    if doc is None:
        return None
    if doc["status"] == "failed":
        stage = doc.get("diagnostics", {}).get("stage")
        return {"point": asdict(p), "name": p.name, "status": "failed",
                "reason": doc.get("reason") or (f"failed in the {stage} stage, no reason recorded"
                                                if stage else "failed, no reason recorded")}
    a = doc["diagnostics"].get("analysis")
    v = None if a is None else a.get("version")
    h5 = traj / f"{p.name}.h5"
    if v != ANALYSIS_VERSION and not (v in _COMPATIBLE and _COMPATIBLE[v](p, a)) and h5.exists():
        a = doc["diagnostics"]["analysis"] = _analyse(p, doc, h5)
        store.write(key, doc)
    if a is None:
        return None
    a = {**a, "point": asdict(p), "name": p.name}  # the figures it feeds are today's
    a["reason"] = point_reason(a, doc)
    return a


def _check_values(doc: dict | None) -> dict[str, Any]:
    return {c["name"]: c.get("value") for c in (doc or {}).get("checks", [])}


def point_reason(a: dict, doc: dict | None = None) -> str | None:
    """Why an analysed point is not plainly ok (None if it is): its own reason (a failed run, a
    melt that crystallised), else the checks that failed, with their values from the result
    document ``doc`` (a document's stored ``reason`` may predate a re-judging of its checks, so
    the checks' present verdicts are named).  Never None for a point that is not ok."""
    st = a.get("status")
    if st == "ok" and not a.get("failed_checks"):
        return None
    if a.get("reason") and st == "failed":
        return a["reason"]
    failed = a.get("failed_checks") or []
    if failed:
        vals = _check_values(doc)
        parts = [f"{c} = {vals[c]:.3g}" if isinstance(vals.get(c), (int, float)) else c
                 for c in failed]
        why = "failed checks: " + ", ".join(parts)
        if a.get("vacf_windows_used") is not None and a.get("melt"):
            why += (f"; fluid in the first {a['vacf_windows_used']} of "
                    f"{len(a.get('order_windows', []))} VACF windows, which alone are analysed")
        return why
    return a.get("reason") or f"status {st!r}, no reason recorded"


def is_valid(a: dict) -> bool:
    """Whether an analysed point counts: ok; or only its ordering checks failed and ordering is
    what the paper shows there (``Point.ordered``), or it is a melted start with at least one
    fluid VACF window before it ordered (only those are analysed; the replicas of one state are
    pooled, :func:`pooled_vacf`) whose failed checks are ordering or the equilibrium shear
    stress checks of the whole production."""
    if a.get("status") == "ok":
        return True
    if a.get("status") != "warning":
        return False
    failed = a.get("failed_checks") or []
    pt = a.get("point", {})
    if pt.get("start") == "melt":
        # the checks judge the whole production, the analysis only its fluid windows: a run
        # that orders later fails ordering and, as its crystal takes up a stress, the shear
        # stress checks of an equilibrium run (P_xy = 0)
        return (bool(failed) and all(c.startswith("ordering") or "shear_stress" in c
                                     for c in failed)
                and (a.get("vacf_windows_used") or 0) >= 1)
    if not failed or not all(c.startswith("ordering") for c in failed):
        return False
    return bool(pt.get("ordered"))


def _analyse(p: Point, doc: dict, h5: Path) -> dict[str, Any]:
    """MSD + F_s ("D") or the windowed VACF ("fine") of one trajectory, with the run's
    observables; curves sampled (:func:`_sample`) for the figures."""
    c0 = cpu_seconds()
    obs, err = doc["observables"], doc["errors"]
    a: dict[str, Any] = {"version": ANALYSIS_VERSION, "point": asdict(p), "name": p.name,
                         # a warning point is analysed and listed, but the tables, figures and
                         # checks use only the ok ones (its failed checks are named)
                         "status": doc["status"], "failed_checks": [
                             c["name"] for c in doc.get("checks", []) if c.get("passed") is False],
                         "T": obs["T"], "T_err": err["T"], "collision_rate": obs["collision_rate"],
                         "collision_rate_err": err["collision_rate"], "Q6": obs.get("Q6"),
                         "q6": obs.get("q6"), "Q6_err": err.get("Q6"), "q6_err": err.get("q6"),
                         "time": doc["diagnostics"]["time"],
                         "strain": doc["diagnostics"]["strain"],
                         "overlaps": doc["diagnostics"]["overlaps"],
                         "equilibration": doc["diagnostics"].get("equilibration"),
                         "protocol": doc["diagnostics"].get("protocol"),
                         "box": doc["diagnostics"]["box"], "cpu_s_run": doc["cost"].get(
                             "cpu_s_total", doc["cost"]["cpu_s"])}
    if p.kind == "D":
        fr = _fit_range(doc, N_BLOCKS, p.shear_rate)
        res = _analyses(h5, ("msd", "isf"), n_blocks=N_BLOCKS, fit_range=fr)
        m, s = res["msd"], res["isf"]
        a["D"], a["D_err"], a["fit_range"] = m["D"], m["D_err"], list(m["fit_range"])
        a["D_raw"], a["D_raw_err"] = m.get("D_raw"), m.get("D_raw_err")
        t = m["time"]
        idx = _sample(len(t) // 2)  # lags beyond half the run have few origins
        a["msd"] = {"time": t[idx].tolist(),
                    **{k: m["msd"][k][idx].tolist() for k in ("xx", "yy", "zz", "xy")}}
        if "raw" in m:
            a["msd"]["raw_xx"] = m["raw"]["xx"][idx].tolist()
        a["isf_D"], a["isf_D_err"] = s["D"], s["D_err"]
        a["isf"] = {"time": s["time"][idx].tolist(),
                    **{name: {"k": s["k"][name].tolist(), "re": s["F"][name].real[idx].tolist(),
                              "abs": s["abs_F"][name][idx].tolist()} for name in s["F"]}}
        if "fig11" in p.figs:  # block errors of |F_s(k_x)| for the advection check
            nfr = len(t)
            size = nfr // N_BLOCKS
            blk = {}
            for b in range(N_BLOCKS):
                rb = _analyses(h5, ("isf",), start=b * size, stop=(b + 1) * size, n_blocks=2)
                for name in ("kx1", "kx2", "kx3"):
                    blk.setdefault(name, []).append(rb["isf"]["abs_F"][name])
            h = size // 2
            a["isf_block"] = {"time": t[:h].tolist(), **{
                name: {"mean": np.mean([v[:h] for v in vals], axis=0).tolist(),
                       "err": (np.std([v[:h] for v in vals], axis=0, ddof=1)
                               / math.sqrt(len(vals))).tolist()}
                for name, vals in blk.items()}}
            a["isf_block"]["raw_xx"] = m["raw"]["xx"][:h].tolist()
    else:
        _, meta = open_trajectory(h5)
        nfr = meta.n_frames
        meta.close()
        nwin = int(doc["diagnostics"].get("vacf_windows", VACF_WINDOWS))
        size = nfr // nwin
        psi, gk = {"xx": [], "yy": [], "zz": []}, {"xx": [], "yy": [], "zz": []}
        tv = None
        melt = doc["diagnostics"].get("melt")
        q6max = float((melt or {}).get("q6_max", Q6_FLUID))
        if melt is not None:  # a fluid start: its windows until the first that orders
            a["melt"] = melt
            a["order_windows"] = _window_order(h5, nwin, size, q6max)
            use = [w["fluid"] for w in a["order_windows"]]
            use = use.index(False) if False in use else nwin
        else:
            use = nwin
        a["vacf_windows_used"] = use
        if use < 1:  # a replica gives its fluid windows to the pool (pooled_vacf)
            t_ord = a["order_windows"][use]["t0"]
            a["status"] = "failed"
            a["reason"] = (f"crystallised: Q6 above {q6max:g} already in VACF window 1 of "
                           f"{nwin} (from t = {t_ord:.3g} of the production)")
            a["cpu_s_analysis"] = cpu_seconds() - c0
            return a
        for w in range(use):
            rv = _analyses(h5, ("vacf",), start=w * size, stop=(w + 1) * size)
            v = rv["vacf"]
            tv = v["time"]
            for k in psi:
                psi[k].append(v["psi"][k][: size // 2])
                gk[k].append(v["green_kubo"][k])
        idx = _sample(size // 2, 600)
        a["vacf"] = {"time": tv[: size // 2][idx].tolist()}
        def err(arr: np.ndarray) -> np.ndarray:  # one window (a melted replica): no scatter
            if len(arr) < 2:
                return np.full(arr.shape[1], math.nan)
            return arr.std(axis=0, ddof=1) / math.sqrt(len(arr))

        for k in psi:
            arr = np.array(psi[k])
            a["vacf"][k] = arr.mean(axis=0)[idx].tolist()
            a["vacf"][k + "_err"] = err(arr)[idx].tolist()
        arr = np.mean([np.array(psi[k]) for k in psi], axis=0)  # the isotropic average per window
        a["vacf"]["iso"] = arr.mean(axis=0)[idx].tolist()
        if melt is not None:  # the windows, so that replicas of one state can be pooled
            a["vacf"]["iso_windows"] = [row[idx].tolist() for row in arr]
        a["vacf"]["iso_err"] = err(arr)[idx].tolist()
        a["green_kubo"] = {k: float(np.mean(v)) for k, v in gk.items()}
        a["green_kubo_err"] = {k: (float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1
                                   else math.nan) for k, v in gk.items()}
        a["frame_dt"] = float(doc["diagnostics"]["frame_dt"])
    a["cpu_s_analysis"] = cpu_seconds() - c0
    return a


#: a VACF window of a melted start is fluid while every sampled frame has a neighbour-bond Q6
#: below this (fluid of N = 500: 0.03–0.08; FCC crystal 0.35–0.57)
Q6_FLUID = 0.1
#: frames per window whose Q6 is computed
Q6_FRAMES = 8


def _window_order(h5: Path, nwin: int, size: int, q6_max: float = Q6_FLUID) -> list[dict]:
    """Neighbour-bond Q6 (:func:`configuration_Q6`) of ``Q6_FRAMES`` frames of each of the
    ``nwin`` windows of ``size`` frames: [{t0, t1, Q6 (per frame), Q6_max, fluid}]."""
    u, meta = open_trajectory(h5)
    try:
        out = []
        for w in range(nwin):
            ks = np.linspace(w * size, (w + 1) * size - 1, Q6_FRAMES).astype(int)
            q = []
            for k in ks:
                fr = meta.frame(u.trajectory[int(k)])
                q.append(configuration_Q6(fr.positions, fr.box, fr.shift))
            out.append({"t0": float(meta.times[ks[0]]), "t1": float(meta.times[ks[-1]]),
                        "time": [float(meta.times[k]) for k in ks], "Q6": q,
                        "Q6_max": float(max(q)), "fluid": bool(max(q) < q6_max)})
        return out
    finally:
        meta.close()


def check_isf_vs_msd(a: dict, n_sigma: float = 3.0) -> list[dict]:
    """D_yy, D_zz from the MSD against −slope of ln F_s vs k²t for each k (combined error)."""
    rows = []
    for d in "yz":
        D, dE = a["D"][d + d], a["D_err"][d + d]
        for n in (1, 2, 3):
            key = f"k{d}{n}"
            Di, dI = a["isf_D"].get(key, math.nan), a["isf_D_err"].get(key, math.nan)
            comb = math.hypot(dE, dI)
            rows.append({"component": d + d, "k": key, "D_msd": D, "D_msd_err": dE,
                         "D_isf": Di, "D_isf_err": dI, "n_sigma": abs(Di - D) / comb,
                         "ok": bool(abs(Di - D) <= n_sigma * comb)})
    return rows


def check_advection(a: dict, n_sigma: float = 4.0) -> list[dict]:
    """|F_s(k_x, t)| against |sinc(k_x γ̇ t L/2)| exp(−k_x² ⟨Δx'²⟩/2) up to 0.9 of the first zero
    (⟨Δx'²⟩ the raw x-MSD with γ̇ y(0) t removed), and the first minimum at k_x γ̇ t = 2π/L_y."""
    ib = a["isf_block"]
    t = np.array(ib["time"])
    raw = np.array(ib["raw_xx"])
    L = a["box"][1]
    g = a["point"]["shear_rate"]
    rows = []
    for n in (1, 2, 3):
        name = f"kx{n}"
        k = 2 * math.pi * n / a["box"][0]
        F, e = np.array(ib[name]["mean"]), np.array(ib[name]["err"])
        q = k * g * t * L / 2
        pred = np.abs(np.sinc(q / math.pi)) * np.exp(-0.5 * k * k * raw)
        sel = (q > 0) & (q < 0.9 * math.pi)
        dev = np.abs(F[sel] - pred[sel]) / np.maximum(e[sel], 1e-12)
        # first local minimum of the measured |F_s| in k_x γ̇ t, once it has dropped below 1/2
        x = k * g * t
        start = int(np.argmax(F < 0.5))
        m = (F[1:-1] < F[:-2]) & (F[1:-1] <= F[2:])
        m[: max(0, start - 1)] = False
        dx = x[1] - x[0]
        zero = float(x[int(np.argmax(m)) + 1]) if m.any() else math.nan  # nan: beyond the lags
        rows.append({"k": name, "kx": k, "max_dev_sigma": float(dev.max()),
                     "max_abs_dev": float(np.abs(F[sel] - pred[sel]).max()),
                     "first_zero_measured": zero, "first_zero_predicted": 2 * math.pi / L,
                     "step": float(dx),
                     "ok": bool(dev.max() <= n_sigma and (math.isnan(zero) or
                                                          abs(zero - 2 * math.pi / L) <= 2 * dx))})
    return rows


def check_enskog(a: dict, b: dict | None, n_sigma: float = 3.0, model: float = 0.05) -> dict:
    """Elastic equilibrium D (mean of xx, yy, zz) against D_E and Speedy's N ≈ 500 MD fit
    (tolerance ``n_sigma`` standard errors plus ``model`` × D_Speedy); Green–Kubo from ``b``."""
    phi = a["point"]["phi"]
    D = float(np.mean([a["D"][k] for k in ("xx", "yy", "zz")]))
    dD = float(math.sqrt(sum(a["D_err"][k] ** 2 for k in ("xx", "yy", "zz"))) / 3)
    T = a["T"]
    DE, DS = float(enskog_self_diffusion(phi, T)), float(speedy_self_diffusion(phi, T))
    out = {"phi": phi, "T": T, "D": D, "D_err": dD, "D_E": DE, "D_over_DE": D / DE,
           "D_over_DE_err": dD / DE, "D_speedy": DS, "speedy_over_DE": DS / DE,
           "n_sigma_speedy": abs(D - DS) / dD,
           "ok_speedy": bool(abs(D - DS) <= n_sigma * dD + model * DS)}
    if b is not None:
        gk, gke = green_kubo_iso(b)
        out.update(D_green_kubo=gk, D_green_kubo_err=gke,
                   n_sigma_gk=abs(gk - D) / math.hypot(gke, dD),
                   ok_gk=bool(abs(gk - D) <= n_sigma * math.hypot(gke, dD)))
    return out


def green_kubo_iso(b: dict) -> tuple[float, float]:
    """The isotropic Green–Kubo D of a VACF analysis (mean of xx, yy, zz) and its error; a point
    migrated from ``diffusion.csv`` carries only these two numbers."""
    if "green_kubo" not in b:
        return b["green_kubo_iso"], b["green_kubo_iso_err"]
    return (float(np.mean([b["green_kubo"][k] for k in ("xx", "yy", "zz")])),
            float(math.sqrt(sum((math.nan if b["green_kubo_err"][k] is None  # one window
                                 else b["green_kubo_err"][k]) ** 2
                                for k in ("xx", "yy", "zz"))) / 3))


def lookup(A: dict[str, dict], phi: float, e_n: float, e_t: float, n: int = 500,
           shear: float = 1.0, kind: str = "D", *, need: str | None = None,
           fig: str | None = None) -> dict | None:
    """The ok analysis of a state point in ``A``, or None; with ``need``, only one that holds
    that curve (a migrated point has none); of several seeds, the one feeding ``fig`` (else the
    protocol's seed), else an ok one.  A point that ordered where the paper shows ordering
    (Fig. 5's small box, Fig. 10's φ = 0.50) counts (:func:`is_valid`)."""
    hits = lookup_all(A, phi, e_n, e_t, n, shear, kind, need=need, fig=fig)
    return hits[0] if hits else None


def lookup_all(A: dict[str, dict], phi: float, e_n: float, e_t: float, n: int = 500,
               shear: float = 1.0, kind: str = "D", *, need: str | None = None,
               fig: str | None = None) -> list[dict]:
    """Every valid analysis of a state point in ``A`` (:func:`lookup`'s order: those feeding
    ``fig`` first, then the ok ones, then the protocol's seed)."""
    hits = [a for a in A.values() if is_valid(a) and (need is None or need in a)
            and a["point"]["kind"] == kind and a["point"]["n"] == n
            and abs(a["point"]["phi"] - phi) < 1e-9 and a["point"]["e_n"] == e_n
            and a["point"]["e_t"] == e_t and a["point"]["shear_rate"] == shear]
    hits.sort(key=lambda a: (fig not in a["point"]["figs"], a.get("status") != "ok",
                             a["point"].get("seed") is not None))
    return hits


def pooled_vacf(hits: list[dict]) -> dict[str, Any] | None:
    """The isotropic VACF of the replicas of one state (melted starts, :func:`melt_start`):
    every fluid window of every replica is one sample, on the first replica's time grid in
    t√T/d (the replicas' frame spacings differ slightly).  Returns {t (in d/√T), iso, iso_err,
    windows, replicas} or None when no replica holds its windows."""
    reps = [a for a in hits if "iso_windows" in a.get("vacf", {})]
    if not reps:
        return None
    t0 = np.array(reps[0]["vacf"]["time"]) * math.sqrt(reps[0]["T"])
    rows = []
    for a in reps:
        t = np.array(a["vacf"]["time"]) * math.sqrt(a["T"])
        for w in a["vacf"]["iso_windows"]:
            rows.append(np.interp(t0, t, np.array(w), right=np.nan))
    if len(rows) < 2:  # no scatter to give an error
        return None
    arr = np.array(rows)
    good = np.all(np.isfinite(arr), axis=0)
    arr, t0 = arr[:, good], t0[good]
    return {"t": t0, "iso": arr.mean(axis=0),
            "iso_err": arr.std(axis=0, ddof=1) / math.sqrt(len(arr)), "windows": len(arr),
            "replicas": len(reps)}


def family(A: dict[str, dict], e_n: float, e_t: float, shear: float = 1.0) -> list[dict]:
    """The analysed N = 500 MSD points of one (e_n, e_t, γ̇) family, sorted by φ."""
    rows = [a for a in A.values() if a.get("status") == "ok" and a["point"]["kind"] == "D"
            and a["point"]["n"] == 500 and a["point"]["e_n"] == e_n
            and a["point"]["e_t"] == e_t and a["point"]["shear_rate"] == shear]
    return sorted(rows, key=lambda a: a["point"]["phi"])


CSV_COLUMNS = ["name", "family", "phi", "e_n", "e_t", "N", "shear_rate", "kind", "protocol",
               "status", "T", "T_err", "collision_rate", "collision_rate_err", "Q6", "Q6_err",
               "strain", "time", "overlaps", "D_xx", "D_xx_err", "D_yy", "D_yy_err", "D_zz",
               "D_zz_err", "D_xy", "D_xy_err", "D_isf_yy", "D_isf_yy_err", "D_isf_zz",
               "D_isf_zz_err", "D_green_kubo_iso", "D_green_kubo_iso_err", "cpu_s_run",
               "valid", "reason"]


def write_csv(A: dict[str, dict], path: Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for name, a in sorted(A.items(), key=lambda kv: (kv[1]["point"]["kind"],
                                                         kv[1]["point"]["e_t"],
                                                         -kv[1]["point"]["e_n"],
                                                         kv[1]["point"]["phi"])):
            p = Point(**{**a["point"], "figs": tuple(a["point"]["figs"])})
            row = {"name": name, "family": p.family, "phi": p.phi, "e_n": p.e_n, "e_t": p.e_t,
                   "N": p.n, "shear_rate": p.shear_rate, "kind": p.kind,
                   "status": a.get("status"), "valid": is_valid(a),
                   "reason": a.get("reason") or point_reason(a)}
            if is_valid(a):
                for k in ("protocol", "T", "T_err", "collision_rate", "collision_rate_err", "Q6",
                          "Q6_err", "strain", "time", "overlaps", "cpu_s_run"):
                    row[k] = a.get(k)
                for k in ("xx", "yy", "zz", "xy"):
                    if "D" in a:
                        row[f"D_{k}"], row[f"D_{k}_err"] = a["D"][k], a["D_err"][k]
                if "isf_D" in a:
                    for d in ("y", "z"):
                        row[f"D_isf_{d}{d}"] = a["isf_D"].get(f"k{d}1")
                        row[f"D_isf_{d}{d}_err"] = a["isf_D_err"].get(f"k{d}1")
                if "green_kubo" in a or "green_kubo_iso" in a:
                    row["D_green_kubo_iso"], row["D_green_kubo_iso_err"] = green_kubo_iso(a)
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


def run_checks(A: dict[str, dict]) -> dict[str, Any]:
    """The physics checks of the module docstring, on whatever points exist."""
    def get(phi, e_n, e_t, shear=1.0, kind="D"):
        a = A.get(Point(phi, e_n, e_t, shear_rate=shear, kind=kind).name)
        return a if a and a.get("status") == "ok" else None

    out: dict[str, Any] = {}
    rows = []
    for a in A.values():
        if a.get("status") == "ok" and "isf_D" in a and a["point"]["shear_rate"] > 0 \
                and a["point"]["n"] == 500 and (a.get("Q6") or 0) < 0.1:
            for r in check_isf_vs_msd(a):
                rows.append({"name": a["name"], "phi": a["point"]["phi"],
                             "e_n": a["point"]["e_n"], "e_t": a["point"]["e_t"], **r})
    out["isf_vs_msd"] = rows
    a = get(0.57, 0.9, 1.0)
    if a is not None and "isf_block" in a:
        out["advection"] = check_advection(a)
    ens = []
    for phi in (0.2, 0.45):
        a = get(phi, 1.0, -1.0, shear=0.0)
        b = get(phi, 1.0, -1.0, shear=0.0, kind="fine")
        if a is not None:
            ens.append(check_enskog(a, b))
    out["enskog"] = ens
    # the paper's statements, measured
    st = {}
    aniso, dxy = [], []
    for a in A.values():
        if a.get("status") == "ok" and a["point"]["kind"] == "D" and a["point"]["shear_rate"] > 0 \
                and a["point"]["n"] == 500 and (a.get("Q6") or 0) < 0.1:
            D, E = a["D"], a["D_err"]
            aniso.append({"name": a["name"], "phi": a["point"]["phi"], "e_n": a["point"]["e_n"],
                          "e_t": a["point"]["e_t"], "D_xx": D["xx"], "D_yy": D["yy"],
                          "D_zz": D["zz"], "yy_over_zz": D["yy"] / D["zz"],
                          "yy_minus_zz_sigma": (D["yy"] - D["zz"]) / math.hypot(E["yy"], E["zz"]),
                          "xx_largest": bool(D["xx"] > max(D["yy"], D["zz"])),
                          "rel_err_xx": E["xx"] / D["xx"]})
            dxy.append({"name": a["name"], "D_xy": D["xy"], "D_xy_err": E["xy"],
                        "xy_over_yyzz": D["xy"] / (0.5 * (D["yy"] + D["zz"])),
                        "xy_sigma": D["xy"] / E["xy"]})
    st["anisotropy"] = sorted(aniso, key=lambda r: (r["e_t"], -r["e_n"], r["phi"]))
    st["D_xy"] = dxy
    out["statements"] = st
    return out



def run_workflow(out: Path, pr: dict[str, Any], points: list[Point], *, run: bool = True,
                 progress: bool = True, rerun_migrated: bool = False,
                 write: bool = True) -> dict[str, Any]:
    """Run (unless ``run`` is False), analyse, check, draw and write every output into ``out``.

    ``rerun_migrated``: recompute the migrated points that feed a curve figure
    (:func:`run_point`).  ``write=False``: only run and analyse ``points`` (a selection), leaving
    the checks, figures and report alone — drawn from a selection they would lose the rest.

    ``pr`` is the protocol (run lengths: ``equilibrate``, ``produce``, ``min_span``,
    ``vacf_windows``, ``vacf_lag``, ``vacf_window_max``, ``n_blocks``, ``seed``, ``name``).
    Returns {"analyses", "checks", "runtime"}.
    """
    from hybridshear.workflow.dynamics_figures import make_figures
    from hybridshear.workflow.dynamics_report import write_report

    out.mkdir(parents=True, exist_ok=True)
    gi = out / ".gitignore"
    if not gi.exists():
        gi.write_text("# the trajectories are large: regenerate them (the store keeps the analyses)\n"
                      "trajectories/\n")
    store, traj = Store(out / STORE), out / TRAJECTORIES
    A, runtime = run_points(points,
                            (lambda p: run_point(p, pr, store, traj, rerun_migrated=rerun_migrated))
                            if run else None,
                            lambda p: analyse_point(p, pr, store, traj),
                            desc="kumaran2009 dynamics", progress=progress)
    if not write:
        return {"analyses": A, "checks": None, "runtime": runtime, "not_redrawn": []}
    checks = run_checks(A)
    (out / "checks.json").write_text(json.dumps(checks, indent=1, default=float))
    skipped = make_figures(A, out)[1]
    write_csv(A, out / "diffusion.csv")
    write_report(A, checks, out, pr, runtime, planned=points, not_redrawn=skipped)
    return {"analyses": A, "checks": checks, "runtime": runtime, "not_redrawn": skipped}
