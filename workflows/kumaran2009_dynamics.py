#!/usr/bin/env python
"""Seed 001 (Kumaran 2009) dynamics by event-driven MD: MSD, diffusion tensor, F_s(k, t), VACF.

Runs the EDMD trajectories the figures need, analyses them with :mod:`hybridshear.analysis`
(``ShearMSD``, ``SelfISF``, ``VACF``) and writes into ``OUT`` (default
``workflows/results/kumaran2009_dynamics``):

* ``fig05_msd.png`` — non-affine MSD ⟨Δx²⟩, ⟨Δy²⟩, ⟨Δz²⟩ against tγ̇, smooth e_n = 0.9, φ = 0.58,
  N = 256 and 500 (the small system orders, the large one stays random), with Q6.
* ``fig06_diffusion.png`` — D_xx, D_yy, D_zz against φ, smooth, e_n = 0.95 and 0.6.
* ``fig07_dxx_strain.png`` — D_xx/(γ̇d²), smooth and rough (e_t = 1), e_n = 0.95, 0.8, 0.6.
* ``fig08_dxx_temperature.png`` — D_xx/(d√T_t), the same plus elastic equilibrium (e_n = 1).
* ``fig10_fs_equilibrium.png`` — F_s against t√T_t/d: elastic rough spheres at equilibrium
  (φ = 0.45, 0.50, k = 2π/L) and the sheared e_n = 0.9, e_t = 1, φ = 0.57 fluid (k_y, k_z = 2π/L).
* ``fig11_fs_flow.png`` — |F_s(k_x, t)| against tγ̇k_x (φ = 0.57 with k_x = 2πn/L, n = 1, 2, 3;
  φ = 0.55, 0.50 with n = 1), beside the advection prediction |sinc(k_x γ̇ t L/2)|.
* ``fig12_fs_gradient_vorticity.png`` — F_s against tγ̇k_y² and tγ̇k_z² (φ = 0.57, n = 1, 2, 3),
  with exp(−D k² t) from the MSD's D_yy, D_zz.
* ``fig13_vacf_elastic.png`` — |ψ| of elastic smooth spheres at equilibrium (φ = 0.2, 0.45, 0.5,
  0.55) against t√T/d, with a t^(−3/2) guide.  Above freezing (φ = 0.494) the FCC start stays
  crystalline, so φ = 0.5 and 0.55 start from a melt (the lattice sheared as a smooth e_n = 0.9
  fluid for 20 strain units, then ``MELT["relax"]`` elastic collisions per particle); each run's
  VACF windows count until the first whose neighbour-bond Q6 reaches ``MELT["q6_max"]`` (the
  φ = 0.55 fluid crystallises within ~30–90 d/√T, so four seeds are pooled); the FCC runs are
  drawn beside them (open symbols, tag ``fig13_fcc``).
* ``fig14_vacf.png`` — ψ_xx, ψ_yy, ψ_zz of the sheared e_n = 0.9, e_t = 1 fluid (φ = 0.45, 0.5,
  0.55) against tγ̇, linear and log–log with a t^(−9/2) guide.
* ``diffusion.csv`` — every point: T_t, collision rate, D_xx, D_yy, D_zz, D_xy (non-affine MSD,
  eqs 3.11–3.14), D_yy, D_zz from the slope of ln F_s against k²t (eq. 3.17), each with its standard
  error (block scatter), Q6, the production length.
* ``checks.json`` and ``report.md`` — the paper's statements and numbers beside ours, and the
  physics checks (two independent routes each; see below).

Points where the paper shows ordering (Fig. 5's N = 256 box, Fig. 10's elastic φ = 0.50) are
marked ``ordered``: their ordering checks fail, as they should, and they count as valid; every
point that is not plainly ok is listed in the report with its reason.

Protocol (default, the paper's): FCC start (or the melted start above), 2×10⁴ collisions per particle of equilibration, then
a production run of 2×10⁴ collisions per particle (at least ``min_span`` strain units so the
densest points still diffuse over several 1/γ̇), written as an H5MD trajectory of ~1000–2000
equally spaced frames (MSD and F_s), or (VACF) of ``vacf_windows`` windows, each twice the
longest lag (1.5/γ̇ sheared, 10 d/√T at equilibrium; at most 2500 frames, which shortens the
lags of the dense elastic points), frames a third of a collision time apart.  The production's frame interval comes from the collision rate measured at
the end of the equilibration.  ``--quick``: 1500 + 1500 collisions per particle, three φ per
family and short VACF runs — a few minutes with the same outputs (short-run estimates).

The runs, the analysis, the checks, the figures and the report are library code
(:mod:`hybridshear.workflow.dynamics`); this script declares the protocol and the points.
Every point runs through the sweep store ``OUT/store`` (one result document per point, keyed by
the hash of its scene and trajectory protocol, computed under the store's lock): both stages and
the analysis are one point, and the stored document holds the analysis (D, F_s, the sampled
curves), so a rerun skips finished points and ``--no-run`` redraws everything from the store;
the trajectories (``OUT/trajectories``, not committed) are needed only to re-analyse.
``--migrate`` moved the points of the earlier per-point cache into the store from the
``diffusion.csv`` and ``checks.json`` it left (:mod:`hybridshear.workflow.dynamics_migrate`).

Physics checks (``checks.json``, :func:`hybridshear.workflow.dynamics.run_checks`; asserted by
``tests/test_workflow_dynamics.py``):

* D_yy, D_zz from the MSD against the negative slope of ln F_s against k²t (n = 1, 2, 3), within
  3 combined standard errors (seed 001: "in agreement with the diffusion coefficients determined
  from the mean square displacements").
* F_s along x: the measured |F_s(k_x, t)| against advection by the imposed shear times a Gaussian
  envelope of the raw (Dufty) x-displacement, |sinc(k_x γ̇ t L/2)| exp(−k_x² ⟨Δx'²⟩/2), up to the
  first zero, within 4 standard errors; the first zero at k_x γ̇ t = 2π/L_y for every n.
* Elastic equilibrium D (smooth spheres, N = 500) against the Enskog D_E = 3/(8 n d² χ) √(T/πm)
  (χ Carnahan–Starling), reported as D/D_E beside Speedy's (1987) fit of hard-sphere MD at
  N ≈ 500 (Sigurgeirsson & Heyes 2003), D/D0 = (1/n)(1 − n/1.09)[1 + n²(0.4 − 0.83 n²)],
  D0 = (3/8)√(T/πm); and D from the MSD against the Green–Kubo integral of the VACF.

Usage: ``python workflows/kumaran2009_dynamics.py [OUT] [--quick] [--no-run] [--only FIGS]
[--migrate SOURCE] [--rerun-migrated]``
(OUT defaults to ``workflows/results/kumaran2009_dynamics``, with ``--quick`` its ``quick/``).
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from hybridshear.io.result import cpu_seconds
from hybridshear.sweep.store import Store
from hybridshear.workflow.dynamics import D_FAMILIES, STORE, Point, run_workflow
from hybridshear.workflow.protocol import out_folder

DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "kumaran2009_dynamics"
#: seed 001 Table 1, φ_max without overlaps (the D families are run up to it)
PAPER_PHI_MAX = {(0.95, -1.0): 0.62, (0.80, -1.0): 0.60, (0.60, -1.0): 0.56,
                 (0.95, 1.0): 0.594, (0.80, 1.0): 0.574, (0.60, 1.0): 0.564}
#: Fig. 5's small box (smooth e_n = 0.9, φ = 0.58): (N, seed) of a box that orders.  In the
#: one-stage runs of workflows/kumaran2009_ordering.py every N = 256 seed ordered (Q6 0.34–0.38);
#: here seed 2 orders (Q6 0.378); seed 1 stayed random with the earlier engine (Q6 0.029) and
#: orders with the present one (Q6 0.329, already at the end of equilibration): the small box is
#: bistable, the trajectory decides, so the seed is the one that ordered first
FIG05_SMALL = (256, 2)
#: hard spheres freeze at φ = 0.494 and melt at 0.545 (Hoover & Ree 1968): the elastic VACF points
#: above freezing start from a melt (hybridshear.workflow.dynamics.melt_start), since the FCC
#: start stays crystalline there; the FCC runs are kept beside them (tag fig13_fcc)
PHI_FREEZING = 0.494
#: seeds of the melted starts per φ: the N = 500 fluid at φ = 0.55 crystallises within ~30–90
#: time units of the melt, so several replicas each give the VACF windows before they order
MELT_SEEDS = {0.50: (None,), 0.55: (None, 2, 3, 4)}
#: the order of the φ passes of the sweeps
PHI_PRIORITY = [0.52, 0.44, 0.56, 0.48, 0.40, 0.60, 0.54, 0.50, 0.58, 0.62, 0.45]


#: the melted start: the FCC lattice sheared as a smooth e_n = 0.9 fluid for 20 strain units
#: (random at N = 500 up to φ ≈ 0.6), then ``relax`` collisions per particle at the point's own
#: e_n and γ̇ before the production; a VACF window counts while its Q6 stays below ``q6_max``
MELT = dict(e_n=0.9, strain=20.0, relax=400.0, q6_max=0.1)


def protocol(quick: bool) -> dict[str, Any]:
    """Run lengths and grids of the paper protocol or of ``--quick``."""
    if quick:
        return dict(name="quick", equilibrate=1500.0, produce=1500.0, min_span=8.0,
                    d_frames=800, isf_frames=1200, vacf_windows=3,
                    vacf_lag={"sheared": 1.0, "eq": 5.0}, vacf_window_max=1000, n_blocks=10,
                    phi=[0.45, 0.52, 0.56], elastic_phi=[0.20, 0.45],
                    vacf_phi_elastic=[0.20, 0.45, 0.50, 0.55], seed=1, melt=MELT)
    return dict(name="paper", equilibrate=2e4, produce=2e4, min_span=20.0,
                d_frames=1000, isf_frames=2000, vacf_windows=4,
                vacf_lag={"sheared": 1.5, "eq": 10.0}, vacf_window_max=2500, n_blocks=20,
                phi=[0.40, 0.44, 0.48, 0.50, 0.52, 0.54, 0.56, 0.58, 0.60, 0.62],
                elastic_phi=[0.20, 0.40, 0.45, 0.48],
                vacf_phi_elastic=[0.20, 0.45, 0.50, 0.55], seed=1, melt=MELT)



def points_of(pr: dict[str, Any]) -> list[Point]:
    """Every trajectory of the protocol, the single-figure points first (then the φ sweeps)."""
    pts: dict[str, Point] = {}

    def add(p: Point) -> None:
        old = pts.get(p.name)
        if old is None:
            pts[p.name] = p
        else:  # one trajectory, several figures: keep the larger frame count
            pts[p.name] = Point(**{**asdict(old), "frames": max(old.frames, p.frames),
                                   "figs": tuple(sorted(set(old.figs) | set(p.figs)))})

    fi, fd, ff = pr["isf_frames"], pr["d_frames"], 0
    # fig 5: smooth e_n = 0.9, φ = 0.58, N = 256 and 500
    for n, seed in (FIG05_SMALL, (500, None)):
        add(Point(0.58, 0.9, -1.0, n=n, frames=fi, figs=("fig05",), seed=seed,
                  ordered=n == FIG05_SMALL[0]))
    # the N = 256 box of the protocol's seed, listed beside the one that orders (it orders too)
    add(Point(0.58, 0.9, -1.0, n=256, frames=fi, figs=("fig05_seed1",), ordered=True))
    # figs 10–12: rough e_n = 0.9 sheared, elastic rough at equilibrium
    add(Point(0.57, 0.9, 1.0, frames=fi, figs=("fig10", "fig11", "fig12")))
    for phi in (0.55, 0.50):
        add(Point(phi, 0.9, 1.0, frames=fi, figs=("fig11",)))
    for phi in (0.45, 0.50):  # seed 001: φ = 0.50 "has become ordered (crystallized)"
        add(Point(phi, 1.0, 1.0, shear_rate=0.0, frames=fi, figs=("fig10",),
                  ordered=phi > PHI_FREEZING))
    # fig 14: VACF of the sheared rough fluid; fig 13: elastic smooth at equilibrium
    for phi in (0.45, 0.50, 0.55):
        add(Point(phi, 0.9, 1.0, kind="fine", frames=ff, figs=("fig14",)))
    for phi in pr["vacf_phi_elastic"]:
        if phi < PHI_FREEZING:
            add(Point(phi, 1.0, -1.0, shear_rate=0.0, kind="fine", frames=ff, figs=("fig13",)))
            continue
        for seed in MELT_SEEDS.get(round(phi, 3), (None,)):
            add(Point(phi, 1.0, -1.0, shear_rate=0.0, kind="fine", frames=ff, figs=("fig13",),
                      seed=seed, start="melt"))
        add(Point(phi, 1.0, -1.0, shear_rate=0.0, kind="fine", frames=ff, figs=("fig13_fcc",),
                  ordered=True))
    # figs 6–8: the φ sweeps; fig 8's e_n = 1 points are elastic smooth spheres at equilibrium
    for phi in pr["elastic_phi"]:
        add(Point(phi, 1.0, -1.0, shear_rate=0.0, frames=fd, figs=("fig08", "enskog")))
    # the sweeps in passes over φ (every family at the first φ, then the next ...), so that an
    # interrupted run already covers every family
    order = sorted(pr["phi"], key=lambda f: (PHI_PRIORITY.index(f) if f in PHI_PRIORITY
                                             else len(PHI_PRIORITY), f))
    for phi in order:
        for (a, t) in D_FAMILIES:
            if phi <= PAPER_PHI_MAX[(a, t)] + 1e-9:
                figs = ("fig06", "fig07", "fig08") if t == -1.0 and a in (0.95, 0.6) \
                    else ("fig07", "fig08")
                add(Point(phi, a, t, frames=fd, figs=figs))
    return list(pts.values())



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=None,
                    help=f"output directory (default {DEFAULT_OUT.relative_to(DEFAULT_OUT.parents[2])}, "
                         "with --quick its quick/ subfolder)")
    ap.add_argument("--quick", action="store_true", help="minutes-long version, same outputs")
    ap.add_argument("--no-run", action="store_true",
                    help="only analyse/draw the points already written")
    ap.add_argument("--only", default=None,
                    help="comma-separated figure tags (fig05,fig08,enskog,…): run only their points")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--rerun-migrated", action="store_true",
                    help="recompute the migrated points that feed a curve figure (figs 5, 10-14; "
                         "the migration kept their numbers, not their curves)")
    ap.add_argument("--migrate", metavar="SOURCE", default=None,
                    help="move the points of OUT/diffusion.csv + checks.json (the old per-point "
                         "cache, SOURCE naming its commit) into OUT/store, then stop")
    ns = ap.parse_args(argv)
    if ns.out is None:
        ns.out = str(DEFAULT_OUT / "quick" if ns.quick else DEFAULT_OUT)
    try:
        out_folder(ns.out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    pr = protocol(ns.quick)
    pts = points_of(pr)
    if ns.migrate:
        from hybridshear.workflow.dynamics_migrate import migrate
        out = Path(ns.out)
        done = migrate(Store(out / STORE), out / "diffusion.csv", out / "checks.json", pr,
                       pts, ns.migrate)
        print(f"{len(done)} points migrated into {out / STORE}")
        return 0
    if ns.only:
        tags = {s.strip() for s in ns.only.split(",") if s.strip()}
        pts = [p for p in pts if tags & set(p.figs)]
        if not pts:
            print(f"--only={ns.only!r} selects no points (tags: fig05, fig05_seed1, fig06, fig07, "
                  "fig08, fig10, fig11, fig12, fig13, fig13_fcc, fig14, enskog)", file=sys.stderr)
            return 2
    t0, c0 = time.time(), cpu_seconds()
    if ns.only and not ns.no_run:
        # run the selection, then draw from everything present
        run_workflow(Path(ns.out), pr, pts, run=True, progress=not ns.quiet,
                     rerun_migrated=ns.rerun_migrated, write=False)
        res = run_workflow(Path(ns.out), pr, points_of(pr), run=False, progress=False)
    else:
        res = run_workflow(Path(ns.out), pr, pts, run=not ns.no_run, progress=not ns.quiet,
                           rerun_migrated=ns.rerun_migrated)
    print(f"{len(res['analyses'])} points analysed in {time.time() - t0:.0f} s wall, "
          f"{cpu_seconds() - c0:.0f} s CPU; outputs in {ns.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
