"""``hybridshear analyze TRAJ``: every trajectory observable in one pass, as a result document."""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from hybridshear.checks import finish, warn
from hybridshear.errors import InputError
from hybridshear.progress import add_progress_flags, wanted

WHAT = ("msd", "isf", "vacf", "order", "profiles")


def _fit_range(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        a = b = float("nan")
    if not (np.isfinite(a) and np.isfinite(b)):
        raise argparse.ArgumentTypeError(f"--fit-range={text!r} is invalid: allowed TMIN,TMAX "
                                         "(finite numbers)")
    return a, b


def register(sub) -> None:
    p = sub.add_parser("analyze", help="analyse a trajectory (EDMD H5MD or LAMMPS dump)",
                       description=__doc__)
    p.add_argument("trajectory", metavar="TRAJ", help="H5MD file or LAMMPS dump custom file")
    p.add_argument("--what", default=",".join(WHAT),
                   help=f"comma-separated subset of {','.join(WHAT)} (default: all)")
    p.add_argument("--json", metavar="OUT", help="write the result document here")
    p.add_argument("--plot", metavar="DIR", help="write PNG plots into DIR")
    p.add_argument("--start", type=int, default=None, help="first frame")
    p.add_argument("--stop", type=int, default=None, help="stop before this frame")
    p.add_argument("--step", type=int, default=None, help="frame stride")
    p.add_argument("--dt", type=float, default=None,
                   help="LAMMPS dumps: MD time step (time = step × dt)")
    p.add_argument("--shear-rate", type=float, default=None,
                   help="LAMMPS dumps: shear rate (default: fitted from the box tilt)")
    p.add_argument("--n-blocks", type=int, default=5,
                   help="time blocks for standard errors of time correlations (default 5)")
    p.add_argument("--fit-range", type=_fit_range, default=None, metavar="TMIN,TMAX",
                   help="lag times fitted for D (default 10%%-50%% of a block)")
    p.add_argument("--isf-multiples", default="1,2,3",
                   help="k = 2 pi n / L for these n (default 1,2,3)")
    p.add_argument("--cutoff", type=float, default=1.1,
                   help="bond cutoff for Q6/q6 in diameters (default 1.1)")
    p.add_argument("--order-frames", type=int, default=50,
                   help="at most this many frames for Q6/q6 (default 50)")
    p.add_argument("--bins", type=int, default=None, help="bins across y for the profiles")
    add_progress_flags(p)
    p.set_defaults(func=main)


def run_analysis(path: str | Path, what=WHAT, *, start=None, stop=None, step=None, dt=None,
                 shear_rate=None, n_blocks: int = 5, fit_range=None, isf_multiples=(1, 2, 3),
                 cutoff: float = 1.1, order_frames: int = 50, bins=None,
                 verbose: bool = False) -> tuple[dict[str, Any], Any, Any]:
    """Open ``path`` and run the chosen analyses in one pass; return (results, meta, collection)."""
    from hybridshear.io.trajectory import open_trajectory

    bad = set(what) - set(WHAT)
    if bad or not what:
        raise InputError(f"--what={','.join(what)} is invalid: allowed a subset of {','.join(WHAT)}")
    u, meta = open_trajectory(path, dt=dt, shear_rate=shear_rate)
    try:
        return _run_open(u, meta, what, start, stop, step, n_blocks, fit_range, isf_multiples,
                         cutoff, order_frames, bins, verbose)
    except BaseException:
        meta.close()  # do not leave the file open on an error
        raise


def _run_open(u, meta, what, start, stop, step, n_blocks, fit_range, isf_multiples, cutoff,
              order_frames, bins, verbose):
    from hybridshear.analysis.base import AnalysisCollection
    from hybridshear.analysis.isf import SelfISF
    from hybridshear.analysis.msd import ShearMSD
    from hybridshear.analysis.order import BondOrder
    from hybridshear.analysis.profiles import ShearProfiles
    from hybridshear.analysis.vacf import VACF
    sel = np.arange(meta.n_frames)[slice(start, stop, step)]
    # a frame written twice (same time, e.g. around a restart) is used once
    keep = np.concatenate(([True], np.diff(meta.times[sel]) > 0)) if sel.size else sel
    if sel.size and not np.all(keep):
        meta.notes.append(f"{int(np.sum(~keep))} repeated frame(s) skipped")
        sel = sel[keep]
    n_sel = int(sel.size)
    if n_sel < 1:
        raise InputError(f"--start/--stop/--step select no frames of {meta.n_frames}")
    parts = {}
    if "msd" in what:
        parts["msd"] = ShearMSD(u, meta, n_blocks=n_blocks, fit_range=fit_range)
    if "isf" in what:
        parts["isf"] = SelfISF(u, meta, multiples=isf_multiples, n_blocks=n_blocks)
    if "vacf" in what:
        parts["vacf"] = VACF(u, meta)
    if "profiles" in what:
        parts["profiles"] = ShearProfiles(u, meta, n_bins=bins, n_blocks=max(2, min(10, n_sel)))
    if "order" in what:
        parts["order"] = BondOrder(u, meta, cutoff=cutoff,
                                   every=max(1, -(-n_sel // max(1, order_frames))))
    coll = AnalysisCollection(u, meta, parts, verbose=verbose)
    coll.run(frames=sel)
    return dict(coll.results), meta, coll


def green_kubo_limit(max_bias: float | None = None) -> float:
    """Largest Δt/τ whose trapezoid Green–Kubo bias is at most ``max_bias`` (default the VACF
    analysis' own :data:`hybridshear.analysis.vacf.GK_MAX_BIAS`)."""
    from hybridshear.analysis.vacf import GK_MAX_BIAS, trapezoid_bias
    b = GK_MAX_BIAS if max_bias is None else max_bias
    lo, hi = 0.0, 20.0
    for _ in range(60):  # trapezoid_bias increases with Δt/τ
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if trapezoid_bias(mid) <= b else (lo, mid)
    return lo


def msd_slope_change(time, msd: dict, fit_range) -> dict[str, float | None]:
    """(D_late − D_early)/D of each diagonal MSD component: the slopes fitted to the first and the
    second half of the lags in the fit window, relative to the slope over the whole window (0 for
    a straight line; None with fewer than 3 lags in a half)."""
    t = np.asarray(time, dtype=float)
    win = np.flatnonzero((t >= fit_range[0] - 1e-12) & (t <= fit_range[1] + 1e-12))
    half = win.size // 2
    out: dict[str, float | None] = {}
    for k in ("xx", "yy", "zz"):
        y = np.asarray(msd[k], dtype=float)
        if half < 3 or k not in msd:
            out[k] = None
            continue
        early, late, whole = (np.polyfit(t[w], y[w], 1)[0]
                              for w in (win[:half], win[half:], win))
        out[k] = float((late - early) / whole) if whole != 0 else None
    return out


def _summary(results: dict[str, Any], meta) -> tuple[dict, dict, dict]:
    from hybridshear.analysis.base import log_sample
    obs: dict[str, Any] = {}
    err: dict[str, Any] = {}
    diag: dict[str, Any] = {}
    if "profiles" in results:
        p = results["profiles"]
        for k in ("T", "T_rot", "T_total", "shear_rate_fit", "flow_intercept",
                  "temperature_tensor", "mean_spin"):
            if k in p:
                obs[k] = p[k]
                err[k] = p["errors"][k]
        obs["profiles"] = dict(p["profile"])
        obs["profiles_err"] = dict(p["profile_err"])
    if "msd" in results:
        m = results["msd"]
        for k in ("xx", "yy", "zz", "xy"):
            obs[f"D_{k}"] = m["D"][k]
            err[f"D_{k}"] = m["D_err"][k]
        if "D_raw" in m:
            for k, v in m["D_raw"].items():
                obs[f"D_raw_{k}"] = v
                err[f"D_raw_{k}"] = m["D_raw_err"][k]
        idx = log_sample(len(m["time"]))
        obs["msd"] = {"time": m["time"][idx], **{k: v[idx] for k, v in m["msd"].items()}}
        if "raw" in m:
            obs["msd_raw"] = {"time": m["time"][idx], **{k: v[idx] for k, v in m["raw"].items()}}
        diag["msd_fit_range"] = m["fit_range"]
        diag["nonaffine_source"] = m["source"]
        diag["D_blocks"] = {k: np.asarray(v).tolist() for k, v in m["D_blocks"].items()}
        diag["msd_slope_change"] = msd_slope_change(m["time"], m["msd"], m["fit_range"])
    if "isf" in results:
        s = results["isf"]
        for d in ("yy", "zz"):
            if f"D_{d}" in s:
                obs[f"D_isf_{d}"] = s[f"D_{d}"]
                err[f"D_isf_{d}"] = s[f"D_{d}_err"]
        idx = log_sample(len(s["time"]))
        obs["isf"] = {"time": s["time"][idx],
                      **{name: {"k": s["k"][name], "re": s["F"][name].real[idx],
                                "im": s["F"][name].imag[idx], "abs": s["abs_F"][name][idx]}
                         for name in s["F"]}}
        obs["isf_D"] = dict(s["D"])
        err["isf_D"] = dict(s["D_err"])
    if "vacf" in results:
        v = results["vacf"]
        idx = log_sample(len(v["time"]))
        obs["vacf"] = {"time": v["time"][idx], **{k: v["psi"][k][idx] for k in v["psi"]}}
        obs["vacf_green_kubo"] = dict(v["green_kubo"])
        diag["green_kubo_resolution"] = dict(v["green_kubo_resolution"])
        diag["green_kubo_max_resolution"] = green_kubo_limit()
        diag["frame_dt"] = float(v["time"][1]) if len(v["time"]) > 1 else None
    if "order" in results:
        o = results["order"]
        obs["Q6"], obs["q6"] = o["Q6"], o["q6"]
        err["Q6"], err["q6"] = o["Q6_err"], o["q6_err"]
        diag["bonds_per_particle"] = o["bonds_per_particle"]
        diag["order_frames"] = o["frames_used"]
    return obs, err, diag


def _plots(coll, outdir: Path) -> list[str]:
    """One PNG per analysis of the collection, drawn by the analysis' own ``plot()``."""
    import matplotlib
    matplotlib.use("Agg")
    from hybridshear.analysis.plotting import save
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, analysis in coll.analyses.items():
        axs = np.atleast_1d(analysis.plot())
        save(axs[0].figure, outdir / f"{name}.png")
        written.append(str(outdir / f"{name}.png"))
    return written


def main(ns: argparse.Namespace) -> int:
    from hybridshear.checks import finish, warn
    from hybridshear.io.result import cpu_seconds, make_result, write_result

    t0, c0 = time.time(), cpu_seconds()
    what = tuple(w.strip() for w in ns.what.split(",") if w.strip())
    try:
        mult = tuple(int(v) for v in ns.isf_multiples.split(","))
    except ValueError:
        raise InputError(f"--isf-multiples={ns.isf_multiples!r} is invalid: allowed integers "
                         ">= 1, comma-separated") from None
    if ns.step is not None and ns.step < 1:
        raise InputError(f"--step={ns.step} is invalid: allowed an integer >= 1")
    if ns.n_blocks < 2:
        raise InputError(f"--n-blocks={ns.n_blocks} is invalid: allowed an integer >= 2")
    from hybridshear.io.paths import check_paths
    check_paths({"--json": ns.json}, text=("--json",), stdout=("--json",),
                dirs={"--plot": ns.plot}, inputs={"TRAJ": ns.trajectory})
    results, meta, coll = run_analysis(
        ns.trajectory, what, start=ns.start, stop=ns.stop, step=ns.step, dt=ns.dt,
        shear_rate=ns.shear_rate, n_blocks=ns.n_blocks, fit_range=ns.fit_range,
        isf_multiples=mult, cutoff=ns.cutoff, order_frames=ns.order_frames, bins=ns.bins,
        verbose=wanted(ns.progress))
    obs, err, diag = _summary(results, meta)
    diag.update(n_frames=int(coll.n_frames), notes=list(meta.notes), format=meta.format)
    scene = dict(meta.scene)
    scene["trajectory"] = os.path.abspath(ns.trajectory)
    scene["analysis"] = {"what": list(what), "start": ns.start, "stop": ns.stop,
                         "step": ns.step, "n_blocks": ns.n_blocks, "fit_range": ns.fit_range,
                         "isf_multiples": list(mult), "cutoff": ns.cutoff,
                         "shear_rate": meta.shear_rate}
    cost = {"wall_s": time.time() - t0, "cpu_s": cpu_seconds() - c0,
            "frames": int(coll.n_frames)}
    # judged as every result (ordering, homogeneous shear, …: the checks a trajectory allows)
    doc = finish(make_result(meta.method, scene, obs, err, diag, cost, started=t0))
    if ns.plot:
        diag["plots"] = _plots(coll, Path(ns.plot))
        doc["diagnostics"]["plots"] = diag["plots"]
    # the analysis judges itself as a run does (checks.analysis: frames, VACF sampling, MSD fit)
    finish(doc, groups=("analysis",))
    if ns.json:
        write_result(ns.json, doc)
    line = [f"frames={coll.n_frames}"]
    for k in ("T", "shear_rate_fit", "D_xx", "D_yy", "D_zz", "D_xy", "Q6", "q6"):
        if k in doc["observables"] and doc["observables"][k] is not None:
            e = doc["errors"].get(k)
            line.append(f"{k}={doc['observables'][k]:.5g}"
                        + (f"±{e:.2g}" if isinstance(e, float) else ""))
    print(" ".join(line))
    for note in meta.notes:  # assumptions made while reading (e.g. dt inferred from the box tilt)
        print(f"hybridshear analyze: note: {note}", file=sys.stderr)
    warn(doc, "hybridshear analyze")
    meta.close()
    return 0
