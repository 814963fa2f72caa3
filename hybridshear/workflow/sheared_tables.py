"""Seed 001 Tables 1 and 2 from a sweep store, every document judged with the current checks.

:func:`judge_families` reads each family's documents and re-judges them (:func:`judged`);
:func:`table1_row` turns a family into its Table 1 row (φ_max before the first point the checks
reject, and that point's first failing check); :func:`fit_families` gives the eq. 3.25 fits of
Table 2 over the points the checks pass; :func:`table2_before` reads the fit of an already written
``table2.csv`` (the fit before the checks excluded points), and :func:`write_table1` /
:func:`write_table2` write the two CSVs beside the paper's values.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store
from hybridshear.workflow.sheared_paper import FAMILIES, PAPER_T1, PAPER_T2
from hybridshear.workflow.sheared_states import PHI_FIT_MIN, family_docs, fit_family
from hybridshear.workflow.sheared_table1 import PHI_T1_TOP, table1_grid

Family = tuple[float, float]
#: the columns of ``table1.csv`` after ``e_n, e_t, phi_max_paper``
TABLE1_COLUMNS = ("phi_max", "first_failure", "phi_first_failure", "failed_checks", "grid_top",
                  "complete")
#: the columns of ``table2.csv``
TABLE2_HEADER = ("e_n", "e_t", "phi_ad_paper", "a_paper", "nu0_paper", "avg_error_paper",
                 "phi_ad", "a", "nu0", "avg_error", "n_points", "phi_fit_max", "excluded",
                 "phi_ad_before", "a_before", "nu0_before", "n_points_before")


def judged(doc: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a stored document with the verdict of the current checks.

    Stored documents were judged by the catalogue of their day
    (:func:`hybridshear.sweep.verdict.verdict_of` with ``rejudge=True``).

    Returns
    -------
    dict
        The document with ``status``, ``checks``, ``reason``, ``first_failure`` and
        ``failed_checks`` of the verdict.
    """
    from hybridshear.sweep.verdict import verdict_of
    v = verdict_of(doc, rejudge=True)
    d = dict(doc)
    d.update(status=v["status"], checks=v["checks"], reason=v["reason"],
             first_failure=v["first_failure"], failed_checks=v["failed_checks"])
    return d


def judge_families(store: Store, scenes: Iterable[Scene],
                   families: Sequence[Family] = tuple(FAMILIES)
                   ) -> dict[Family, list[tuple[float, dict[str, Any]]]]:
    """Every family's stored documents (N = 500), sorted by φ and judged now (:func:`judged`).

    Parameters
    ----------
    store : Store
    scenes : iterable of Scene
        The declared points (a stored document not among them is not read).
    families : sequence of (e_n, e_t)

    Returns
    -------
    dict
        (e_n, e_t) → list of (φ, judged document).
    """
    scenes = list(scenes)
    return {(a, t): [(phi, judged(d)) for phi, d in family_docs(store, scenes, a, t)]
            for (a, t) in families}


def table1_row(docs: Sequence[tuple[float, Mapping[str, Any]]],
               grid: Sequence[float] | None = None) -> dict[str, Any]:
    """Seed 001 Table 1 row of one family from the checks.

    φ_max is the grid point just below the family's lowest point whose verdict is not ok, once
    that point is run (it passes, else it would be the lowest failure); the points below it are
    not required (the walk of :mod:`~hybridshear.workflow.sheared_table1` starts at the
    paper's φ_max, below it the Table 2 sweep ran the 0.01 grid).  A family without a failure
    has φ_max only as a lower bound (its highest point) until its walk reaches the grid's top
    :data:`~hybridshear.workflow.sheared_table1.PHI_T1_TOP`; one whose neighbour below the
    failure is not run yet has NaN.

    Parameters
    ----------
    docs : sequence of (φ, document)
        The family's judged documents (:func:`judged`), sorted by φ.
    grid : sequence of float, optional
        The family's Table 1 grid (sorted; default: the φ of ``docs``): its point below the
        lowest failure is the one φ_max needs.

    Returns
    -------
    dict
        ``phi_max``, ``first_failure`` (the first check the lowest failing point fails, or why
        there is none), ``phi_first_failure``, ``failed_checks`` (space separated),
        ``grid_top`` (the highest point run), ``complete`` and ``excluded``
        (``"φ:check+check"`` of every point with φ ≥ 0.52 the checks reject).
    """
    excluded = [f"{phi:g}:{'+'.join(d['failed_checks']) or d['status']}" for phi, d in docs
                if d["status"] != "ok" and phi >= PHI_FIT_MIN - 1e-9]
    top = max((phi for phi, _ in docs), default=math.nan)
    have = {round(phi, 3) for phi, _ in docs}
    grid = sorted(grid) if grid else sorted(have)
    bad_docs = [(phi, d) for phi, d in docs if d["status"] != "ok"]
    best, first, at, bad, complete = math.nan, None, None, [], False
    if bad_docs:
        at, d = bad_docs[0]
        first, bad = d["first_failure"], d["failed_checks"]
        below = [p for p in grid if p < at - 1e-9]
        if not below:
            complete = True
        elif round(below[-1], 3) in have:
            best, complete = below[-1], True
        else:
            first = f"{first} (at φ = {at:g}; φ = {below[-1]:g} below it not run yet)"
    elif docs:
        best = top
        complete = top >= PHI_T1_TOP - 1e-9
        first = (f"none up to {PHI_T1_TOP:g}" if complete else
                 f"not reached: all ok up to {top:g} (walk unfinished)")
    else:
        first = "not run yet"
    return {"phi_max": best, "first_failure": first, "phi_first_failure": at,
            "failed_checks": " ".join(bad), "grid_top": top, "complete": complete,
            "excluded": excluded}


def table1_rows(fams: Mapping[Family, Sequence[tuple[float, Mapping[str, Any]]]],
                pr: Mapping[str, Any]) -> dict[Family, dict[str, Any]]:
    """:func:`table1_row` of every family over its Table 1 grid under the protocol ``pr``.

    Returns
    -------
    dict
        (e_n, e_t) → row.
    """
    return {k: table1_row(v, table1_grid(*k, pr)) for k, v in fams.items()}


def fit_families(fams: Mapping[Family, Sequence[tuple[float, Mapping[str, Any]]]],
                 stab: Mapping[Family, Mapping[str, Any]],
                 families: Sequence[Family] = tuple(FAMILIES)) -> dict[Family, dict | None]:
    """Table 2: the eq. 3.25 fit of each family over its ok points, 0.52 ≤ φ ≤ its φ_max.

    Returns
    -------
    dict
        (e_n, e_t) → :func:`~hybridshear.workflow.sheared_states.fit_family`, None where the
        family has no φ_max or too few points.
    """
    return {k: fit_family(fams[k], stab[k]["phi_max"]) if math.isfinite(stab[k]["phi_max"])
            else None for k in families}


def table2_before(path: Path) -> dict[Family, dict[str, float | None]]:
    """The Table 2 fit as it was before the checks excluded points (for before/after).

    Parameters
    ----------
    path : path
        A ``table2.csv``: its ``*_before`` columns where it was already refitted, else its fit
        columns.  A missing file gives an empty dict.

    Returns
    -------
    dict
        (e_n, e_t) → ``phi_ad``, ``a``, ``nu0``, ``n_points`` (None where empty).
    """
    out: dict = {}
    if not path.is_file():
        return out
    with path.open() as fh:
        for r in csv.DictReader(fh):
            sfx = "_before" if "phi_ad_before" in r else ""
            vals = [r.get(c + sfx) for c in ("phi_ad", "a", "nu0", "n_points")]
            out[(float(r["e_n"]), float(r["e_t"]))] = {
                n: (float(v) if v not in (None, "") else None)
                for n, v in zip(("phi_ad", "a", "nu0", "n_points"), vals)}
    return out


def write_table1(path: Path, stab: Mapping[Family, Mapping[str, Any]],
                 families: Sequence[Family] = tuple(FAMILIES)) -> None:
    """Write ``table1.csv``: per family the paper's φ_max beside the row of :func:`table1_row`."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["e_n", "e_t", "phi_max_paper", *TABLE1_COLUMNS])
        for k in families:
            w.writerow([k[0], k[1], PAPER_T1[k], *(stab[k][c] for c in TABLE1_COLUMNS)])


def write_table2(path: Path, fits: Mapping[Family, dict | None],
                 stab: Mapping[Family, Mapping[str, Any]],
                 before: Mapping[Family, Mapping[str, Any]],
                 families: Sequence[Family] = tuple(FAMILIES)) -> None:
    """Write ``table2.csv``: per family the paper's fit, ours, the φ it spans and excludes, and
    the fit before the checks (:func:`table2_before`, read before ``path`` is overwritten)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TABLE2_HEADER)
        for k in families:
            f = fits[k] or {}
            b = before.get(k, {})
            w.writerow([k[0], k[1], *PAPER_T2[k], f.get("phi_ad"), f.get("a"), f.get("nu0"),
                        f.get("average_error"), f.get("n_points", 0), stab[k]["phi_max"],
                        " ".join(stab[k]["excluded"]), b.get("phi_ad"), b.get("a"),
                        b.get("nu0"), b.get("n_points")])
