"""Move the points of the old per-point cache of ``workflows/kumaran2009_dynamics.py`` into the
sweep store, from the ``diffusion.csv`` and ``checks.json`` it left (the cache itself — the
trajectories, ``NAME.json`` and ``NAME.analysis.json`` — was never committed).

A migrated point is a result document keyed like a point run through the store
(:func:`hybridshear.workflow.dynamics.point_key`), holding what the two files kept: T, the
collision rate, Q6 and their errors, the strain and time of the production, the overlaps, the
CPU time, D_xx … D_xy (MSD), D_yy, D_zz from F_s (k = 2πn/L: all three n from ``checks.json``
where the check used the point, else n = 1 from the CSV) and the isotropic Green–Kubo D.  Its
analysis carries ``migrated_from``; it has no curves (MSD, F_s, VACF), so the curve figures use
only points run through the store.  Nothing is recomputed.
"""
from __future__ import annotations

import csv
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from hybridshear.io.result import make_result
from hybridshear.sweep.store import Store
from hybridshear.workflow.dynamics import Point, point_key, point_scene

_SCALARS = ("T", "T_err", "collision_rate", "collision_rate_err", "Q6", "Q6_err", "strain",
            "time", "overlaps", "cpu_s_run")


def _num(v: str) -> float | None:
    return float(v) if v not in ("", None) else None


def migrate(store: Store, csv_path: Path, checks_path: Path, pr: dict[str, Any],
            points: list[Point], source: str) -> list[str]:
    """Write a document for every point of ``points`` that the CSV holds and the store does not;
    return their names.  ``source`` names where the files come from (a commit)."""
    rows = {r["name"]: r for r in csv.DictReader(open(csv_path, newline=""))}
    # checks.json kept full-precision numbers of the random sheared points: F_s's D at every k,
    # the MSD's D (yy, zz with errors; xx with its relative error; xy with its error)
    isf: dict[str, dict[str, tuple[float, float]]] = {}
    full: dict[str, dict[str, tuple[float, float]]] = {}
    if checks_path.exists():
        ch = json.loads(checks_path.read_text())
        for r in ch.get("isf_vs_msd", []):
            isf.setdefault(r["name"], {})[r["k"]] = (r["D_isf"], r["D_isf_err"])
            full.setdefault(r["name"], {})[r["component"]] = (r["D_msd"], r["D_msd_err"])
        for r in ch.get("statements", {}).get("anisotropy", []):
            full.setdefault(r["name"], {})["xx"] = (r["D_xx"], r["rel_err_xx"] * r["D_xx"])
        for r in ch.get("statements", {}).get("D_xy", []):
            full.setdefault(r["name"], {})["xy"] = (r["D_xy"], r["D_xy_err"])
    done = []
    for p in points:
        r = rows.get(p.name)
        key = point_key(p, pr)
        if r is None or store.status(key) != "new" or r["protocol"] not in ("", pr["name"]):
            continue
        a: dict[str, Any] = {"version": "migrated", "migrated_from": source, "point": asdict(p),
                             "name": p.name, "status": r["status"], "failed_checks": [],
                             "protocol": r["protocol"], "q6": None, "q6_err": None,
                             **{k: _num(r[k]) for k in _SCALARS}}
        a["overlaps"] = int(a["overlaps"] or 0)
        if p.kind == "D":
            a["D"] = {k: _num(r[f"D_{k}"]) for k in ("xx", "yy", "zz", "xy")}
            a["D_err"] = {k: _num(r[f"D_{k}_err"]) for k in ("xx", "yy", "zz", "xy")}
            for k, (v, e) in full.get(p.name, {}).items():
                a["D"][k], a["D_err"][k] = v, e
            ks = isf.get(p.name, {})
            a["isf_D"], a["isf_D_err"] = {}, {}
            for d in "yz":
                for n in (1, 2, 3):
                    k = f"k{d}{n}"
                    v = ks.get(k) or ((_num(r[f"D_isf_{d}{d}"]), _num(r[f"D_isf_{d}{d}_err"]))
                                        if n == 1 else None)
                    if v is not None and v[0] is not None:
                        a["isf_D"][k], a["isf_D_err"][k] = v
        elif r["D_green_kubo_iso"]:
            a["green_kubo_iso"] = _num(r["D_green_kubo_iso"])
            a["green_kubo_iso_err"] = _num(r["D_green_kubo_iso_err"])
        obs = {k: a[k] for k in ("T", "collision_rate", "Q6") if a[k] is not None}
        err = {k: a[k + "_err"] for k in obs if a.get(k + "_err") is not None}
        diag = {"migrated_from": source, "time": a["time"], "strain": a["strain"],
                "overlaps": a["overlaps"], "protocol": r["protocol"], "analysis": a}
        doc = make_result("edmd", point_scene(p, pr), obs, err, diag,
                          {"cpu_s": a["cpu_s_run"], "cpu_s_total": a["cpu_s_run"]},
                          status=r["status"] if r["status"] != "failed" else "failed",
                          reason=None if r["status"] != "failed" else "failed (migrated)")
        store.write(key, doc)
        done.append(p.name)
    return done
