#!/usr/bin/env python
"""The speed–accuracy atlas (issue 14 item 1): every method against a converged reference, per scene.

Scenes: φ ∈ {0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.58, 0.6} × e_n ∈ {0.95, 0.9, 0.8, 0.7}, smooth,
plus rough (e_t = 1) at φ ∈ {0.1, 0.3, 0.5}, e_n = 0.9; sheared, γ̇ = d = m = 1.  Per scene:

* the reference: EDMD at 3 box sizes below the critical size of the stability map, each run long
  enough (from the per-block variance of its pilot run) for the 1/N extrapolation to reach a
  relative standard error ≤ 0.2 % in T, p, −P_xy, ν and η*;
* every method at its settings (EDMD N and run length, DSMC N and δt, LAMMPS k and dt, theory)
  as error against CPU cost, the systematic part (against the reference) and the statistical part
  (the point's own standard error) separated, with the Pareto front.

Everything runs through one sweep store (``OUT/store``), one point at a time in the order of
:func:`hybridshear.workflow.atlas.next_tasks` (cheapest informative first); a stopped run resumes
where it was.  Several processes may run on one store at once (one per core: each passes over the
points another holds and takes the next ready one).  The report (``--report``, also written at the end of a run) reads whatever the store
holds: ``references.csv``, ``points.csv``, ``cost.json``, one chart per scene
(``charts/<scene>.png``), ``maps.png`` and ``maps.csv``, and the planner refitted from the atlas with
its held-out check (``plan_model.json``, ``planner_check.csv``): the model is fitted to every scene
but the held-out ones (:func:`hybridshear.planner.atlas_fit.fit_from_atlas`), its answers on the
held-out scenes are run (as points of the store) and compared with their references.

Usage::

    python workflows/atlas.py [OUT] [--quick] [--until HH:MM] [--report] [--no-lammps]

``OUT`` defaults to ``workflows/results/atlas`` (``--quick``: ``/tmp/atlas_quick``).  ``--quick``
is three scenes with small sizes and loose targets (minutes); ``--report`` only writes the report
from the store; ``--until`` stops starting new points at that time of day.
"""
from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import signal
import sys
import time
from pathlib import Path

from hybridshear import methods
from hybridshear.errors import sigterm_raises
from hybridshear.planner import atlas_fit
from hybridshear.planner.model import plan
from hybridshear.sweep.store import Store
from hybridshear.workflow import atlas
from hybridshear.workflow.atlas_report import write_report
from hybridshear.workflow.protocol import deadline, out_folder

ROOT = Path(__file__).resolve().parent
#: the reference must be this many times more precise than the tolerance it judges
REF_MARGIN = 4.0


# ------------------------------------------------------------- the planner's held-out check --
def _all_rows(d: atlas.Design, led: atlas.Ledger) -> list[dict]:
    bias = atlas._load_dsmc_bias()
    rows = []
    for sc in d.scenes:
        rows += atlas.point_rows(sc, d, led, None, bias)
    return rows


def _checkable(d: atlas.Design, led: atlas.Ledger):
    """(held-out scene, its reference) for the held-out scenes with a reference (whether it is
    extrapolated and precise enough is judged per observable and tolerance by the caller)."""
    out = []
    for sc in d.held_out:
        ref = atlas.reference(sc, d, led)
        if ref:
            out.append((sc, ref))
    return out


def recommended_scene(choice: dict, sc: atlas.AtlasScene, d: atlas.Design,
                      led: atlas.Ledger) -> dict | None:
    """The scene dict that runs the planner's chosen option on ``sc`` (None: cannot be built)."""
    st = choice["settings"]
    build = {
        "edmd": lambda: atlas.edmd_scene(sc, int(st["n_particles"]), float(st["equilibrate"]),
                                         float(st["produce"]),
                                         atlas._seed(sc, "plan", st["n_particles"],
                                                     st["produce"]), 20),
        "dsmc": lambda: atlas.dsmc_scene(sc, {"n": int(st["n_particles"]), "dt": st["dt"],
                                              "equilibrate": st["equilibrate"],
                                              "produce": st["produce"]}),
        "theory": lambda: atlas.theory_scene(sc),
        "lammps": lambda: _lammps_recommended(sc, st, d, led),
    }
    return build[choice["method"]]()


def _lammps_recommended(sc, st, d, led):
    rate = atlas.pilot_rate(sc, d, led)
    if rate is None:
        return None
    base = atlas.lammps_scene(sc, {"k": st["stiffness"], "dtf": st["dt_fraction"]}, d, rate)
    base["produce_strain"] = base["produce_strain"] * float(st.get("run_length_x", 1.0))
    base["n_particles"] = int(st["n_particles"])
    return methods.get("lammps").scene_from_dict(base).to_dict()


def planner_answers(d: atlas.Design, led: atlas.Ledger) -> tuple[dict | None, list[dict]]:
    """(the model refitted without the held-out scenes, one answer per held-out scene,
    planned observable and tolerance whose reference is extrapolated from ≥ 3 sizes and
    :data:`REF_MARGIN` times more precise than the tolerance).  EDMD is recommended at no box
    larger than the largest size of the scene's reference (and of the model's data): beyond it
    the reference says nothing of the box, which may have left uniform shear."""
    todo = []
    for sc, ref in _checkable(d, led):
        for key, ob in atlas_fit.PLANNED.items():
            for tol in d.check_tolerances:
                r = ref.get(key)
                if r and r.get("reference_kind") == atlas.KIND_FINITE:
                    continue   # the planner models errors against an infinite system
                if r and r["n_sizes"] >= min(3, d.n_sizes) and r["rel_error"] * REF_MARGIN <= tol:
                    todo.append((sc, key, ob, tol, r))
    if not todo:
        return None, []
    try:
        model = atlas_fit.fit_from_atlas(_all_rows(d, led),
                                         exclude=[(s.phi, s.e_n, s.e_t) for s in d.held_out])
    except ValueError:
        return None, []
    out = []
    for sc, key, ob, tol, r in todo:
        res = plan(sc.phi, sc.e_n, ob, tol, sc.e_t, model, n_max=max(r["sizes"]))
        out.append({"scene": sc, "observable": key, "tolerance": tol, "reference": r,
                    "answer": res, "run": recommended_scene(res["choice"], sc, d, led)})
    return model, out


def planner_tasks(d: atlas.Design, led: atlas.Ledger) -> list[atlas.Task]:
    """The runs of the planner's recommendations on the held-out scenes not yet in the store."""
    _, answers = planner_answers(d, led)
    tasks, seen = [], set()
    for i, a in enumerate(answers):
        s = a["run"]
        if s is None or led.get(s) is not None:
            continue
        t = atlas.Task(a["answer"]["choice"]["method"], s,
                       f"{a['scene'].name} planner check {a['observable']} "
                       f"tol {a['tolerance']:g}", (a["scene"].name, i))
        if t.key not in seen and a["answer"]["choice"]["cpu_s"] <= PLAN_CHECK_MAX_CPU:
            seen.add(t.key)
            tasks.append(t)
    return tasks


#: a recommendation dearer than this (estimated CPU s) is reported, not run
PLAN_CHECK_MAX_CPU = 3600.0


def planner_check(d: atlas.Design, store: Store, out: Path) -> list[dict]:
    """Write ``plan_model.json`` and ``planner_check.csv``: per held-out answer the recommended
    method and settings, the predicted CPU and error bound, and — where the recommended run is
    in the store — its CPU, its error against the reference and whether it met the tolerance."""
    led = atlas.Ledger(store)
    model, answers = planner_answers(d, led)
    rows = []
    if model is None:  # no answer to check yet: the refit is still written
        try:
            model = atlas_fit.fit_from_atlas(_all_rows(d, led),
                                             exclude=[(s.phi, s.e_n, s.e_t) for s in d.held_out])
        except ValueError:
            model = None
    if model is not None:
        (out / "plan_model.json").write_text(json.dumps(model, indent=1, default=str) + "\n")
    for a in answers:
        c, sc, r = a["answer"]["choice"], a["scene"], a["reference"]
        doc = led.get(a["run"]) if a["run"] is not None else None
        row = {"phi": sc.phi, "e_n": sc.e_n, "e_t": sc.e_t, "observable": a["observable"],
               "tolerance": a["tolerance"], "ref_rel_error": r["rel_error"],
               "method": c["method"],
               "settings": " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                    for k, v in c["settings"].items()),
               "predicted_cpu_s": c["cpu_s"], "predicted_bound": c["error_bound"],
               "planner_met": a["answer"]["met"]}
        if doc is None:
            row["run_status"] = ("not run (estimated CPU above "
                                 f"{PLAN_CHECK_MAX_CPU:g} s)" if c["cpu_s"] > PLAN_CHECK_MAX_CPU
                                 else "pending")
        else:
            v, e = atlas.value(doc, a["observable"]) if atlas.usable(doc) else (float("nan"),) * 2
            err = v / r["value"] - 1.0
            row.update(run_status=doc["status"], cpu_s=doc["cost"].get("cpu_s"), error=err,
                       own_rel_se=abs(e / r["value"]), met=abs(err) <= a["tolerance"],
                       met_with_2sigma=abs(err) + 2 * abs(e / r["value"]) <= a["tolerance"])
        rows.append(row)
    cols = ["phi", "e_n", "e_t", "observable", "tolerance", "ref_rel_error", "method",
            "settings", "predicted_cpu_s", "predicted_bound", "planner_met", "run_status",
            "cpu_s", "error", "own_rel_se", "met", "met_with_2sigma"]
    atlas.write_csv(rows, out / "planner_check.csv", cols)
    return rows


@contextlib.contextmanager
def _report_lock(out: Path):
    """Held while the report is written: processes sharing one store (one per core) that end
    together write it one after the other, each from the whole store."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".report.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="three scenes, minutes")
    ap.add_argument("--report", action="store_true", help="only write the report from the store")
    ap.add_argument("--no-lammps", action="store_true", help="leave the LAMMPS settings out")
    ap.add_argument("--until", default=None, metavar="HH:MM",
                    help="start no new point after this time of day")
    ap.add_argument("--cost", action="store_true", help="print the cost summary and exit")
    ns = ap.parse_args(argv)
    design = atlas.QUICK if ns.quick else atlas.FULL
    out = ns.out or (Path("/tmp/atlas_quick") if ns.quick else ROOT / "results" / "atlas")
    try:
        until = deadline(ns.until)
        if not ns.cost:  # (--cost only reads)
            out_folder(out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    store = Store(out / "store")
    lammps = not ns.no_lammps
    if ns.cost:
        print(json.dumps(atlas.cost_summary(design, atlas.Ledger(store), lammps), indent=1))
        return 0
    if not ns.report:
        store.check_writable()
        t0 = time.time()
        try:
            with sigterm_raises():
                n = atlas.run_all(design, store, lammps=lammps, deadline=until,
                                  log=lambda s: print(s, file=sys.stderr, flush=True),
                                  extra=planner_tasks)
        except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the running point keeps its
            signum = int(getattr(exc, "signum", 0) or signal.SIGINT)  # last checkpoint
            print(f"atlas: interrupted by {signal.Signals(signum).name}; the store keeps every "
                  f"finished point and the running one's last checkpoint (at most "
                  f"{atlas.CHECKPOINT_EVERY:g} collisions per particle back): run the same "
                  "command to go on", file=sys.stderr)
            return 128 + signum
        print(f"atlas: ran {n} points in {time.time() - t0:.0f} s", file=sys.stderr)
    with _report_lock(out):
        write_report(design, store, out, lammps=lammps)
        rows = planner_check(design, store, out)
    print(f"atlas: report in {out} ({len(rows)} planner checks)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
