"""``hybridshear plan``: the cheapest method and settings that meet a tolerance for a scene.

The answer comes from a small cost/error model fitted to the speed–accuracy data
(``workflows/speed_accuracy.py`` → ``speed_accuracy.csv``) and the cross-check report
(``workflows/crosscheck.py`` → ``crosscheck.csv``), shipped as ``hybridshear/data/plan_model.json``
and regenerable with :func:`fit_model` (``hybridshear plan --refit CSV [--crosscheck CSV]
--write-model PATH``).  :func:`hybridshear.planner.atlas_fit.fit_from_atlas` fits the same model
from the speed–accuracy atlas (``workflows/atlas.py``), with the noise amplitudes and Enskog's
error tabulated per e_n as well (``stat_A_e_n``, ``dsmc.enskog`` keyed by e_n), interpolated
linearly in e_n by :func:`_stat_a` and :func:`enskog_error`.

The model, per method (relative errors, "rate" = particle collisions; φ-dependent coefficients are
tabulated at the data's φ and interpolated linearly, held constant outside):

* **EDMD** (exact hard spheres): statistical error ``σ = A(φ)/√(N c)`` for a production of ``c``
  collisions per particle; ``A`` is the larger of the one from the block standard errors and the one
  from the observed errors against the reference (runs with N ≥ 500, reference error removed in
  quadrature), so long-time fluctuations that blocks miss are counted.  Finite-N bias
  ``b = c0 N^-p (1−e_n²)/0.19``, c0 and p fitted to the largest error over observables of the
  N = 108, 256, 500 runs at φ ≤ 0.3 (λ/L does not collapse φ = 0.05 and 0.1; the e_n factor,
  inelasticity driving the shear instability, rests on one cross-check point: φ = 0.05, e_n = 0.8,
  N = 500 is 1.7 % off N = 2048).  Cost ``κ(φ) N (c_eq + c)`` CPU s.  An atlas-fitted model
  (:mod:`hybridshear.planner.atlas_fit`) adds what block errors miss, ``σ = A/√(N c) ×
  √(1 + c_f(φ)/c)`` (:func:`edmd_sigma`, calibrated on repeated runs of one box), and an
  equilibration ``c_eq(φ)`` from the transient checks' verdicts (:func:`edmd_equilibrate`;
  otherwise 200).  N is the smallest FCC
  size 4k³ that stays disordered (Q6 < 0.1, Kumaran 2009 figs 3–4): N ≥ 500 at φ > 0.49, N ≥ 1372 at
  φ > 0.49 and e_n > 0.95.
* **DSMC** (Enskog, smooth spheres only): ``σ = A(φ)/√(N c)`` from its block errors, cost
  ``N (c_eq + c)(a + b/δt)``, δt = 0.1 mean free times (no δt bias resolved from 0.01 to 0.3);
  systematic = Enskog's (molecular-chaos) error against EDMD, a table in φ for e_n = 0.9 and 0.8
  (interpolated in e_n, held outside), the mean signed DSMC−EDMD difference of the data.
* **theory** (Enskog + Gaussian/Sonine closure, ``hybridshear theory usf``; smooth): no noise,
  ~0.01 CPU s, systematic = Enskog's error plus the closure gap against DSMC (measured for T and
  −P_xy; p takes T's gap, ν half of it since ν ∝ √T).  Not for D.
* **LAMMPS** (soft spheres): stiffness bias linear in the contact time, ``β(φ) t_c γ̇`` with
  ``t_c = π/√(2k)`` (the ladder's linear extrapolation), fitted per φ to the dt = t_c/50 rungs;
  noise ``σ = A(φ)/√cpu``; cost at the data's run length ``κ_L(φ) (N/500) √(k/10⁵)``.

An answer meets the tolerance when ``|systematic| + 2σ ≤ tolerance``.  ``eta`` is the shear
viscosity −P_xy/γ̇ of the steady shear flow (the DSMC driven problem / theory route at φ ≤ 0.3).
``D`` (the largest relative error of the diagonal of the diffusion tensor) is planned for EDMD only,
with ``A_D(φ)`` measured on the sheared runs of the dynamics set (``plan_diffusion.csv``, N = 256 and
500, φ = 0.40–0.58, 2×10⁴ collisions per particle of trajectory; held at the edges outside); a model
without these data refuses D.  The D runs are not corrected for finite N (no box-size series).

Rough spheres (e_t > −1) run only by EDMD and LAMMPS.  For EDMD the cost per collision and the
noise amplitudes ``A`` of T, p, −P_xy and ν are the smooth ones times rough/smooth ratios measured on
the disordered Table 2 runs (Kumaran 2009 protocol, N = 500, e_t = 1 against e_t = −1 at the same φ
and e_n; ``plan_rough.csv``, medians over the pairs).  The sheared elastic scenes with no steady
state (e_n = 1 with e_t = ±1) are refused.
"""
from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hybridshear.errors import InputError
from hybridshear.theory.contact import undamped_contact_time

SCHEMA = "hybridshear.plan/1"
MODEL_SCHEMA = "hybridshear.plan_model/1"
MODEL_PATH = Path(__file__).resolve().parent.parent / "data" / "plan_model.json"
OBSERVABLES = ("eta", "T", "p", "nu", "D")
#: the result document's name of each planned observable (the names the commands take; the short
#: keys p and eta are the model's own and stay accepted: eta = shear_stress/γ̇ is the shear
#: viscosity of the steady flow, not the reduced η* of ``hybridshear theory eta``)
DOCUMENT_NAME = {"T": "T", "p": "pressure", "eta": "shear_stress", "nu": "nu", "D": "D"}
OBSERVABLE_OF = {v: k for k, v in DOCUMENT_NAME.items()}


def observable_key(name: str) -> str:
    """The model's key of an observable given by its document name (``pressure``,
    ``shear_stress`` …) or its short key (``p``, ``eta``)."""
    key = OBSERVABLE_OF.get(name, name)
    if key not in OBSERVABLES:
        raise InputError(f"observable={name!r} is invalid: allowed "
                         f"{', '.join(DOCUMENT_NAME.values())} (or the short p, eta)")
    return key
#: observable → speed_accuracy column stem / crosscheck quantity
COLUMN = {"T": "T", "p": "pressure", "eta": "shear_stress", "nu": "nu"}
XC_QUANTITY = {"T": "T", "p": "p", "eta": "-P_xy", "nu": "nu"}
FCC_SIZES = tuple(4 * k ** 3 for k in range(3, 17))  # 108 … 16384
CONFIDENCE = 2.0  # meet: |systematic| + CONFIDENCE σ ≤ tolerance
EDMD_EQ, EDMD_CMIN = 200.0, 200.0
DSMC_EQ, DSMC_CMIN, DSMC_N, DSMC_DT = 50.0, 200.0, 2000, 0.1
LAMMPS_K = (1e4, 1e5, 1e6, 1e7)
E_N_DATA = 0.9
THEORY_CPU = 0.01
MAX_CPU = 1e6  # an option dearer than this (~12 CPU days) does not count as meeting


# ------------------------------------------------------------------------------ geometry --
#: the undamped Hooke contact time π/√(2k), the variable of the stiffness-bias model
contact_time = undamped_contact_time


# -------------------------------------------------------------------------------- fitting --
def _f(x: str) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _setting(text: str) -> dict[str, float]:
    out = {}
    for key, pat in (("N", r"N=(\d+)"), ("c", r"c=([\d.e+]+)"), ("dt", r"δt=([\d.e+-]+)"),
                     ("k", r"k=([\d.e+]+)"), ("dtf", r"t_c/([\d.]+)")):
        m = re.search(pat, text)
        if m:
            out[key] = float(m.group(1))
    return out


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """The speed–accuracy CSV rows with parsed settings and signed relative errors."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            r = dict(r)
            r["phi"] = float(r["phi"])
            r["cpu_s"] = _f(r["cpu_s"])
            r.update(_setting(r["setting"]))
            r["reference"] = r["setting"].startswith("reference")
            for ob, col in COLUMN.items():
                v, e, ref, eref = (_f(r[col]), _f(r[col + "_err"]), _f(r[col + "_ref"]),
                                   _f(r[col + "_ref_err"]))
                r["rel_" + ob] = v / ref - 1.0 if ref else math.nan
                r["se_" + ob] = abs(e / ref) if ref else math.nan
                r["seref_" + ob] = abs(eref / ref) if ref else math.nan
            rows.append(r)
    return rows


def _interp(table: dict[str, Any], phi: float) -> float:
    xs, ys = table["phi"], table["value"]
    return float(np.interp(phi, xs, ys))


def _table(pairs: dict[float, list[float]]) -> dict[str, list[float]]:
    xs = sorted(pairs)
    return {"phi": xs, "value": [float(np.mean(pairs[x])) for x in xs]}


def _read_crosscheck(path: str | Path) -> list[dict[str, Any]]:
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            m = re.search(r"phi=([\d.]+) e_n=([\d.]+)", r["scene"])
            if not m:
                continue
            out.append(dict(check=r["check"], phi=float(m.group(1)), e_n=float(m.group(2)),
                            q=r["quantity"], rel=_f(r["rel_diff"])))
    return out


def _read_csv(path: str | Path) -> list[dict[str, float]]:
    with open(path, newline="") as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def fit_rough(rough_csv: str | Path) -> dict[str, Any]:
    """Rough/smooth ratios (medians over the (φ, e_n) pairs) of the EDMD cost per collision and of
    the noise amplitudes of T, p, −P_xy and ν, from ``tools/plan_data.py``'s ``plan_rough.csv``."""
    rows = _read_csv(rough_csv)
    if not rows:
        raise ValueError(f"{rough_csv}: no rough/smooth pairs")
    return {"cost_factor": float(np.median([r["cost_ratio"] for r in rows])),
            "stat_factor": {o: float(np.median([r[f"{o}_ratio"] for r in rows])) for o in COLUMN},
            "n_pairs": len(rows), "e_t": 1.0}


def fit_diffusion(diffusion_csv: str | Path) -> dict[str, list[float]]:
    """EDMD noise amplitude ``A_D(φ)`` (rms over the runs at each φ of σ_rel √(N c)) from
    ``plan_diffusion.csv``."""
    pairs: dict[float, list[float]] = {}
    for r in _read_csv(diffusion_csv):
        pairs.setdefault(round(r["phi"], 4), []).append((r["rel_D"] * math.sqrt(r["N"] * r["c"]))
                                                        ** 2)
    if not pairs:
        raise ValueError(f"{diffusion_csv}: no sheared diffusion runs")
    return _table({p: [math.sqrt(float(np.mean(v)))] for p, v in pairs.items()})


def fit_model(sa_csv: str | Path, crosscheck_csv: str | Path | None = None,
              rough_csv: str | Path | None = None,
              diffusion_csv: str | Path | None = None) -> dict[str, Any]:
    """Fit the planner's cost and error model (see the module docstring) from the data files.

    Parameters
    ----------
    sa_csv
        ``speed_accuracy.csv`` of ``workflows/speed_accuracy.py`` (scenes at e_n = 0.9).
    crosscheck_csv
        Optional ``crosscheck.csv`` of ``workflows/crosscheck.py``: adds Enskog's error at more φ
        and at e_n = 0.8, and the closure gap of the theory.
    rough_csv, diffusion_csv
        Optional ``plan_rough.csv`` and ``plan_diffusion.csv`` of ``tools/plan_data.py``: the
        rough-sphere cost and noise factors, and the EDMD noise of D.  Without them the model
        plans no rough-sphere correction (and says so) and refuses D.

    Returns
    -------
    dict
        The model document (schema ``hybridshear.plan_model/1``), as written to
        ``hybridshear/data/plan_model.json``.
    """
    rows = [r for r in read_rows(sa_csv) if r["status"] == "ok" and r["cpu_s"] > 0]
    phis = sorted({r["phi"] for r in rows})
    obs4 = tuple(COLUMN)

    # ---- EDMD
    ed = [r for r in _rows_of(rows, "edmd") if not r["reference"]]
    kappa = {p: [r["cpu_s"] / (r["N"] * (EDMD_EQ + r["c"])) for r in ed if r["phi"] == p]
             for p in phis}
    # finite-N bias c0 N^-p: per (φ ≤ 0.3, N < 1000) the mean over run lengths of the largest
    # |relative error| over observables (N = 500 values are noise-dominated upper bounds)
    groups: dict[tuple[float, float], list[float]] = {}
    for r in ed:
        if r["phi"] <= 0.3 and r["N"] < 1000:
            groups.setdefault((r["phi"], r["N"]), []).append(
                max(abs(r["rel_" + o]) for o in obs4))
    xs = [math.log(n) for (_, n) in groups]
    ys = [math.log(max(np.mean(v), 1e-4)) for v in groups.values()]
    if len(set(xs)) >= 2:
        slope, logc0 = np.polyfit(xs, ys, 1)
        p_fn = -float(slope)
    else:  # no resolved finite-N bias: a negligible one
        p_fn, logc0 = 2.0, math.log(1e-3 * 500.0 ** 2)
    stat_a = {}
    for o in obs4:
        pairs = {}
        for p in phis:
            big = [r for r in ed if r["phi"] == p and r["N"] >= 500]
            a_se = [r["se_" + o] * math.sqrt(r["N"] * r["c"]) for r in ed if r["phi"] == p]
            a_obs = [math.sqrt(max(r["rel_" + o] ** 2 - r["seref_" + o] ** 2, 0.0))
                     * math.sqrt(r["N"] * r["c"]) for r in big]
            a1 = float(np.sqrt(np.mean(np.square(a_se)))) if a_se else math.nan
            a2 = float(np.sqrt(np.mean(np.square(a_obs)))) if a_obs else 0.0
            pairs[p] = [max(a1, a2)]
        stat_a[o] = _table(pairs)
    edmd = {"kappa_cpu_per_particle_collision": _table(kappa), "stat_A": stat_a,
            "finite_n": {"c0": float(math.exp(logc0)), "p": float(p_fn),
                         "n_points": len(xs)},
            "equilibrate": EDMD_EQ, "produce_min": EDMD_CMIN}
    if diffusion_csv:
        edmd["stat_A"]["D"] = fit_diffusion(diffusion_csv)
    if rough_csv:
        edmd["rough"] = fit_rough(rough_csv)

    # ---- DSMC
    ds = _rows_of(rows, "dsmc")
    lhs = np.array([r["cpu_s"] / (r["N"] * (DSMC_EQ + DSMC_CMIN)) for r in ds])
    mat = np.array([[1.0, 1.0 / r["dt"]] for r in ds])
    (ca, cb), *_ = np.linalg.lstsq(mat, lhs, rcond=None)
    ds_a = {o: _table({p: [math.sqrt(np.mean([(r["se_" + o] * math.sqrt(r["N"] * DSMC_CMIN)) ** 2
                                              for r in ds if r["phi"] == p]))]
                       for p in phis}) for o in obs4}
    enskog = {"0.9": {o: {p: [abs(np.mean([r["rel_" + o] for r in ds if r["phi"] == p]))]
                          for p in phis} for o in obs4}, "0.8": {o: {} for o in obs4}}
    gap: dict[str, dict[float, list[float]]] = {"T": {}, "eta": {}}
    if crosscheck_csv:
        for r in _read_crosscheck(crosscheck_csv):
            key = f"{r['e_n']:g}"
            o = next((k for k, v in XC_QUANTITY.items() if v == r["q"]), None)
            if o is None or not math.isfinite(r["rel"]):
                continue
            if r["check"].startswith("EDMD vs Enskog DSMC") and key in enskog:
                enskog[key][o].setdefault(r["phi"], []).append(abs(r["rel"]))
            elif r["check"].startswith("Enskog theory") and o in gap:
                gap[o].setdefault(r["phi"], []).append(abs(r["rel"]))
    for o in obs4:  # e_n = 0.8 beyond its measured φ: the e_n = 0.9 value
        t8, t9 = enskog["0.8"][o], enskog["0.9"][o]
        top = max(t8) if t8 else -1.0
        for p, v in t9.items():
            if p > top:
                t8[p] = v
    enskog_t = {key: {o: _table(t) for o, t in d.items()} for key, d in enskog.items()}
    gap_t = {}
    for o in gap:  # largest gap over e_n at each φ
        gap_t[o] = (_table({p: [max(v)] for p, v in gap[o].items()}) if gap[o]
                    else {"phi": [0.0], "value": [0.02]})
    dsmc = {"cpu_a": float(ca), "cpu_b": float(cb), "stat_A": ds_a, "enskog": enskog_t,
            "equilibrate": DSMC_EQ, "produce_min": DSMC_CMIN, "n": DSMC_N, "dt": DSMC_DT}

    # ---- LAMMPS
    lm = _rows_of(rows, "lammps")
    beta, l_a, l_k = {o: {} for o in obs4}, {o: {} for o in obs4}, {}
    for p in phis:
        rung = [r for r in lm if r["phi"] == p and r.get("dtf") == 50.0]
        x = np.array([contact_time(r["k"]) for r in rung])
        for o in obs4:
            y = np.array([r["rel_" + o] for r in rung])
            if len(x):
                beta[o][p] = [float(np.dot(x, y) / np.dot(x, x))]
                l_a[o][p] = [float(np.sqrt(np.mean([(r["se_" + o] * math.sqrt(r["cpu_s"])) ** 2
                                                    for r in rung])))]
        sel = [r for r in lm if r["phi"] == p]
        if sel:
            l_k[p] = [float(np.median([r["cpu_s"] / (math.sqrt(r["k"] / 1e5) * r["dtf"] / 50.0)
                                       for r in sel]))]
    lammps = {"bias_per_tc": {o: _table(beta[o]) for o in obs4 if beta[o]},
              "stat_A_cpu": {o: _table(l_a[o]) for o in obs4 if l_a[o]},
              "kappa_cpu_N500_k1e5": _table(l_k), "dt_fraction": 50.0}

    return {"schema": MODEL_SCHEMA, "source": {"speed_accuracy": str(sa_csv),
                                               "crosscheck": str(crosscheck_csv or ""),
                                               "rough": str(rough_csv or ""),
                                               "diffusion": str(diffusion_csv or "")},
            "e_n_data": 0.9, "phi_data": phis, "confidence": CONFIDENCE,
            "edmd": edmd, "dsmc": dsmc, "theory": {"closure_gap": gap_t, "cpu_s": THEORY_CPU},
            "lammps": lammps}


def load_model(path: str | Path | None = None) -> dict[str, Any]:
    """The shipped model (or the one at ``path``)."""
    doc = json.loads(Path(path or MODEL_PATH).read_text())
    if not isinstance(doc, dict) or doc.get("schema") != MODEL_SCHEMA:
        raise InputError(f"model={path!s} is invalid: allowed a {MODEL_SCHEMA} document")
    return doc


# ----------------------------------------------------------------------------- the model --
@dataclass
class Option:
    """One method at its cheapest settings for the requested error, with its estimates."""

    method: str
    settings: dict[str, Any]
    cpu_s: float
    stat: float
    sys: float
    why: str
    notes: list[str] = field(default_factory=list)

    @property
    def error(self) -> float:
        """The error bound compared to the tolerance, |sys| + CONFIDENCE σ."""
        return abs(self.sys) + CONFIDENCE * self.stat


def _stat_a(model: dict, method: str, obs: str, phi: float, e_n: float | None = None) -> float:
    """Noise amplitude A of ``obs`` at φ; with per-e_n tables (``stat_A_e_n``, the atlas fit)
    interpolated linearly in e_n between the tabulated values (held outside)."""
    by_en = model[method].get("stat_A_e_n") or {}
    if e_n is not None and by_en:
        keys = sorted((float(k), k) for k, t in by_en.items() if obs in t)
        if keys:
            vals = [_interp(by_en[k][obs], phi) for _, k in keys]
            return float(np.interp(e_n, [x for x, _ in keys], vals))
    table = model[method]["stat_A"].get(obs)
    if table is None:
        raise InputError(f"observable={obs!r} is invalid with this planner model: it holds no "
                         f"{method} noise data for {obs} (refit with --diffusion CSV)")
    return _interp(table, phi)


def rough_factors(model: dict, obs: str) -> tuple[float, float] | None:
    """(cost, noise) factors of rough over smooth EDMD for ``obs``, or None without rough data.
    D's amplitude was measured on smooth and rough runs together: its noise factor is 1."""
    r = model["edmd"].get("rough")
    if r is None:
        return None
    return r["cost_factor"], (1.0 if obs == "D" else r["stat_factor"][obs])


def enskog_error(model: dict, obs: str, phi: float, e_n: float) -> float:
    """Enskog's (DSMC's) relative error against EDMD, interpolated in φ and linearly in e_n
    between the tabulated e_n (held outside)."""
    t = model["dsmc"]["enskog"]
    keys = sorted((float(k), k) for k, d in t.items() if obs in d and d[obs]["phi"])
    if not keys:
        return 0.0
    vals = [_interp(t[k][obs], phi) for _, k in keys]
    return float(np.interp(e_n, [x for x, _ in keys], vals))


def finite_n_bias(model: dict, phi: float, e_n: float, n: int) -> float:
    """EDMD's finite-N relative bias c0 N^-p (1 − e_n²)/0.19 (module docstring)."""
    fn = model["edmd"]["finite_n"]
    scale = (1.0 - e_n ** 2) / 0.19
    return fn["c0"] * n ** (-fn["p"]) * scale


def smallest_disordered_n(phi: float, e_n: float) -> int:
    """Smallest FCC N that stays disordered (Q6 < 0.1; Kumaran 2009 figs 3–4, our runs)."""
    if phi > 0.49:
        return 1372 if e_n > 0.95 else 500
    return 108


def _budget(tol: float, sys: float) -> float:
    return (tol - abs(sys)) / CONFIDENCE


def noise_cf(model: dict, phi: float) -> float:
    """c_f at φ of the EDMD noise correction σ = σ_block √(1 + c_f/c) (an atlas-fitted model's
    ``edmd.noise_correction``, :func:`hybridshear.planner.atlas_fit.fit_noise_correction`);
    0 without one (the block errors as they are)."""
    t = model["edmd"].get("noise_correction")
    return float(np.interp(phi, t["phi"], t["c_f"])) if t else 0.0


def edmd_equilibrate(model: dict, phi: float) -> float:
    """EDMD equilibration (collisions per particle) at φ: the atlas-fitted table
    ``edmd.equilibrate_phi`` (:func:`hybridshear.planner.atlas_fit.fit_equilibration`),
    interpolated, rounded up to 100; EDMD_EQ without one."""
    t = model["edmd"].get("equilibrate_phi")
    if not t:
        return EDMD_EQ
    return float(math.ceil(_interp(t, phi) / 100.0 - 1e-9) * 100.0)


def edmd_sigma(a: float, n: int, c: float, c_f: float = 0.0) -> float:
    """Relative error of an EDMD run of N particles and c collisions per particle:
    A/√(N c) × √(1 + c_f/c)."""
    return a / math.sqrt(n * c) * math.sqrt(1.0 + c_f / c)


def edmd_length(a: float, b: float, n: int, c_f: float = 0.0) -> float:
    """The run length c with :func:`edmd_sigma` = b: the positive root of
    N b² c² − A² c − A² c_f = 0 (c = A²/(N b²) without the correction)."""
    q = a * a / (n * b * b)
    return 0.5 * (q + math.sqrt(q * q + 4.0 * q * c_f))


def plan_edmd(model, phi, e_n, obs, tol, rough: bool = False, n_max: int | None = None
              ) -> Option:
    """EDMD: over N from the smallest disordered one to the largest the model's finite-N law was
    measured at (``edmd.n_max`` of an atlas-fitted model) and ``n_max``, the cheapest (N, c)
    meeting ``tol``; rough spheres with the measured rough/smooth cost and noise factors
    (:func:`rough_factors`).  A box beyond the measured sizes is an extrapolation of the
    finite-N law, and a large box may leave uniform shear (φ = 0.2: N = 5324 and 8788 missed
    their 1 % by 2–3 % in the atlas's held-out check)."""
    a = _stat_a(model, "edmd", obs, phi, e_n)
    kap = _interp(model["edmd"]["kappa_cpu_per_particle_collision"], phi)
    factors = rough_factors(model, obs) if rough else None
    if factors is not None:
        kap, a = kap * factors[0], a * factors[1]
    nmin = smallest_disordered_n(phi, e_n)
    caps = [int(c) for c in (model["edmd"].get("n_max"), n_max) if c]
    top = max(min(caps), nmin) if caps else FCC_SIZES[-1]
    eq = edmd_equilibrate(model, phi)
    c_f = noise_cf(model, phi)
    best, meeting = None, []
    for n in (s for s in FCC_SIZES if nmin <= s <= top):
        bias = finite_n_bias(model, phi, e_n, n)
        b = _budget(tol, bias)
        c = max(EDMD_CMIN, edmd_length(a, b, n, c_f)) if b > 0 else EDMD_CMIN * 100
        c = float(math.ceil(c / 100.0) * 100.0)
        opt = Option("edmd", {"n_particles": n, "equilibrate": eq, "produce": c},
                     kap * n * (eq + c), edmd_sigma(a, n, c, c_f), bias, "")
        if opt.error <= tol:
            meeting.append(opt)
        if best is None or (opt.error <= tol) > (best.error <= tol) or (
                (opt.error <= tol) == (best.error <= tol)
                and (opt.cpu_s < best.cpu_s if opt.error <= tol else opt.error < best.error)):
            best = opt
    if meeting:  # cost ∝ N c: prefer the smallest N within 10 % of the cheapest
        best = next(o for o in meeting if o.cpu_s <= 1.1 * min(m.cpu_s for m in meeting))
    best.why = (f"EDMD (exact hard spheres): finite-N bias {abs(best.sys):.2%} at N="
                f"{best.settings['n_particles']} (smallest disordered N {nmin})")
    return best


def plan_dsmc(model, phi, e_n, obs, tol) -> Option:
    """Enskog DSMC: N = 2000, δt = 0.1, the run length that meets the noise budget."""
    a = _stat_a(model, "dsmc", obs, phi, e_n)
    sys = enskog_error(model, obs, phi, e_n)
    b = _budget(tol, sys)
    n = DSMC_N
    c = max(DSMC_CMIN, (a / b) ** 2 / n) if b > 0 else DSMC_CMIN
    c = float(math.ceil(c / 50.0) * 50.0)
    per = model["dsmc"]["cpu_a"] + model["dsmc"]["cpu_b"] / DSMC_DT
    opt = Option("dsmc", {"n_particles": n, "dt": DSMC_DT, "equilibrate": DSMC_EQ, "produce": c},
                 per * n * (DSMC_EQ + c), a / math.sqrt(n * c), sys,
                 f"DSMC (Enskog): Enskog error at φ={phi:g} ≈ {sys:.1%}")
    if obs == "eta" and phi <= 0.3:
        opt.notes.append("η also from the driven DSMC problem (hybridshear dsmc --drive) "
                         "or hybridshear theory eta")
    return opt


def plan_theory(model, phi, e_n, obs, tol) -> Option:
    """Enskog theory with the Gaussian/Sonine closure: noiseless, nearly free."""
    gaps = model["theory"]["closure_gap"]
    g = {"T": _interp(gaps["T"], phi), "eta": _interp(gaps["eta"], phi)}
    g["p"], g["nu"] = g["T"], 0.5 * g["T"]
    ens = enskog_error(model, obs, phi, e_n)
    sys = ens + g[obs]
    opt = Option("theory", {"closure": "gaussian"}, model["theory"]["cpu_s"], 0.0,
                 sys, f"theory: Enskog error ≈ {ens:.1%} + closure gap ≈ {g[obs]:.1%} at φ={phi:g}")
    if obs == "eta" and phi <= 0.3:
        opt.notes.append("the Navier–Stokes η* of the driven problem: hybridshear theory eta")
    return opt


def plan_lammps(model, phi, e_n, obs, tol) -> Option:
    """LAMMPS soft spheres: the cheapest stiffness whose bias leaves room for the noise."""
    lm = model["lammps"]
    key = "T" if obs == "D" else obs
    beta = _interp(lm["bias_per_tc"][key], phi)
    a = _interp(lm["stat_A_cpu"][key], phi)
    kap = _interp(lm["kappa_cpu_N500_k1e5"], phi)
    best = None
    for k in LAMMPS_K:
        bias = beta * contact_time(k)
        base = kap * math.sqrt(k / 1e5)
        b = _budget(tol, bias)
        cpu = max(base, (a / b) ** 2) if b > 0 else base
        opt = Option("lammps", {"stiffness": k, "dt_fraction": lm["dt_fraction"],
                                "n_particles": 500, "run_length_x": round(cpu / base, 2)},
                     cpu, a / math.sqrt(cpu), bias,
                     f"LAMMPS: stiffness bias {abs(bias):.2%} at k={k:.0e}")
        if best is None or (opt.error <= tol) > (best.error <= tol) or (
                (opt.error <= tol) == (best.error <= tol)
                and (opt.cpu_s < best.cpu_s if opt.error <= tol else opt.error < best.error)):
            best = opt
    return best


def _edmd_scene_cpu(model: dict, sc: dict) -> float:
    kap = _interp(model["edmd"]["kappa_cpu_per_particle_collision"], sc["phi"])
    rough = model["edmd"].get("rough")
    if sc.get("e_t", -1.0) != -1.0 and rough is not None:
        kap *= rough["cost_factor"]
    return kap * sc["n_particles"] * (sc["equilibrate"] + sc["produce"])


def _dsmc_scene_cpu(model: dict, sc: dict) -> float | None:
    if sc.get("drive", "none") != "none":  # transient driven runs stop on the λ/l0 window
        return None
    per = model["dsmc"]["cpu_a"] + model["dsmc"]["cpu_b"] / sc["dt"]
    return per * sc["n_particles"] * (sc["equilibrate"] + sc["produce"]) * sc.get("n_replicas", 1)


#: CPU seconds of one scene (its ``to_dict()``) by each method's cost law (module docstring);
#: None where the model has no law for it (LAMMPS at other run lengths, driven DSMC)
_SCENE_CPU = {
    "edmd": _edmd_scene_cpu,
    "dsmc": _dsmc_scene_cpu,
    "theory": lambda model, sc: model["theory"]["cpu_s"],
    "lammps": lambda model, sc: None,
}


def scene_cpu_estimate(scene: dict[str, Any], model: dict | None = None) -> float | None:
    """Estimated CPU seconds of a run of ``scene`` (a scene's ``to_dict()``, with ``method``),
    from the planner's cost model; None when the model cannot tell."""
    law = _SCENE_CPU.get(scene.get("method", ""))
    try:
        return None if law is None else law(model or load_model(), scene)
    except (KeyError, TypeError, ZeroDivisionError):
        return None


def command_line(o: Option, phi: float, e_n: float, e_t: float) -> str:
    """The ``hybridshear`` command that runs the chosen option (LAMMPS: run length as in the data)."""
    st, base = o.settings, f"--phi {phi:g} --e-n {e_n:g}"
    rough = f" --e-t {e_t:g}" if e_t != -1.0 else ""
    return _COMMANDS[o.method](st, base, rough)


#: the command line of each method's option (the planner's own per-method table)
_COMMANDS = {
    "edmd": lambda st, base, rough: (
        f"hybridshear edmd {base}{rough} --n-particles {st['n_particles']} "
        f"--equilibrate {st['equilibrate']:g} --produce {st['produce']:g}"),
    "dsmc": lambda st, base, rough: (
        f"hybridshear dsmc {base} --drive none --n-particles {st['n_particles']} "
        f"--dt {st['dt']:g} --equilibrate {st['equilibrate']:g} --produce {st['produce']:g}"),
    "theory": lambda st, base, rough: f"hybridshear theory usf {base}",
    "lammps": lambda st, base, rough: (
        f"hybridshear lammps {base}{rough} --n-particles {st['n_particles']} "
        f"--stiffness {st['stiffness']:g} --dt-fraction {st['dt_fraction']:g}"),
}
#: the note when an option's settings lie beyond the measured data
_EXTRAPOLATED = {
    "edmd": lambda st: ("EDMD settings beyond the measured ones (N ≤ 2048, ≤ 4000 collisions per "
                        "particle): cost and noise extrapolated"
                        if st["n_particles"] > 2048 or st["produce"] > 4000 else None),
    "lammps": lambda st: ("LAMMPS k > 1e6: stiffness bias and cost extrapolated from k ≤ 1e6"
                          if st["stiffness"] > 1e6 else None),
}


def _rows_of(rows: list[dict[str, Any]], method: str) -> list[dict[str, Any]]:
    """The speed–accuracy rows of one method."""
    return [r for r in rows if r["method"] == method]


def plan(phi: float, e_n: float, observable: str, tolerance: float, e_t: float = -1.0,
         model: dict | None = None, n_max: int | None = None) -> dict[str, Any]:
    """The planner's answer as a ``hybridshear.plan/1`` document.

    Parameters
    ----------
    phi, e_n, e_t
        The scene (validated as :class:`hybridshear.scene.Scene` fields; e_t = −1 is smooth).
    observable
        One of ``eta``, ``T``, ``p``, ``nu``, ``D``.
    tolerance
        Relative error wanted, 0 < tolerance < 1.
    model
        A model document (default: the shipped one).
    n_max
        Largest EDMD box (particles) to recommend, besides the model's own ``edmd.n_max``
        (None: no further cap).

    Returns
    -------
    dict
        ``schema``, ``scene``, ``observable``, ``tolerance``, ``met``, ``choice`` (method,
        settings, cpu_s, error_stat, error_sys, error_bound, reason), ``alternatives`` and
        ``notes``.
    """
    import dataclasses

    from hybridshear.scene import PHI_MIN_EDMD, Scene, SceneError, coerce
    fields = {f.name: f for f in dataclasses.fields(Scene)}
    for name, value in (("phi", phi), ("e_n", e_n), ("e_t", e_t)):
        coerce(fields[name], value)  # range checks (SceneError)
    observable = observable_key(observable)
    if not (isinstance(tolerance, (int, float)) and 0.0 < tolerance < 1.0):
        raise InputError(f"tolerance={tolerance!r} is invalid: allowed 0 < tolerance < 1")
    if e_n == 1.0 and e_t in (-1.0, 1.0):
        raise SceneError(f"e_n={e_n!r} is invalid with e_t={e_t!r} for a sheared steady state: "
                         "elastic collisions under shear have no steady state (the shear work "
                         "heats the system without bound); allowed e_n < 1 or a rough -1 < e_t < 1")
    model = model or load_model()
    smooth = e_t == -1.0
    if phi < PHI_MIN_EDMD and observable == "D":
        raise SceneError(f"phi={phi!r} is invalid: allowed {PHI_MIN_EDMD} <= phi < 0.64 for "
                         "observable D (EDMD only)")
    opts = ([plan_edmd(model, phi, e_n, observable, tolerance, rough=not smooth, n_max=n_max)]
            if phi >= PHI_MIN_EDMD else [])
    if observable != "D":
        opts.append(plan_lammps(model, phi, e_n, observable, tolerance))
        if smooth:
            opts += [plan_dsmc(model, phi, e_n, observable, tolerance),
                     plan_theory(model, phi, e_n, observable, tolerance)]
    ok = [o for o in opts if o.error <= tolerance and o.cpu_s <= MAX_CPU]
    met = bool(ok)
    choice = min(ok, key=lambda o: o.cpu_s) if ok else min(opts, key=lambda o: o.error)
    notes = []
    lo, hi = min(model["phi_data"]), max(model["phi_data"])
    if not lo <= phi <= hi:
        notes.append(f"φ={phi:g} outside the data ({lo:g}–{hi:g}): coefficients held at the edge")
    if phi < PHI_MIN_EDMD:
        notes.append(f"φ={phi:g} < {PHI_MIN_EDMD:g}: no EDMD (cost per collision ∝ φ^(-2/3))")
    if abs(e_n - model["e_n_data"]) > 0.1:
        notes.append(f"e_n={e_n:g}: noise and cost were measured at e_n={model['e_n_data']:g}")
    if smooth:
        notes.append("smooth spheres (e_t = -1)")
    else:
        notes.append(f"rough spheres (e_t={e_t:g}): DSMC and the theory are for smooth spheres")
        factors = rough_factors(model, observable)
        if factors is None:
            notes.append("this model has no rough-sphere data: EDMD cost and noise are the smooth "
                         "ones (an underestimate)")
        else:
            r = model["edmd"]["rough"]
            notes.append(f"EDMD rough: cost per collision x{factors[0]:.2f}, noise x"
                         f"{factors[1]:.2f}, measured at e_t={r['e_t']:g} ({r['n_pairs']} "
                         "rough/smooth pairs of the N = 500 Table 2 runs)")
    if observable == "D":
        notes.append("D: EDMD noise from the sheared dynamics runs (phi 0.40-0.58, N 256 and 500); "
                     "no finite-N correction; measured from a trajectory (--h5md, then analyze)")
    notes += choice.notes
    if not met and choice.error <= tolerance:  # met only beyond MAX_CPU
        reason = (choice.why + f"; no method meets tolerance {tolerance:g} within {MAX_CPU:g} "
                  f"CPU s: this one would need {choice.cpu_s:.3g} s")
    else:
        reason = choice.why + (f"; {choice.error:.1%} ≤ tolerance {tolerance:g}" if met else
                               f"; no method meets tolerance {tolerance:g}: best achievable "
                               f"{100 * choice.error:.2g}% (EDMD at most N = {FCC_SIZES[-1]}, "
                               f"{100 * EDMD_CMIN:g} collisions per particle)")
    if met:
        cheaper_failed = [o for o in opts if o.cpu_s < choice.cpu_s and o.error > tolerance]
        for o in cheaper_failed:
            reason += f"; {o.method} is cheaper but off by {o.error:.1%}"

    extra = _EXTRAPOLATED.get(choice.method, lambda st: None)(choice.settings)
    if extra:
        notes.append(extra)

    def doc(o: Option) -> dict[str, Any]:
        return {"method": o.method, "settings": o.settings, "cpu_s": o.cpu_s,
                "command": command_line(o, phi, e_n, e_t),
                "error_stat": o.stat, "error_sys": abs(o.sys), "error_bound": o.error,
                "meets": o.error <= tolerance, "reason": o.why}

    return {"schema": SCHEMA, "scene": {"phi": phi, "e_n": e_n, "e_t": e_t},
            "observable": observable, "tolerance": tolerance, "met": met,
            "choice": doc(choice) | {"reason": reason},
            "alternatives": [doc(o) for o in opts if o is not choice], "notes": notes,
            "model": {"source": model.get("source"), "confidence": CONFIDENCE}}


def format_answer(res: dict[str, Any]) -> str:
    """The human answer: method, settings, CPU s, errors and why."""
    c = res["choice"]
    s = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                  for k, v in c["settings"].items())
    head = "PLAN" if res["met"] else "NOT MET (best achievable)"
    lines = [f"{head}: {c['method']} ({s})",
             f"  run: {c['command']}",
             f"  estimated CPU: {c['cpu_s']:.3g} s",
             f"  estimated error of {DOCUMENT_NAME[res['observable']]}: {c['error_bound']:.2%} "
             f"(statistical {c['error_stat']:.2%} x{CONFIDENCE:g} + systematic "
             f"{c['error_sys']:.2%})",
             f"  why: {c['reason']}"]
    for a in res["alternatives"]:
        lines.append(f"  alt {a['method']}: {a['cpu_s']:.3g} s, error {a['error_bound']:.2%}"
                     f"{'' if a['meets'] else ' (misses)'}")
    lines += [f"  note: {n}" for n in res["notes"]]
    return "\n".join(lines)


def plan_with_model(model_path: str | Path | None, model: dict[str, Any], *args: Any,
                    **kwargs: Any) -> dict[str, Any]:
    """:func:`plan` with ``model`` read from the user's ``model_path``: a model that lacks an
    entry the planner reads (or holds the wrong kind of value there) is refused in one line
    naming the file, not a traceback.  With the shipped model (``model_path`` None) it is
    :func:`plan` itself."""
    if model_path is None:
        return plan(*args, model=model, **kwargs)
    try:
        return plan(*args, model=model, **kwargs)
    except InputError:
        raise
    except (KeyError, TypeError, IndexError, AttributeError) as exc:
        what = f"entry {exc!s} missing" if isinstance(exc, KeyError) else \
            f"an entry is malformed ({type(exc).__name__}: {exc})"
        raise InputError(f"model={model_path!s} is invalid: {what}; allowed a {MODEL_SCHEMA} "
                         "document as hybridshear plan --refit … --write-model writes it") from None
