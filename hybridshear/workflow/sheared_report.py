"""The report of seed 001's steady sheared states: cost, Tables 1 and 2 beside the paper, a few
state points in numbers.

:func:`cost` sums what the store's documents cost; :func:`report` writes the Markdown from the
judged families (:mod:`hybridshear.workflow.sheared_tables`).
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow.sheared_figures import FIGURES
from hybridshear.workflow.sheared_paper import FAMILIES, PAPER_T1, PAPER_T2
from hybridshear.workflow.sheared_states import chapman_enskog
from hybridshear.workflow.sheared_states import value as _get
from hybridshear.workflow.sheared_table1 import PHI_T1_STEP, PHI_T1_TOP

Family = tuple[float, float]
#: the families and φ of the "selected points" table
SELECTED_FAMILIES = ((0.9, -1.0), (0.9, 1.0), (0.7, -1.0))
SELECTED_PHI = (0.4, 0.5, 0.55, 0.57)


def fmt(v: Any, spec: str = "{:.3f}") -> str:
    """``spec.format(v)``, or ``—`` for None and non-finite floats."""
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else spec.format(v)


def cost(store: Store, scenes: Sequence[Scene]) -> dict[str, float]:
    """What the stored points of ``scenes`` cost.

    The machine is shared, so the wall time per point overstates the cost; the rate is measured
    in collisions per CPU second.

    Returns
    -------
    dict
        ``rate`` (median collisions per CPU second at N = 500, NaN without such a point),
        ``wall_s`` and ``cpu_s`` (summed over the stored points with a CPU time).
    """
    rates, wall_sum, cpu = [], 0.0, 0.0
    for sc in scenes:
        d = store.read(scene_hash(sc.to_dict()))
        if d is None or not d["cost"].get("cpu_s"):
            continue
        if sc.n_particles == 500:
            rates.append(d["cost"]["collisions"] / d["cost"]["cpu_s"])
        cpu += d["cost"]["cpu_s"]
        wall_sum += d["cost"].get("wall_s", 0.0)
    return {"rate": float(np.median(rates)) if rates else math.nan, "wall_s": wall_sum,
            "cpu_s": cpu}


def _table1(stab: Mapping[Family, Mapping[str, Any]]) -> list[str]:
    lines = ["## Table 1: largest φ before the lowest point the checks reject", "",
             f"Grid: steps of 0.01 up to the paper's φ_max, refined to {PHI_T1_STEP:g} from "
             f"0.52 and continued in those steps up to {PHI_T1_TOP:g}.  The walk of a family "
             "starts at the paper's φ_max, goes up one step at a time while the points pass and "
             "ends with the grid point just below its lowest failure (run if the failure lies at "
             "or below the paper's φ_max); φ_max is that point.  Below the start the points are "
             "the Table 2 sweep's 0.01 grid (smooth, e_t = 1) or the fit range 0.52 … 0.57 "
             "(e_t = e_n); the 0.005 points between them are not run "
             "(`python workflows/kumaran2009.py OUT --table1`, resumable).  An incomplete family "
             "(walk unfinished) has φ_max only as a lower bound.", "",
             "| e_n | e_t | paper φ_max | ours φ_max | first failure | at φ | failing checks | "
             "complete |", "|---|---|---|---|---|---|---|---|"]
    for k in FAMILIES:
        s = stab[k]
        at = s["phi_first_failure"]
        lines.append(f"| {k[0]:g} | {k[1]:g} | {PAPER_T1[k]:g} | {fmt(s['phi_max'], '{:g}')} | "
                     f"{s['first_failure']} | {'' if at is None else f'{at:g}'} | "
                     f"{s['failed_checks']} | {'yes' if s['complete'] else 'no'} |")
    return lines


def _table2(stab: Mapping[Family, Mapping[str, Any]], fits: Mapping[Family, dict | None],
            before: Mapping[Family, Mapping[str, Any]]) -> list[str]:
    lines = ["## Table 2: eq. 3.25 fit of ν*(φ) over the points the checks pass, "
             "0.52 ≤ φ ≤ our φ_max", "",
             "before: the fit of the committed table2.csv (stored status, φ ≤ φ_max,rand of "
             "Q6 < 0.1).", "",
             "| e_n | e_t | paper φ_ad | before φ_ad | ours φ_ad | paper a | before a | ours a | "
             "paper ν0* | before ν0* | ours ν0* | ours avg. error | points | excluded (φ:checks) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for k in FAMILIES:
        p = PAPER_T2[k]
        f = fits[k] or {}
        b = before.get(k, {})
        lines.append(f"| {k[0]:g} | {k[1]:g} | {p[0]:.3f} | {fmt(b.get('phi_ad'))} | "
                     f"{fmt(f.get('phi_ad'))} | {p[1]:.2f} | {fmt(b.get('a'), '{:.2f}')} | "
                     f"{fmt(f.get('a'), '{:.2f}')} | {p[2]:.3g} | {fmt(b.get('nu0'), '{:.3g}')} | "
                     f"{fmt(f.get('nu0'), '{:.3g}')} | {fmt(f.get('average_error'), '{:.2e}')} | "
                     f"{f.get('n_points', 0)} | {' '.join(stab[k]['excluded']) or '—'} |")
    return lines


def _selected(fams: Mapping[Family, Sequence[tuple[float, Mapping[str, Any]]]]) -> list[str]:
    lines = ["## Selected points (N = 500)", "",
             "| e_n | e_t | φ | T | ν* | p/ν | theory p/ν | −σ_xy/ν | theory | D/(νT) | theory | Q6 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for k in SELECTED_FAMILIES:
        for phi, d in fams[k]:
            if d["status"] != "ok" or phi not in SELECTED_PHI:
                continue
            ce = chapman_enskog(d)
            T = _get(d, "T")
            nu = _get(d, "nu")[0]
            lines.append(
                f"| {k[0]:g} | {k[1]:g} | {phi:.2f} | {T[0]:.4f} ± {T[1]:.4f} | "
                f"{_get(d, 'nu_star')[0]:.1f} | {_get(d, 'pressure')[0] / nu:.4f} | "
                f"{ce['p_over_nu']:.4f} | {_get(d, 'shear_stress')[0] / nu:.4f} | "
                f"{ce['shear_over_nu']:.4f} | {_get(d, 'dissipation')[0] / (nu * T[0]):.4f} | "
                f"{fmt(ce['dissipation_over_nuT'], '{:.4f}')} | {_get(d, 'Q6')[0]:.3f} |")
    return lines


def report(fams: Mapping[Family, Sequence[tuple[float, Mapping[str, Any]]]],
           stab: Mapping[Family, Mapping[str, Any]], fits: Mapping[Family, dict | None],
           before: Mapping[Family, Mapping[str, Any]], spent: Mapping[str, float],
           pr: Mapping[str, Any], n_scenes: int, quick: bool) -> str:
    """The Markdown report.

    Parameters
    ----------
    fams : mapping
        The judged families (:func:`~hybridshear.workflow.sheared_tables.judge_families`).
    stab : mapping
        Their Table 1 rows (:func:`~hybridshear.workflow.sheared_tables.table1_rows`).
    fits : mapping
        Their Table 2 fits (:func:`~hybridshear.workflow.sheared_tables.fit_families`).
    before : mapping
        The fit before the checks (:func:`~hybridshear.workflow.sheared_tables.table2_before`).
    spent : mapping
        :func:`cost` of the analysed points.
    pr : mapping
        The protocol (run lengths ``equilibrate``, ``produce``, ``n_blocks``).
    n_scenes : int
        How many scenes were analysed.
    quick : bool
        The ``--quick`` protocol (named in the title).

    Returns
    -------
    str
        The report, ending in a newline.
    """
    lines = [f"# Kumaran (2009) by hybridshear EDMD — {'quick' if quick else 'paper'} protocol", "",
             f"N = 500 (order parameters also 256, 1372), FCC start, {pr['equilibrate']:g} + "
             f"{pr['produce']:g} collisions per particle, {pr['n_blocks']} blocks; errors are "
             "block standard errors.", "",
             f"Store: {n_scenes} scenes analysed (engine wall time summed over points "
             f"{spent['wall_s']:.0f} s, CPU time {spent['cpu_s']:.0f} s; the machine was shared); "
             f"median {spent['rate']:.3g} collisions per CPU second at N = 500.", "",
             "Every document is judged with the current checks (hybridshear.checks; stored "
             "documents carry the verdict of their day).", ""]
    lines += _table1(stab)
    lines += [""] + _table2(stab, fits, before)
    lines += ["", "The ordering check's random-state level of Q6 (hybridshear.checks.random_level) "
              "is measured on sheared states certified disordered: q6_null.md "
              "(`python tools/q6_null.py --summary --out OUT/q6_null.csv --store OUT/store`)."]
    lines += ["", "## Figures", "",
              ", ".join(FIGURES) + ".", "",
              "Theory in Figs 20–22: χ from the measured ν (eq. 3.21); Enskog p = nT[1 + 2(1+e_n)φχ]; "
              "elastic Enskog viscosity (first Sonine) for −σ_xy; D = ν(1 − e_n²)T for Gaussian "
              "colliding pairs.", ""]
    lines += _selected(fams)
    return "\n".join(lines) + "\n"
