"""``hybridshear plan``: the cheapest method and settings that meet a tolerance (see ``plan.py``)."""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from hybridshear.errors import InputError
from hybridshear.planner.model import (DOCUMENT_NAME, fit_model, format_answer, load_model,
                                       plan_with_model,
                                       observable_key, plan)


def _float(name: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name}={text!r} is invalid: allowed a finite number")
        return v
    return conv


def _observable(text: str) -> str:
    """--observable: a result-document name (or the short p, eta) → the model's key."""
    try:
        return observable_key(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_question_flags(p: argparse.ArgumentParser) -> None:
    """The planner's question, shared by ``plan`` and ``run``: the state point (--phi, --e-n,
    --e-t), the observable and the tolerance."""
    p.add_argument("--phi", type=_float("phi"), required=True, help="packing fraction")
    p.add_argument("--e-n", dest="e_n", type=_float("e_n"), required=True,
                   help="normal coefficient of restitution")
    p.add_argument("--e-t", dest="e_t", type=_float("e_t"), default=-1.0,
                   help="tangential restitution (-1 = smooth, the default)")
    p.add_argument("--observable", type=_observable, required=True,
                   metavar="|".join(DOCUMENT_NAME.values()),
                   help="the quantity whose error --tolerance bounds")
    p.add_argument("--tolerance", type=_float("tolerance"), default=0.01,
                   help="relative error wanted (default 0.01)")


def register(subparsers) -> None:
    p = subparsers.add_parser("plan", help="cheapest method and settings meeting a tolerance")
    add_question_flags(p)
    p.add_argument("--json", action="store_true", help="print the hybridshear.plan/1 document")
    p.add_argument("--model", metavar="PATH", help="model file (default: the shipped one)")
    p.add_argument("--refit", metavar="CSV", help="fit the model from a speed_accuracy CSV")
    p.add_argument("--crosscheck", metavar="CSV", help="with --refit: crosscheck.csv as well")
    p.add_argument("--rough", metavar="CSV",
                   help="with --refit: rough/smooth EDMD cost and noise ratios (tools/plan_data.py)")
    p.add_argument("--diffusion", metavar="CSV",
                   help="with --refit: EDMD noise of D from sheared runs (tools/plan_data.py)")
    p.add_argument("--write-model", metavar="PATH", help="with --refit: save the fitted model")
    p.set_defaults(func=main)


def main(ns: argparse.Namespace) -> int:
    for name in ("refit", "crosscheck", "rough", "diffusion", "model"):
        path = getattr(ns, name)
        if path and not Path(path).is_file():
            raise InputError(f"--{name}={path!r} is invalid: allowed an existing file")
    if (ns.crosscheck or ns.rough or ns.diffusion or ns.write_model) and not ns.refit:
        raise InputError("--crosscheck/--rough/--diffusion/--write-model are invalid without "
                         "--refit CSV")
    from hybridshear.io.paths import check_paths
    # (the model replaced an input CSV named by --write-model; '-' made a file named '-')
    check_paths({"--write-model": ns.write_model}, text=("--write-model",),
                inputs={f"--{k}": getattr(ns, k) for k in ("refit", "crosscheck", "rough",
                                                            "diffusion")})
    if ns.refit:
        try:
            model = fit_model(ns.refit, ns.crosscheck, ns.rough, ns.diffusion)
        except (KeyError, ValueError, IndexError) as exc:
            raise InputError(f"--refit={ns.refit!r} is invalid: not a speed_accuracy CSV "
                             f"({type(exc).__name__}: {exc})") from None
        if ns.write_model:
            from hybridshear.io.atomic import write_text_atomic
            write_text_atomic(ns.write_model, json.dumps(model, indent=1) + "\n")
    else:
        try:
            model = load_model(ns.model)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise InputError(f"--model={ns.model!r} is invalid: not a JSON model") from None
    res = plan_with_model(ns.model, model, ns.phi, ns.e_n, ns.observable, ns.tolerance,
                          e_t=ns.e_t)
    if ns.json:
        json.dump(res, sys.stdout, indent=1, ensure_ascii=False)
        sys.stdout.write("\n")
    else:
        print(format_answer(res))
    return 0
