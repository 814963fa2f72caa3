"""The atlas's report from whatever its store holds: tables, charts, maps, cost and progress.

:func:`write_report` writes into ``OUT``: ``references.csv`` (per scene and observable the 1/N
extrapolated EDMD reference, :func:`hybridshear.workflow.atlas.reference`), ``points.csv`` (every
method point against it, :func:`hybridshear.workflow.atlas.point_rows`), ``charts/<scene>.png``
(:func:`hybridshear.workflow.atlas_figures.scene_chart`), ``maps.png`` and ``maps.csv``
(:func:`hybridshear.workflow.atlas_figures.maps`), ``cost.json`` (CPU spent, estimated remaining,
fraction done) and ``report.md`` (the maps in words).
"""
from __future__ import annotations

import json
import math

import numpy as np
from pathlib import Path
from typing import Any

from hybridshear import methods
from hybridshear.sweep.store import Store
from hybridshear.workflow import atlas
from hybridshear.workflow.atlas_figures import failure_summary, maps, scene_chart

TOLERANCES = {"best_1": 0.01, "best_5": 0.05}
#: a scene gets its chart once one of these has a point beside the reference runs
_SIMULATIONS = {"edmd", "dsmc", "lammps"}


def scene_summary(sc: atlas.AtlasScene, rows: list[dict], ref: dict,
                  target: float = atlas.FULL.target) -> dict[str, Any]:
    """Reference converged (all five observables), its largest relative error, cheapest at 1 %
    and 5 % (judged where the reference has all five observables from ≥ 3 sizes and is
    :data:`~hybridshear.workflow.atlas.REF_MARGIN` times more precise than the tolerance), and
    the failures.  A finite-box reference (no infinite-box limit) judges only the points it can
    be compared with (:func:`~hybridshear.workflow.atlas.judged_against`); its summary names the
    box, L/L_c and the difference of DSMC and theory from it."""
    full = bool(ref) and all(k in ref and ref[k]["n_sizes"] >= 3 for k in atlas.OBSERVABLES)
    err = max(ref[k]["rel_error"] for k in atlas.OBSERVABLES) if full else math.inf
    conv = full and all(ref[k]["converged"] for k in atlas.OBSERVABLES)
    kind = next(iter(ref.values())).get("reference_kind", atlas.KIND_LINE) if ref else ""
    finite = kind == atlas.KIND_FINITE
    off_line = [] if finite else [k for k in atlas.OBSERVABLES if full and
                                  ref[k].get("fit_p", math.nan) < atlas.FIT_P_MIN]
    why = []
    if finite:
        r = ref["T"]
        why.append(f"no infinite-box limit: {r['finite_box_why'].split(': no infinite')[0]}; "
                   f"reference the finite box N = {r['reference_size']} (L/L_c = "
                   f"{r['L_over_Lc']:.2f}, its own error, no extrapolation)"
                   + ("" if r.get("homogeneity_verified") else
                      "; its homogeneity not yet judged (a probe with mode samples is planned)"))
    if not finite and ref and (ref.get("T") or {}).get("finite_box_why"):
        why.append(ref["T"]["finite_box_why"])   # the box's evidence, no critical size below
    if full and err > target * (1 + 1e-9):
        why.append(f"±{100 * err:.2g} %, above the {100 * target:g} % target")
    dropped = next((r.get("dropped_sizes") for r in ref.values() if r.get("dropped_sizes")), "")
    if dropped:   # sizes left out of the extrapolation by the homogeneity check
        why.append(dropped)
    if off_line:
        why.append("sizes off the 1/N line in " + ", ".join(
            f"{k} (χ² {ref[k]['chi2']:.3g})" for k in off_line))
    if kind == atlas.KIND_QUADRATIC:
        why.append("extrapolated with a 1/N² term (the 1/N line failed; χ² " + ", ".join(
            f"{k} {ref[k]['chi2']:.3g}" for k in atlas.OBSERVABLES if k in ref) + ")")
    out = {"reference": conv, "reference_rel_error": err, "reference_why": "; ".join(why),
           "reference_kind": kind, "off_line": off_line, "failures": failure_summary(rows)}
    if finite:   # DSMC and theory against the box: a difference, not their error
        diff = {}
        for r in rows:
            if not methods.get(r["method"]).spatial and not r["reference_run"] and \
                    r["observable"] == "T" and math.isfinite(r["sys"]):
                diff[r["setting"]] = r["sys"]
        out["infinite_system_vs_box"] = diff
    for key, tol in TOLERANCES.items():  # a reference off its 1/N line judges nothing
        out[key + "_judged"] = (err * atlas.REF_MARGIN <= tol and not off_line
                                and (conv or not finite))
        out[key] = atlas.cheapest(rows, tol) if out[key + "_judged"] else None
    return out


def progress(d: atlas.Design, led: atlas.Ledger, lammps: bool) -> dict[str, Any]:
    """CPU seconds spent and remaining, points done, fraction done (by CPU)."""
    cs = atlas.cost_summary(d, led, lammps)
    ratios = [p for p in (atlas.pilot_estimate(sc, d, led) for sc in d.scenes) if p and p[0] > 0]
    factor = float(np.median([a / p for p, a in ratios])) if ratios else 1.0
    cs["pilot_underestimate_factor"] = factor
    cs["pilot_underestimate_scenes"] = len(ratios)
    cs["remaining_reference_cpu_s_raw"] = cs["remaining_reference_cpu_s"]
    # the pilot's underestimate applies to the runs sized from the pilot, not to the top-ups
    # (sized from the runs' own variance)
    top = cs.get("remaining_topup_cpu_s", 0.0)
    cs["remaining_reference_cpu_s"] = (cs["remaining_reference_cpu_s"] - top) * max(factor, 1.0) \
        + top
    remain = cs["remaining_reference_cpu_s"] + cs["remaining_other_cpu_s"]
    ref_done = sum(1 for sc in d.scenes
                   if all(r.get("converged") for r in atlas.reference(sc, d, led).values())
                   and atlas.reference(sc, d, led))
    cs.update(remaining_cpu_s=remain,
              fraction_done_by_points=(cs["points_done"] / (cs["points_done"]
                                                            + cs["points_still_planned"])
                                       if cs["points_done"] + cs["points_still_planned"] else None), spent_cpu_h=cs["spent_cpu_s"] / 3600.0,
              remaining_cpu_h=remain / 3600.0 if math.isfinite(remain) else None,
              fraction_done_by_cpu=(cs["spent_cpu_s"] / (cs["spent_cpu_s"] + remain)
                                    if math.isfinite(remain) and cs["spent_cpu_s"] + remain > 0
                                    else None),
              scenes=len(d.scenes), scenes_with_converged_reference=ref_done)
    return cs


def _words(d: atlas.Design, summ: dict[str, dict]) -> list[str]:
    lines = []
    for sc in d.scenes:
        s = summ.get(sc.name, {})
        finite = s.get("reference_kind") == atlas.KIND_FINITE
        if not (s.get("best_1_judged") or s.get("best_5_judged") or finite):
            continue
        if finite:
            parts = [f"{s['reference_why']}" + ("" if s.get("reference") else
                                                 " (not converged)")]
            diff = s.get("infinite_system_vs_box") or {}
            if diff:
                parts.append("DSMC and theory (an infinite homogeneous system) differ from the "
                             "box in T by " + ", ".join(f"{k} {100 * v:+.2g} %" for k, v in
                                                         sorted(diff.items()))
                             + " (not their error: the box's own excess is in it)")
            parts.append("settings judged only at the N of a reference box")
        else:
            parts = [] if s.get("reference") or not s.get("reference_why") else [
                f"(reference not converged: {s['reference_why']})"]
        for key, tol in TOLERANCES.items():
            b = s.get(key)
            if not s.get(key + "_judged"):
                parts.append(f"{100 * tol:g} %: reference not precise enough")
                continue
            parts.append(f"{100 * tol:g} %: " + (f"{b['setting']} ({b['cpu_s']:.3g} CPU s, bound "
                                                 f"{100 * b['bound']:.2g} %)" if b else "none"))
        lines.append(f"- {sc.label()}: " + "; ".join(parts))
    return lines


def write_report(d: atlas.Design, store: Store, out: Path, lammps: bool = True) -> dict[str, Any]:
    """Write the report files (module docstring) into ``out``; returns the progress dict."""
    out = Path(out)
    led = atlas.Ledger(store)
    bias = atlas._load_dsmc_bias()
    ref_rows: list[dict] = []
    pt_rows: list[dict] = []
    summ: dict[str, dict] = {}
    for sc in d.scenes:
        ref = atlas.reference(sc, d, led)
        for k, f in ref.items():
            r = {"phi": sc.phi, "e_n": sc.e_n, "e_t": sc.e_t, "observable": k}
            for c in atlas.REFERENCE_COLUMNS[4:]:
                v = f.get(c)
                r[c] = (" ".join(f"{x:.7g}" if isinstance(x, float) else str(x) for x in v)
                        if isinstance(v, (list, tuple)) else v)
            ref_rows.append(r)
        rows = atlas.point_rows(sc, d, led, ref, bias)
        pt_rows += rows
        summ[sc.name] = scene_summary(sc, rows, ref, d.target)
        if any(not r["reference_run"] and r["method"] in _SIMULATIONS for r in rows):
            scene_chart(sc, rows, ref, out / "charts" / f"{sc.name}.png")
    atlas.write_csv(ref_rows, out / "references.csv", atlas.REFERENCE_COLUMNS)
    atlas.write_csv(pt_rows, out / "points.csv", atlas.POINT_COLUMNS)
    maps(list(d.scenes), summ, out / "maps.png")
    map_rows = []
    for sc in d.scenes:
        s = summ[sc.name]
        r = {"phi": sc.phi, "e_n": sc.e_n, "e_t": sc.e_t, "reference_converged": s["reference"],
             "reference_rel_error": s["reference_rel_error"],
             "reference_kind": s.get("reference_kind", "")}
        for key in TOLERANCES:
            b = s.get(key)
            r[key + "_setting"] = b["setting"] if b else ""
            r[key + "_cpu_s"] = b["cpu_s"] if b else math.nan
            r[key + "_bound"] = b["bound"] if b else math.nan
        for m, (n, nf, nw, why) in s["failures"].items():
            r[f"{m}_run"], r[f"{m}_failed"], r[f"{m}_warning"], r[f"{m}_check"] = n, nf, nw, why
        map_rows.append(r)
    cols: list[str] = []
    for r in map_rows:
        cols += [k for k in r if k not in cols]
    atlas.write_csv(map_rows, out / "maps.csv", cols)
    prog = progress(d, led, lammps)
    (out / "cost.json").write_text(json.dumps(prog, indent=1, default=str) + "\n")
    text = [f"# Speed–accuracy atlas ({d.name})", "",
            f"CPU spent {prog['spent_cpu_h']:.2f} h (CPU seconds of the documents, measured on "
            "a shared, loaded machine); estimated remaining "
            + (f"{prog['remaining_cpu_h']:.2f} h" if prog["remaining_cpu_h"] is not None
               else "unknown (pilots missing)")
            + (f" (the pilots' estimate × {prog['pilot_underestimate_factor']:.2f}, the median "
               "ratio of the CPU the reference rounds took to what the pilot predicted, over "
               f"{prog['pilot_underestimate_scenes']} finished references)"
               if prog["pilot_underestimate_scenes"] else "")
            + f"; scenes with a converged reference {prog['scenes_with_converged_reference']} of "
              f"{prog['scenes']}; documents in the store {prog['documents']}.", "",
            "## Cheapest setting per scene (|Δ| + 2σ within the tolerance in all five observables)",
            ""] + (_words(d, summ) or ["(no scene has a converged reference yet)"])
    idle = [(sc, summ[sc.name]) for sc in d.scenes
            if summ.get(sc.name, {}).get("reference_why")
            and not (summ[sc.name].get("best_1_judged") or summ[sc.name].get("best_5_judged"))
            and summ[sc.name].get("reference_kind") != atlas.KIND_FINITE]
    if idle:
        text += ["", "## References that judge no setting yet", ""]
        text += [f"- {sc.label()}: {s['reference_why']}" for sc, s in idle]
    text += ["", "## Cost and order", "",
             "Remaining reference CPU per scene, from each scene's pilot (its per-block variance "
             "and its cost per particle collision), in the order the run takes them "
             "(cheapest first, fitted and held-out scenes alternating):", "",
             "| scene | reference CPU s still needed | settings CPU s still needed |",
             "|---|---|---|"]
    names = [sc.name for sc in atlas.scene_order(d, led)]
    est = {x["scene"]: x for x in prog["scene_order"]}
    text += [f"| {n} | {est[n]['reference_cpu_s']:.0f} | {est[n]['settings_cpu_s']:.0f} |"
             for n in names]
    text += ["", "## Files", "",
             "- `references.csv`: per scene and observable the EDMD reference extrapolated in 1/N "
             "(value, error, rel_error, n_sizes, the sizes, their run lengths and values, slope, "
             "χ², converged = rel_error ≤ target with ≥ 3 sizes, failed checks of its runs); "
             "`reference_kind` says what it is: `1/N extrapolation`, `1/N + 1/N² extrapolation` "
             "(four sizes or more whose 1/N line fails while the curved fit passes) or "
             "`finite box` (no infinite-box limit: T rises ever faster with L toward the critical "
             "size L_c of uniform shear flow; the reference is the largest box in use, "
             "`reference_size`, its own value and error), and `L_over_Lc` the largest box used "
             "over L_c (0: no instability known).  Against a finite box only the EDMD and LAMMPS "
             "points of a reference box's own N are judged (against that box); DSMC and the "
             "theory model an infinite homogeneous system, which such a scene does not have: their "
             "difference from the box is given in `points.csv` (`comparable` false) and judges "
             "nothing.",
             "- `points.csv`: every run against its scene's reference: `sys` = value/ref − 1 (the "
             "systematic part), `stat` = own standard error / ref (the statistical part), `z` = "
             "(value − ref)/combined standard error, `bound` = |sys| + 2 stat, CPU s, status and "
             "failed checks; DSMC rows carry the time-step bias of dsmc_bias/bias.json where it "
             "was measured (`dsmc_dt_bias`).",
             "- `charts/<scene>.png`: error against CPU per observable with the Pareto front; "
             "every setting named in the table beside the panels.",
             "- `maps.png`, `maps.csv`: cheapest setting reaching 1 % and 5 % per (φ, e_n), and "
             "the failure map per method.",
             "- `cost.json`: CPU spent and remaining, points done and still planned.",
             "- Reference runs written before the low-k mode samples were recorded have no "
             "homogeneity verdict.  They are accepted where the sizes lie on their 1/N line "
             "(the line, the shear-rate fit and the profile check are what a homogeneous box "
             "gives); where they lie off it, or the reference is a finite box, each size gets a "
             "homogeneity probe (its own seed, as long as its longest run, at most "
             f"{d.probe_produce:g} collisions per particle; `(homogeneity probe)` in "
             "`points.csv`), which drops "
             "the size if it fails.  One failed `shear_rate_fit` or `profile_linearity` of a "
             "reference run is followed by a check run of the same length; a second failure "
             "of that size drops it (a single ~3.9 σ test fails by chance in about one run of a "
             "hundred), unless a longer run of the size passed (a band or a bent profile is a "
             "state of the box, which a longer run shows more clearly, not less).",
             "- `plan_model.json`, `planner_check.csv`: the planner refitted without the "
             "held-out scenes, and its answers on them run and compared with the references.",
             "", "Resume: `nice -n 10 python workflows/atlas.py` (the store is "
             "`workflows/results/atlas/store`; a stopped run continues where it was)."]
    (out / "report.md").write_text("\n".join(text) + "\n")
    return prog
