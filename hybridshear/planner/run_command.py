"""``hybridshear run``: one run of a scene, by the method the planner picks or by the one named.

``hybridshear run --method auto --phi P --e-n A [--e-t T] --observable eta|T|p|nu
--tolerance TOL [--json FILE] [run flags]`` asks :func:`hybridshear.planner.model.plan` for the
cheapest option meeting the tolerance, says on stderr which method and settings it chose and why
(the planner's reason, estimated CPU seconds and error), builds that method's scene (the
registry's steady-state scene class, :mod:`hybridshear.methods`: EDMD
:class:`~hybridshear.scene.Scene`, :class:`~hybridshear.dsmc.scene.DSMCScene`,
:class:`~hybridshear.lammps.scene.LammpsScene`, the steady-USF
:class:`~hybridshear.theory.scene.TheoryScene`), runs it through the registry and writes the
method's normal result document with the plan in ``diagnostics.plan``.  With an explicit method
(``edmd``, ``dsmc``, ``lammps``, ``theory``) the planner's settings for that method are used.
Either way, run flags given on the command line (``--n-particles``, ``--produce``,
``--stiffness`` …) override the planner's settings; with ``auto`` a flag that the chosen method
does not have is reported on stderr and ignored, with an explicit method it is an error.
``--max-cpu`` refuses, before any work, a run whose estimated CPU time exceeds it: the planner's
estimate, scaled by the method's cost law (:data:`WORK`) where run flags change the settings.

The planner's settings become scene fields as follows (``plan.command_line`` gives the same
runs): EDMD ``n_particles, equilibrate, produce``; DSMC the steady undriven USF (``drive =
none``) with ``n_particles, dt, equilibrate, produce``; LAMMPS ``stiffness, dt_fraction,
n_particles`` with the run lengths of the speed–accuracy data (100 collisions per particle of
equilibration and ``300 × run_length_x`` of production, at the Enskog collision rate, clipped to
1–20 and 4–40 strain units); theory ``hybridshear theory usf`` (Gaussian closure).

``diagnostics.plan`` holds the ``hybridshear.plan/1`` document plus ``run_method``,
``settings_used``, ``overrides`` and ``measured``: the requested observable as this method reports
it (T; p = tr P/3; η = −P_xy/γ̇; ν collisions per unit volume and time), with its standard error
where the method gives one, beside the planner's error estimate.  ``D`` is refused before any
work: it is measured from a trajectory (``hybridshear plan --observable D`` gives the EDMD settings,
then ``--h5md`` and ``hybridshear analyze``).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Any

from hybridshear import methods
from hybridshear.checks import verdict_summary as verdict_line, warn
from hybridshear.errors import InputError
from hybridshear.planner.command import _float, add_question_flags
from hybridshear.planner.model import load_model, plan, plan_with_model
from hybridshear.progress import add_progress_flags
from hybridshear.scene import BaseScene, allowed_range, coerce

AUTO = "auto"
METHODS = (AUTO,) + methods.names()
#: the scene fields given by --phi/--e-n/--e-t (not run flags)
_STATE = ("phi", "e_n", "e_t")
#: LAMMPS run lengths of the speed–accuracy data (workflows/speed_accuracy.py, quick)
LAMMPS_COLL = (100.0, 300.0)
LAMMPS_EQ_STRAIN = (1.0, 20.0)
LAMMPS_PROD_STRAIN = (4.0, 40.0)


def _input_error(msg: str) -> Exception:
    return InputError(msg)


def _simulation_scenes() -> dict[str, type]:
    """The steady-state scene classes of the registry's simulation methods (those built on the
    shared :class:`~hybridshear.scene.BaseScene`)."""
    out = {}
    for name in methods.names():
        cls = methods.get(name).steady_scene_class
        if issubclass(cls, BaseScene):
            out[name] = cls
    return out


def run_fields() -> dict[str, dataclasses.Field]:
    """The union of the run settings (scene fields but φ, e_n, e_t) of the simulation methods."""
    out: dict[str, dataclasses.Field] = {}
    for cls in _simulation_scenes().values():
        for f in dataclasses.fields(cls):
            if f.name not in _STATE:
                out.setdefault(f.name, f)
    return out


def _fields_of(method: str) -> set[str]:
    m = methods.get(method)
    if m.settings is not None:
        return set(m.settings)
    return {f.name for f in dataclasses.fields(m.steady_scene_class)}


def register(sub) -> None:
    p = sub.add_parser(
        "run", help="run a scene by the cheapest adequate method (--method auto) or a named one",
        description="Ask the planner (hybridshear plan) for the method and settings meeting "
                    "--tolerance for --observable, run them, and write the result document with "
                    "the plan in diagnostics.plan.  Run flags override the planner's settings.")
    p.add_argument("--method", choices=METHODS, default="auto",
                   help="auto (the planner's choice, default) or the method to run")
    add_question_flags(p)
    p.add_argument("--json", metavar="FILE", default=None, help="write the result document here")
    p.add_argument("--model", metavar="PATH", help="planner model file (default: the shipped one)")
    p.add_argument("--max-cpu", dest="max_cpu", type=_float("max_cpu"), default=math.inf,
                   metavar="S", help="refuse to start a run estimated to need more CPU seconds")
    p.add_argument("--dry-run", action="store_true", help="print the plan and the scene only")
    add_progress_flags(p)
    g = p.add_argument_group("run flags (override the planner's settings)")
    for name, f in run_fields().items():
        g.add_argument("--" + name.replace("_", "-"), dest="run_" + name, default=None,
                       metavar=name.upper(), help=f"{f.metadata['help']} ({allowed_range(f)})")
    g.add_argument("--closure", dest="run_closure", default=None, metavar="CLOSURE",
                   help="theory: steady-USF closure (gaussian or grad)")
    p.set_defaults(func=main)


# --------------------------------------------------------------------------- settings --
def _lammps_strains(phi: float, e_n: float, run_length_x: float) -> tuple[float, float]:
    """Equilibration and production strains as in the speed–accuracy data (module docstring)."""
    from hybridshear.theory.usf import usf_steady
    try:
        rate = float(usf_steady(min(e_n, 0.999), phi).collision_rate)
    except (ValueError, RuntimeError):
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        return 5.0, 20.0 * run_length_x
    eq = min(max(LAMMPS_COLL[0] / rate, LAMMPS_EQ_STRAIN[0]), LAMMPS_EQ_STRAIN[1])
    prod = min(max(LAMMPS_COLL[1] / rate, LAMMPS_PROD_STRAIN[0]), LAMMPS_PROD_STRAIN[1])
    return eq, prod * run_length_x


def _pick_keys(st: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    return {k: st[k] for k in keys if k in st}


def _lammps_settings(st: dict[str, Any], phi: float, e_n: float) -> dict[str, Any]:
    eq, prod = _lammps_strains(phi, e_n, float(st.get("run_length_x", 1.0)))
    out = _pick_keys(st, ("stiffness", "dt_fraction", "n_particles"))
    out.update(equilibrate_strain=round(eq, 3), produce_strain=round(prod, 3))
    return out


#: the planner's settings of each method → its scene fields (module docstring)
SCENE_SETTINGS = {
    "edmd": lambda st, phi, e_n: _pick_keys(st, ("n_particles", "equilibrate", "produce")),
    "dsmc": lambda st, phi, e_n: {**_pick_keys(st, ("n_particles", "dt", "equilibrate",
                                                    "produce")), "drive": "none"},
    "lammps": _lammps_settings,
    "theory": lambda st, phi, e_n: {"closure": st.get("closure", "gaussian")},
}


def _lammps_work(f: dict[str, Any]) -> float:
    """LAMMPS cost ∝ N √k (steps per contact time) × strain (the model's κ_L scaling)."""
    strain = float(f.get("equilibrate_strain", 0.0)) + float(f.get("produce_strain", 0.0))
    return (float(f.get("n_particles", 500)) * math.sqrt(float(f.get("stiffness", 1e5)))
            * float(f.get("dt_fraction", 50.0)) * strain)


#: a measure of the work of each method's scene fields, to scale the planner's CPU estimate to
#: the settings a user's run flags change (the cost laws of the planner model's docstring)
WORK = {
    "edmd": lambda f: float(f["n_particles"]) * (float(f["equilibrate"]) + float(f["produce"])),
    "dsmc": lambda f: (float(f["n_particles"]) * (float(f["equilibrate"]) + float(f["produce"]))
                       / float(f["dt"])),
    "lammps": _lammps_work,
    "theory": lambda f: 1.0,
}


def estimated_cpu(method: str, cpu_planned: float, planned: dict[str, Any],
                  used: dict[str, Any]) -> float:
    """The planner's CPU estimate for the settings actually run (``used``: the planned scene
    fields with the user's overrides), scaled by the method's work law (:data:`WORK`)."""
    w0 = WORK[method](planned)
    return cpu_planned * (WORK[method](used) / w0 if w0 > 0 else 1.0)


def scene_settings(method: str, settings: dict[str, Any], phi: float, e_n: float) -> dict:
    """Scene fields of ``method`` from the planner's settings (module docstring)."""
    return SCENE_SETTINGS[method](dict(settings), phi, e_n)


def _user_flags(ns) -> dict[str, str]:
    names = list(run_fields()) + ["closure"]
    return {k: getattr(ns, "run_" + k) for k in names if getattr(ns, "run_" + k, None) is not None}


def _pick(res: dict, method: str) -> dict | None:
    for o in [res["choice"], *res["alternatives"]]:
        if o["method"] == method:
            return o
    return None


# ------------------------------------------------------------------------------ theory --
def theory_inputs(phi: float, e_n: float, e_t: float, closure: str, shear_rate: Any):
    """The validated inputs of the steady-USF theory: (TheoryScene, shear rate)."""
    from hybridshear.theory.method import usf_scene
    sc = usf_scene(phi, e_n, e_t, closure, shear_rate)
    return sc, sc.shear_rate


# ------------------------------------------------------------------------------- running --
def build_scene(method: str, phi: float, e_n: float, e_t: float, fields: dict[str, Any]):
    """The steady-state scene of ``method`` (the registry's ``steady_scene_class``)."""
    cls = methods.get(method).steady_scene_class
    if not issubclass(cls, BaseScene):  # the theory: its own validation of the USF inputs
        sc, _ = theory_inputs(phi, e_n, e_t, fields.get("closure", "gaussian"),
                              fields.get("shear_rate", 1.0))
        return sc
    return cls(phi=phi, e_n=e_n, e_t=e_t, **fields)


def _scene_dict(scene) -> dict[str, Any]:
    """The scene as its result document holds it (the theory's: phi, e_n, e_t, closure, γ̇)."""
    if isinstance(scene, BaseScene):
        return scene.to_dict()
    return {"phi": scene.phi, "e_n": scene.e_n, "e_t": -1.0, "closure": scene.closure,
            "shear_rate": scene.shear_rate}


def execute(method: str, scene, progress: bool, started: float):
    """Run ``scene`` with ``method`` through the registry and return its Result."""
    return methods.get(method).run(scene, progress=progress, started=started)


def measured(doc: dict[str, Any], observable: str) -> dict[str, Any]:
    """The requested observable as the result document gives it: value, standard error, key."""
    o, e = doc.get("observables") or {}, doc.get("errors") or {}
    gamma = float((doc.get("scene") or {}).get("shear_rate") or 1.0)
    out: dict[str, Any] = {"observable": observable, "value": None, "standard_error": None,
                           "key": None}
    if doc.get("status") == "failed":
        return out
    key = {"T": "T", "p": "pressure", "eta": "shear_stress", "nu": "nu"}[observable]
    val, err = o.get(key), e.get(key)  # every method fills the shared observables
    if observable == "eta" and val is not None:
        val = val / gamma
        err = err / gamma if isinstance(err, (int, float)) else None
    out.update(key=key, value=val, standard_error=err if isinstance(err, (int, float)) else None)
    if out["value"] and out["standard_error"] is not None:
        out["relative_standard_error"] = abs(out["standard_error"] / out["value"])
    return out


def _check_output(path: str | None, model: str | None = None) -> None:
    """``--json`` writable and not the ``--model`` file (the result document replaced it)."""
    from hybridshear.io.paths import check_paths
    check_paths({"--json": path}, text=("--json",), stdout=("--json",),
                inputs={"--model": model})


def _fmt_settings(st: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in st.items())


def main(ns: argparse.Namespace) -> int:
    from hybridshear.io.result import write_result
    started = time.time()
    if ns.model and not Path(ns.model).is_file():
        raise _input_error(f"--model={ns.model!r} is invalid: allowed an existing file")
    if not ns.max_cpu > 0:
        raise _input_error(f"max_cpu={ns.max_cpu!r} is invalid: allowed a number > 0")
    if ns.observable == "D":
        raise _input_error("observable='D' is invalid for hybridshear run: D is measured from a "
                           "trajectory, which a run does not analyse; allowed eta, T, p or nu (for "
                           "D: hybridshear plan --observable D gives the settings, then hybridshear "
                           "edmd … --h5md FILE and hybridshear analyze FILE)")
    _check_output(ns.json, ns.model)
    try:
        model = load_model(ns.model)
    except (ValueError, UnicodeDecodeError):
        raise _input_error(f"--model={ns.model!r} is invalid: not a JSON model") from None
    user = _user_flags(ns)
    from hybridshear.theory.command import TheoryScene
    for k, v in user.items():  # every flag given is range-checked, used or not
        coerce(TheoryScene.field("closure") if k == "closure" else run_fields()[k], v)
    asked = None if ns.method == AUTO else methods.get(ns.method)
    if asked is not None and ns.phi < asked.phi_min:  # the method's φ range first: its scene names it
        cls = asked.steady_scene_class  # (theory's scene has no e_t: only the fields it has)
        have = {f.name for f in dataclasses.fields(cls)}
        cls(**{k: v for k, v in (("phi", ns.phi), ("e_n", ns.e_n), ("e_t", ns.e_t))
               if k in have})
    res = plan_with_model(ns.model, model, ns.phi, ns.e_n, ns.observable, ns.tolerance,
                          e_t=ns.e_t)
    method = res["choice"]["method"] if asked is None else ns.method
    opt = _pick(res, method)
    if opt is None:
        offered = sorted({o["method"] for o in [res["choice"], *res["alternatives"]]})
        why = ("smooth spheres only" if ns.e_t != -1.0 and methods.get(method).smooth_only
               else f"observable {ns.observable}")
        raise _input_error(f"method={method!r} is invalid for this scene ({why}): allowed "
                           f"auto or one of {', '.join(offered)}")
    fields = scene_settings(method, opt["settings"], ns.phi, ns.e_n)
    planned = dict(fields)
    own = _fields_of(method)
    ignored = sorted(k for k in user if k not in own)
    if ignored and ns.method != "auto":
        raise _input_error(f"--{ignored[0].replace('_', '-')} is invalid for method {method}: "
                           f"allowed flags {', '.join('--' + k.replace('_', '-') for k in sorted(own))}")
    overrides = {k: v for k, v in user.items() if k in own}
    fields.update(overrides)
    scene = build_scene(method, ns.phi, ns.e_n, ns.e_t, fields)
    scene_dict = _scene_dict(scene)
    # as the scene holds them (validated and converted)
    fields = {k: scene_dict.get(k, v) for k, v in fields.items()}
    overrides = {k: scene_dict.get(k, v) for k, v in overrides.items()}

    c = opt
    cpu_est = estimated_cpu(method, c["cpu_s"], planned, fields) if overrides else c["cpu_s"]
    if cpu_est > ns.max_cpu and not ns.dry_run:
        raise _input_error(f"max_cpu={ns.max_cpu:g} is too small: the {method} run is estimated "
                           f"at {cpu_est:.3g} CPU s{' with your flags' if overrides else ''}; "
                           f"allowed max_cpu >= {cpu_est:.3g}, a looser --tolerance or smaller "
                           "run flags")
    head = ("plan" if asked is None else f"method {method} (asked), planner's settings")
    met = res["met"] if asked is None else c["meets"]
    print(f"hybridshear run: {head}: {method} ({_fmt_settings(c['settings'])})"
          + ("" if met else f" [does NOT meet tolerance {ns.tolerance:g}]"), file=sys.stderr)
    reason = res["choice"]["reason"] if method == res["choice"]["method"] else c["reason"]
    print(f"hybridshear run:   why: {reason}", file=sys.stderr)
    print(f"hybridshear run:   estimated CPU {c['cpu_s']:.3g} s, error of {ns.observable} "
          f"{c['error_bound']:.2%} (statistical {c['error_stat']:.2%} x2 + systematic "
          f"{c['error_sys']:.2%})", file=sys.stderr)
    if overrides:
        print(f"hybridshear run:   your flags: {_fmt_settings(overrides)} (estimated CPU with "
              f"them {cpu_est:.3g} s; the error estimates are for the planner's settings)",
              file=sys.stderr)
    for k in ignored:
        print(f"hybridshear run:   ignored --{k.replace('_', '-')}: not a {method} setting",
              file=sys.stderr)
    if ns.dry_run:
        print(f"{method} {_fmt_settings({k: v for k, v in scene_dict.items() if k != 'method'})}")
        return 0

    doc = execute(method, scene, ns.progress, started)
    got = measured(doc, ns.observable)
    doc.setdefault("diagnostics", {})["plan"] = {
        **res, "asked_method": ns.method, "run_method": method, "settings_used": fields,
        "overrides": overrides, "ignored_flags": ignored,
        "estimate": {k: c[k] for k in ("cpu_s", "error_stat", "error_sys", "error_bound")},
        "measured": got}
    from hybridshear.io.result import to_jsonable
    doc = to_jsonable(doc)
    if ns.json:
        write_result(ns.json, doc)
    if doc["status"] == "failed":
        print(f"hybridshear run: {method} failed: {doc.get('reason')}", file=sys.stderr)
        return 1
    cpu = (doc.get("cost") or {}).get("cpu_s")
    line = f"{method}: {ns.observable} = "
    if got["value"] is None:
        line += "n/a" + (f" ({got['note']})" if got.get("note") else "")
    else:
        line += f"{got['value']:.6g}"
        if got["standard_error"] is not None:
            line += (f" ± {got['standard_error']:.3g} (relative {got['relative_standard_error']:.2%}"
                     f"; planned statistical {c['error_stat']:.2%})"
                     if got.get("relative_standard_error") is not None else "")
        line += f", planned systematic {c['error_sys']:.2%}"
    if isinstance(cpu, (int, float)):
        line += f"; CPU {cpu:.3g} s (estimated {c['cpu_s']:.3g} s)"
    print(line)
    print(verdict_line(doc))
    warn(doc, "hybridshear run")
    if ns.json:
        print(f"wrote {ns.json}")
    return 0
