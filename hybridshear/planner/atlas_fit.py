"""The planner's model refitted from the speed–accuracy atlas, and its held-out check.

:func:`fit_from_atlas` reads the atlas's ``points.csv`` (every method point against its scene's
extrapolated EDMD reference; ``workflows/atlas.py``) and fits the model of
:mod:`hybridshear.planner.model` (same schema, same cost and error laws) from it, leaving out the
held-out scenes:

* EDMD: the largest N of its runs (``n_max``: the planner recommends no larger box, the finite-N
  law being measured up to it); cost per particle collision κ(φ) (median over smooth runs,
  equilibration included); the noise correction σ_true/σ_block = √(1 + c_f(φ)/c) fitted to the
  scatter of repeated runs of one box (:func:`fit_noise_correction`: block errors of 20 blocks
  miss the correlations longer than a block, ×1.5 at c = 500, ×1.05 at c = 10⁴) and the
  equilibration per φ from the transient checks (:func:`fit_equilibration`); noise
  amplitudes A = σ_rel √(N c) per φ, and per (φ, e_n) in ``stat_A_e_n`` (rms over runs); the
  finite-N bias c0 N^-p (1 − e_n²)/0.19 fitted to the mean over run lengths of the largest
  |relative error| over T, p, −P_xy, ν of the N < 1000 runs against the 1/N-extrapolated reference;
  rough/smooth factors of κ and A from the rough scenes and the smooth ones at the same (φ, e_n).
* DSMC: CPU per particle collision a + b/δt (least squares); A per φ and per (φ, e_n); Enskog's
  error per e_n (the mean signed relative difference of the δt ≤ 0.1 runs from the reference, a
  table in φ per e_n, interpolated in e_n by :func:`hybridshear.planner.model.enskog_error`).
* theory: the gap between the theory and DSMC per φ (largest over e_n) for T and −P_xy.
* LAMMPS: stiffness bias β(φ) t_c per observable from the t_c/50 rungs, noise A/√cpu and cost
  per (N/500)√(k/10⁵).
* D: the atlas holds no D yet; the D noise table of ``base`` (the shipped model) is kept and said so
  in ``source``.

:func:`held_out_rows` turns the planner's answers on the held-out scenes into rows to check against
the atlas's references (the runs of the recommended settings are done by the workflow).
"""
from __future__ import annotations

import csv
import math
from typing import Any, Iterable

import numpy as np

from hybridshear.planner.model import (CONFIDENCE, DSMC_CMIN, DSMC_DT, DSMC_EQ, DSMC_N, EDMD_CMIN,
                                       EDMD_EQ, MODEL_SCHEMA, THEORY_CPU, contact_time,
                                       load_model)

#: atlas observable → planner key
PLANNED = {"T": "T", "pressure": "p", "shear_stress": "eta", "nu": "nu"}


def _f(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def read_points(path) -> list[dict[str, Any]]:
    """The rows of the atlas's ``points.csv`` with numbers parsed (a list of row dicts, as
    :func:`hybridshear.workflow.atlas.point_rows` makes them, is returned as it is)."""
    if isinstance(path, list):
        return path
    num = ("phi", "e_n", "e_t", "cpu_s", "n_particles", "produce", "equilibrate", "dt",
           "stiffness", "dt_fraction", "value", "error", "ref", "ref_error", "sys", "stat", "z",
           "bound")
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            r = dict(r)
            for k in num:
                r[k] = _f(r.get(k))
            for k in ("reference_run", "ref_converged", "resolved"):
                r[k] = str(r.get(k)) == "True"
            out.append(r)
    return out


def _scene(r) -> tuple[float, float, float]:
    return (round(r["phi"], 4), round(r["e_n"], 4), round(r["e_t"], 4))


def _table(pairs: dict[float, list[float]], agg=np.mean) -> dict[str, list[float]]:
    xs = sorted(pairs)
    return {"phi": xs, "value": [float(agg(pairs[x])) for x in xs]}


def _rms(v: Iterable[float]) -> float:
    v = [x for x in v if math.isfinite(x)]
    return float(math.sqrt(np.mean(np.square(v)))) if v else math.nan


def _usable(rows, method):
    return [r for r in rows if r["method"] == method and r["status"] == "ok"
            and r["observable"] in PLANNED and math.isfinite(r["sys"]) and r["ref_converged"]]


def _a_tables(rows, scale) -> tuple[dict, dict]:
    """Noise amplitude tables: per φ ({obs: table}) and per e_n ({e_n: {obs: table}})."""
    by_phi: dict[str, dict[float, list[float]]] = {o: {} for o in PLANNED.values()}
    by_en: dict[str, dict[str, dict[float, list[float]]]] = {}
    for r in rows:
        o = PLANNED[r["observable"]]
        a = r["stat"] * scale(r)
        if not math.isfinite(a):
            continue
        by_phi[o].setdefault(r["phi"], []).append(a)
        by_en.setdefault(f"{r['e_n']:g}", {p: {} for p in PLANNED.values()})[o].setdefault(
            r["phi"], []).append(a)
    tab = {o: _table(v, _rms) for o, v in by_phi.items() if v}
    tab_en = {k: {o: _table(v, _rms) for o, v in d.items() if v} for k, d in by_en.items()}
    return tab, tab_en


def _keep_base(table: dict, base: dict, observables) -> list[str]:
    """Fill the observables ``table`` has no atlas data for from the base model's ``base``
    (in place); returns their names, which the model's ``source`` lists."""
    kept = [o for o in observables if o not in table and o in base]
    for o in kept:
        table[o] = base[o]
    return kept


#: checks whose failure says a run was still in its transient (its start not relaxed)
TRANSIENT_CHECKS = ("steady_state_T", "steady_state_shear_stress", "equilibration_T",
                    "equilibration_shear_stress", "ordering_Q6", "ordering_q6")
#: an equilibration length is long enough at φ where at most this fraction of the runs that
#: used it failed a check of :data:`TRANSIENT_CHECKS`
TRANSIENT_RATE = 0.1
#: the grid of c_f (collisions per particle) the noise correction is fitted on
_CF_GRID = np.concatenate([[0.0], np.geomspace(10.0, 2.0e4, 200)])


def _of(rows, method: str) -> list[dict[str, Any]]:
    """The rows of one method."""
    return [r for r in rows if r["method"] == method]


def _clean_row(r) -> bool:
    """A usable run that failed no check (or, at most, homogeneity): its error is a noise."""
    return r["status"] in ("ok", "warning") and (r.get("failed_checks") or "") in ("",
                                                                                 "homogeneity")


def repeat_rows(rows) -> list[dict[str, Any]]:
    """Every EDMD run against the other runs of its own box (the same scene and N: reference
    sizes, cheap settings, probes, top-ups, planner runs): per observable of :data:`PLANNED`
    its relative deviation ``d`` from the inverse-variance mean of the clean runs at least
    twice as long (runs that agree: χ² probability ≥ 0.01), its own block error ``rel`` and
    the mean's ``rel_m`` (both relative to the mean), its run length ``c``, φ and whether it
    is clean (:func:`_clean_row`)."""
    from scipy.stats import chi2
    box: dict[tuple, list[dict]] = {}
    for r in _of(rows, "edmd"):
        v, e = _f(r.get("value")), _f(r.get("error"))
        if r["observable"] not in PLANNED or not math.isfinite(v) \
                or not e > 0 or r["status"] not in ("ok", "warning") \
                or not math.isfinite(_f(r.get("produce"))):
            continue
        box.setdefault(_scene(r) + (int(r["n_particles"]), r["observable"]), []).append(r)
    out = []
    for rs in box.values():
        for x in rs:
            others = [y for y in rs if y is not x and _clean_row(y)
                      and y["produce"] >= 2.0 * x["produce"]]
            if not others:
                continue
            w = np.array([1.0 / y["error"] ** 2 for y in others])
            v = np.array([y["value"] for y in others])
            m = float(np.dot(w, v) / w.sum())
            if len(others) > 1 and chi2.sf(float(np.dot(w, (v - m) ** 2)), len(others) - 1) \
                    < 0.01:
                continue
            if not m:
                continue
            out.append({"phi": x["phi"], "c": x["produce"], "d": (x["value"] - m) / abs(m),
                        "rel": x["error"] / abs(m), "rel_m": 1.0 / math.sqrt(w.sum()) / abs(m),
                        "clean": _clean_row(x), "scene": _scene(x), "n": int(x["n_particles"]),
                        "observable": x["observable"]})
    return out


def noise_factor(c: float, c_f: float) -> float:
    """σ_true/σ_block = √(1 + c_f/c) of a run of c collisions per particle (its block errors
    miss the correlations longer than a block, c/20, whose share falls as 1/c)."""
    return math.sqrt(1.0 + c_f / c)


def z_values(rep: list[dict], c_f: float | None = None) -> np.ndarray:
    """z = d/√((f σ)² + σ_m²) of :func:`repeat_rows` (f = :func:`noise_factor` at ``c_f``;
    1 without it: the block errors as they are)."""
    f2 = [1.0 + (c_f / r["c"] if c_f else 0.0) for r in rep]
    return np.array([r["d"] / math.sqrt(f * r["rel"] ** 2 + r["rel_m"] ** 2)
                     for r, f in zip(rep, f2)])


def _fit_cf(rep: list[dict]) -> float:
    """The c_f of :func:`noise_factor` that maximises the normal likelihood of the deviations
    (variance (1 + c_f/c) σ² + σ_m²), on :data:`_CF_GRID`."""
    d = np.array([r["d"] for r in rep])
    s2 = np.array([r["rel"] ** 2 for r in rep])
    m2 = np.array([r["rel_m"] ** 2 for r in rep])
    c = np.array([r["c"] for r in rep])
    best = None
    for cf in _CF_GRID:
        v = (1.0 + cf / c) * s2 + m2
        nll = float(np.sum(d * d / v + np.log(v)))
        if best is None or nll < best[0]:
            best = (nll, float(cf))
    return best[1]


def fit_noise_correction(rows) -> dict[str, Any] | None:
    """σ_true/σ_block of EDMD (:func:`noise_factor`) as a table of c_f in φ: per φ of the data
    the c_f fitted (:func:`_fit_cf`) to the clean runs' deviations from the other runs of their
    own box (:func:`repeat_rows`) at that φ and its neighbours in the table (a running window:
    one φ alone holds 60–170 runs); None without such runs.  ``rms_z`` gives the width of z
    before (block errors) and after."""
    rep = [r for r in repeat_rows(rows) if r["clean"]]
    phis = sorted({r["phi"] for r in rep})
    if not phis:
        return None
    cf = []
    for i, _ in enumerate(phis):
        win = set(phis[max(0, i - 1):i + 2])
        cf.append(_fit_cf([r for r in rep if r["phi"] in win]))
    table = {"phi": phis, "c_f": cf}
    after = np.concatenate([z_values([r for r in rep if r["phi"] == p], c) for p, c in
                            zip(phis, cf)])
    return dict(table, form="sigma = sigma_block * sqrt(1 + c_f/c)", n_runs=len(rep),
                rms_z_block=float(np.sqrt(np.mean(z_values(rep) ** 2))),
                rms_z_corrected=float(np.sqrt(np.mean(after ** 2))))


def fit_equilibration(rows) -> dict[str, Any] | None:
    """EDMD equilibration length (collisions per particle) per φ, from what the checks said
    of the runs: the shortest equilibration of the data at that φ and its neighbours in the
    table whose runs (at N of a disordered box,
    :func:`hybridshear.planner.model.smallest_disordered_n`) failed a check of
    :data:`TRANSIENT_CHECKS` at most :data:`TRANSIENT_RATE` of the time, at least the planner's
    EDMD_EQ; where every length tried fails more often, twice the longest (φ 0.6: the pilots of
    1000 + 1000 collisions per particle still order or drift in 5 of 33 runs).  None without
    EDMD runs.  ``transient_failures`` gives per φ and length the failed and all runs."""
    from hybridshear.planner.model import smallest_disordered_n
    runs: dict[float, dict[float, list[bool]]] = {}
    for r in _of(rows, "edmd"):
        if r["observable"] != "T" or r["status"] not in (
                "ok", "warning") or not math.isfinite(_f(r.get("equilibrate"))) \
                or not math.isfinite(_f(r.get("n_particles"))):
            continue
        if r["n_particles"] < smallest_disordered_n(r["phi"], r["e_n"]):
            continue
        failed = set((r.get("failed_checks") or "").split())
        runs.setdefault(r["phi"], {}).setdefault(float(r["equilibrate"]), []).append(
            bool(failed & set(TRANSIENT_CHECKS)))
    if not runs:
        return None
    phis, vals, rates = sorted(runs), [], []
    for i, _ in enumerate(phis):   # φ and its neighbours in the table, as the noise fit
        by: dict[float, list[bool]] = {}
        for q in phis[max(0, i - 1):i + 2]:
            for e, f in runs[q].items():
                by.setdefault(e, []).extend(f)
        ok = [e for e in sorted(by) if np.mean(by[e]) <= TRANSIENT_RATE]
        vals.append(max(EDMD_EQ, ok[0] if ok else 2.0 * max(by)))
        rates.append({f"{e:g}": [int(sum(by[e])), len(by[e])] for e in sorted(by)})
    return {"phi": phis, "value": vals, "transient_failures": rates,
            "rule": f"shortest equilibration with transient-check failures <= {TRANSIENT_RATE:g}"}


def fit_from_atlas(points_csv, exclude: Iterable[tuple[float, float, float]] = (),
                   base: dict | None = None) -> dict[str, Any]:
    """The planner model (schema ``hybridshear.plan_model/1``) fitted to the atlas's points
    (module docstring), without the scenes ``exclude`` ((φ, e_n, e_t) triples)."""
    excl = {(round(p, 4), round(e, 4), round(t, 4)) for p, e, t in exclude}
    # a finite-box reference (a scene without an infinite-box limit) is no infinite-system value:
    # the model's biases are errors against one, so those scenes stay out of the fit
    rows = [r for r in read_points(points_csv) if _scene(r) not in excl
            and r.get("reference_kind") != "finite box"]
    base = base or load_model()
    smooth = [r for r in rows if r["e_t"] == -1.0]
    phis = sorted({r["phi"] for r in smooth if r["ref_converged"]})
    if not phis:
        raise ValueError(f"{points_csv}: no smooth scene with a converged reference outside the "
                         "held-out ones")

    # ---- EDMD
    ed = _usable(smooth, "edmd")
    kap = {}
    for r in ed:
        if r["observable"] == "T" and r["cpu_s"] > 0:
            kap.setdefault(r["phi"], []).append(
                r["cpu_s"] / (r["n_particles"] * (r["equilibrate"] + r["produce"])))
    stat_a, stat_a_en = _a_tables(ed, lambda r: math.sqrt(r["n_particles"] * r["produce"]))
    kept = _keep_base(stat_a, base["edmd"]["stat_A"], [*PLANNED.values(), "D"])
    groups: dict[tuple, list[float]] = {}
    for r in ed:
        if not r["reference_run"] and r["n_particles"] < 1000:
            key = (_scene(r), r["n_particles"], r["produce"])
            groups.setdefault(key, []).append(abs(r["sys"]) * 0.19 / max(1 - r["e_n"] ** 2,
                                                                          1e-6))
    per_n: dict[tuple, list[float]] = {}
    for (sc, n, _), v in groups.items():
        per_n.setdefault((sc, n), []).append(max(v))
    xs = [math.log(n) for (_, n) in per_n]
    ys = [math.log(max(float(np.mean(v)), 1e-4)) for v in per_n.values()]
    if len(set(xs)) >= 2:
        slope, logc0 = np.polyfit(xs, ys, 1)
        p_fn = float(np.clip(-slope, 0.5, 4.0))
        logc0 = float(np.mean(np.array(ys) + p_fn * np.array(xs)))
    else:
        p_fn, logc0 = base["edmd"]["finite_n"]["p"], math.log(base["edmd"]["finite_n"]["c0"])
    sizes = [r["n_particles"] for r in ed if math.isfinite(r["n_particles"])]
    edmd = {"kappa_cpu_per_particle_collision": _table(kap, np.median), "stat_A": stat_a,
            "n_max": int(max(sizes)) if sizes else None,
            "stat_A_e_n": stat_a_en,
            "finite_n": {"c0": float(math.exp(logc0)), "p": p_fn, "n_points": len(xs)},
            "equilibrate": EDMD_EQ, "produce_min": EDMD_CMIN}
    noise = fit_noise_correction(smooth)
    if noise is not None:
        edmd["noise_correction"] = noise
    eq = fit_equilibration(rows)
    if eq is not None:
        edmd["equilibrate_phi"] = eq
    rough = _fit_rough(rows)
    edmd["rough"] = rough if rough else base["edmd"].get("rough")

    # ---- DSMC
    ds = _usable(smooth, "dsmc")
    t_rows = [r for r in ds if r["observable"] == "T" and r["cpu_s"] > 0]
    if t_rows:
        lhs = np.array([r["cpu_s"] / (r["n_particles"] * (r["equilibrate"] + r["produce"]))
                        for r in t_rows])
        mat = np.array([[1.0, 1.0 / r["dt"]] for r in t_rows])
        (ca, cb), *_ = np.linalg.lstsq(mat, lhs, rcond=None)
        ca, cb = max(float(ca), 0.0), max(float(cb), 0.0)
    else:
        ca, cb = base["dsmc"]["cpu_a"], base["dsmc"]["cpu_b"]
    ds_a, ds_a_en = _a_tables(ds, lambda r: math.sqrt(r["n_particles"] * r["produce"]))
    ens: dict[str, dict[str, dict[float, list[float]]]] = {}
    for r in ds:
        if r["dt"] <= 0.1 + 1e-9:
            ens.setdefault(f"{r['e_n']:g}", {o: {} for o in PLANNED.values()})[
                PLANNED[r["observable"]]].setdefault(r["phi"], []).append(r["sys"])
    enskog = {k: {o: {"phi": sorted(t), "value": [abs(float(np.mean(t[p]))) for p in sorted(t)]}
                  for o, t in d.items() if t} for k, d in ens.items()}
    kept_dsmc = _keep_base(ds_a, base["dsmc"]["stat_A"], PLANNED.values())
    dsmc = {"cpu_a": ca, "cpu_b": cb, "stat_A": ds_a,
            "stat_A_e_n": ds_a_en, "enskog": enskog or base["dsmc"]["enskog"],
            "equilibrate": DSMC_EQ, "produce_min": DSMC_CMIN, "n": DSMC_N, "dt": DSMC_DT}

    # ---- theory: its gap to DSMC
    th = {(_scene(r), PLANNED[r["observable"]]): r["sys"] for r in _usable(smooth, "theory")}
    gap: dict[str, dict[float, list[float]]] = {"T": {}, "eta": {}}
    for (sc, o), v in th.items():
        if o in gap:
            d = [r["sys"] for r in ds if _scene(r) == sc and PLANNED[r["observable"]] == o
                 and r["dt"] <= 0.1 + 1e-9]
            if d:
                gap[o].setdefault(sc[0], []).append(abs(v - float(np.mean(d))))
    closure = {o: (_table(g, np.max) if g else base["theory"]["closure_gap"][o])
               for o, g in gap.items()}

    # ---- LAMMPS
    lm = _usable(rows, "lammps")
    beta: dict[str, dict[float, list[float]]] = {o: {} for o in PLANNED.values()}
    la: dict[str, dict[float, list[float]]] = {o: {} for o in PLANNED.values()}
    lk: dict[float, list[float]] = {}
    for p in sorted({r["phi"] for r in lm}):
        for o_atlas, o in PLANNED.items():
            rung = [r for r in lm if r["phi"] == p and r["observable"] == o_atlas
                    and r["dt_fraction"] == 50.0 and r["e_t"] == -1.0]
            if rung:
                x = np.array([contact_time(r["stiffness"]) for r in rung])
                y = np.array([r["sys"] for r in rung])
                beta[o][p] = [float(np.dot(x, y) / np.dot(x, x))]
                la[o][p] = [_rms([r["stat"] * math.sqrt(r["cpu_s"]) for r in rung])]
        sel = [r for r in lm if r["phi"] == p and r["observable"] == "T"]
        if sel:
            lk[p] = [float(np.median([r["cpu_s"] * 500.0 / r["n_particles"]
                                      / (math.sqrt(r["stiffness"] / 1e5) * r["dt_fraction"] / 50.0)
                                      for r in sel]))]
    lammps = {"bias_per_tc": {o: _table(v) for o, v in beta.items() if v}
              or base["lammps"]["bias_per_tc"],
              "stat_A_cpu": {o: _table(v) for o, v in la.items() if v}
              or base["lammps"]["stat_A_cpu"],
              "kappa_cpu_N500_k1e5": _table(lk) if lk else base["lammps"]["kappa_cpu_N500_k1e5"],
              "dt_fraction": 50.0}
    for o in PLANNED.values():  # an observable without LAMMPS data keeps the base one
        for k in ("bias_per_tc", "stat_A_cpu"):
            if o not in lammps[k] and o in base["lammps"][k]:
                lammps[k][o] = base["lammps"][k][o]

    used = sorted({_scene(r) for r in rows if r["ref_converged"]})
    return {"schema": MODEL_SCHEMA,
            "source": {"atlas": points_csv if isinstance(points_csv, str) else "points rows",
                       "held_out": sorted(excl),
                       "scenes": used, "diffusion": "kept from the shipped model (no D in the "
                                                    "atlas)",
                       "kept_from_base": {"edmd_stat_A": kept, "dsmc_stat_A": kept_dsmc}},
            "e_n_data": float(np.median([s[1] for s in used])) if used else 0.9,
            "phi_data": phis, "confidence": CONFIDENCE,
            "edmd": edmd, "dsmc": dsmc, "theory": {"closure_gap": closure, "cpu_s": THEORY_CPU},
            "lammps": lammps}


def _fit_rough(rows) -> dict[str, Any] | None:
    """Rough/smooth factors of EDMD κ and A over the (φ, e_n) pairs the atlas has both of."""
    ed = _usable(rows, "edmd")
    by: dict[tuple, dict[str, list]] = {}
    for r in ed:
        key = (round(r["phi"], 4), round(r["e_n"], 4))
        d = by.setdefault(key, {"rough": [], "smooth": []})
        d["rough" if r["e_t"] > -1.0 else "smooth"].append(r)
    cost, stat = [], {o: [] for o in PLANNED.values()}
    for d in by.values():
        if not d["rough"] or not d["smooth"]:
            continue
        k = {s: float(np.median([r["cpu_s"] / (r["n_particles"] * (r["equilibrate"] +
                                                                   r["produce"]))
                                 for r in d[s] if r["observable"] == "T"])) for s in d}
        cost.append(k["rough"] / k["smooth"])
        for o_atlas, o in PLANNED.items():
            a = {s: _rms([r["stat"] * math.sqrt(r["n_particles"] * r["produce"]) for r in d[s]
                          if r["observable"] == o_atlas]) for s in d}
            if all(math.isfinite(v) and v > 0 for v in a.values()):
                stat[o].append(a["rough"] / a["smooth"])
    if not cost:
        return None
    return {"cost_factor": float(np.median(cost)),
            "stat_factor": {o: float(np.median(v)) if v else 1.0 for o, v in stat.items()},
            "n_pairs": len(cost), "e_t": 1.0}
