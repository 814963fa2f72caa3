"""``hybridshear sweep`` (a grid of state points on Dask into a store) and ``hybridshear table``."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hybridshear.scene import allowed_range
from hybridshear.progress import add_progress_flags
from hybridshear.sweep.grid import METHODS, all_fields, grid, parse_list, read_spec


def _input_error(msg: str) -> Exception:
    from hybridshear.errors import InputError
    return InputError(msg)


def _nonneg_int(name: str):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = -1
        if v < 0:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is invalid: allowed an integer >= 0")
        return v
    return conv


def _positive(name: str, kind=float):
    def conv(text: str):
        try:
            v = kind(text)
        except ValueError:
            v = 0
        if not v > 0:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is invalid: allowed a number > 0")
        return v
    return conv


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", nargs="?", metavar="SPEC.toml",
                   help="sweep spec (method, store, [scene] with lists as grid axes); flags override")
    p.add_argument("--method", choices=METHODS, default=None, help="engine (default edmd)")
    p.add_argument("--store", metavar="DIR", help="result store: DIR/<hash>.json per point")
    for f in all_fields():
        p.add_argument("--" + f.name.replace("_", "-"), dest="grid_" + f.name, default=None,
                       metavar="LIST",
                       help=f"{f.metadata['help']}: a,b,c or start:stop:step ({allowed_range(f)})")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (default: a LocalCluster)")
    p.add_argument("--workers", type=_positive("workers", int), metavar="N",
                   help="LocalCluster workers (default one per core)")
    p.add_argument("--retry-failed", action="store_true", help="recompute points stored as failed")
    p.add_argument("--checkpoint-every", type=_positive("checkpoint_every"), metavar="C",
                   help="EDMD checkpoint interval, collisions per particle (default produce/10)")
    p.add_argument("--overlap-tolerance", type=_nonneg_int("overlap_tolerance"), default=None,
                   metavar="K", help="EDMD points with more than K overlapping collisions are "
                   "stored as failed (default 0, as Kumaran 2009)")
    p.add_argument("--keep-checkpoints", action="store_true", help="keep DIR/<hash>.ck when done")
    p.add_argument("--dry-run", action="store_true", help="list the points and their state only")
    add_progress_flags(p)


def scenes_from_args(ns) -> tuple[str, str, list, dict]:
    """(method, store, scenes, options) from a namespace of :func:`add_sweep_arguments`."""
    if ns.spec:  # (a folder was "SPEC: Is a directory", exit 1)
        from hybridshear.io.paths import check_paths
        check_paths(inputs={"SPEC": ns.spec})
    spec = read_spec(ns.spec) if ns.spec else {"method": "edmd", "store": None, "fixed": {},
                                                 "axes": {}, "options": {}}
    method = ns.method or spec["method"]
    fixed, axes = dict(spec["fixed"]), dict(spec["axes"])
    for f in all_fields():
        text = getattr(ns, "grid_" + f.name)
        if text is None:
            continue
        vals = parse_list(f.name, text)
        fixed.pop(f.name, None)
        axes.pop(f.name, None)
        if len(vals) == 1:
            fixed[f.name] = vals[0]
        else:
            axes[f.name] = vals
    store = ns.store or spec["store"]
    if not store:
        raise _input_error("store is missing: give --store DIR (or store = \"DIR\" in the spec)")
    scenes = grid(method, fixed, axes)
    opts = dict(spec["options"])
    known = {"workers", "scheduler", "retry_failed", "checkpoint_every", "overlap_tolerance",
             "keep_checkpoints"}
    bad = sorted(set(opts) - known)
    if bad:
        raise _input_error(f"sweep spec: unknown [sweep] option {bad[0]!r}: allowed "
                           + ", ".join(sorted(known)))
    return method, store, scenes, opts


def cmd_sweep(ns) -> int:
    from hybridshear.sweep.store import Store, scene_hash
    method, store, scenes, opts = scenes_from_args(ns)
    if ns.dry_run:
        from hybridshear.planner.model import scene_cpu_estimate
        if Path(store).exists() and not Path(store).is_dir():  # (only read: may be read-only)
            raise _input_error(f"store {store}: is a file; allowed a folder")
        st = Store(store)
        total, unknown, todo = 0.0, 0, 0
        for sc in scenes:
            d = sc.to_dict()
            key = scene_hash(d)
            state = st.status(key)
            cpu = scene_cpu_estimate(d)
            if state not in ("ok", "warning", "failed"):
                todo += 1
                total += cpu or 0.0
                unknown += cpu is None
            est = f"~{cpu:8.3g} CPU s" if cpu is not None else "   ? CPU s  "
            print(f"{key}  {state:8s}  {est}  " + "  ".join(
                f"{k}={v}" for k, v in d.items() if k != "method"))
        print(f"{len(scenes)} points ({method}), {todo} to compute: about {total:.3g} CPU s by the "
              "planner's cost model" + (f" ({unknown} without an estimate)" if unknown else ""))
        return 0
    from hybridshear.io.paths import check_paths
    check_paths(dirs={"store": store})
    from hybridshear.sweep.runner import run_sweep
    tol = ns.overlap_tolerance if ns.overlap_tolerance is not None else opts.get(
        "overlap_tolerance", 0)
    rep = run_sweep(scenes, store, scheduler=ns.scheduler or opts.get("scheduler"),
                    n_workers=ns.workers or opts.get("workers"),
                    retry_failed=ns.retry_failed or bool(opts.get("retry_failed", False)),
                    checkpoint_every=ns.checkpoint_every or opts.get("checkpoint_every"),
                    overlap_tolerance=tol,
                    keep_checkpoints=ns.keep_checkpoints or bool(opts.get("keep_checkpoints")),
                    progress=ns.progress)
    print(rep.line())
    for b, dest in rep.quarantined:
        print(f"  moved aside {b.line()} -> {dest}", file=sys.stderr)
    for s in rep.summaries:
        if s["outcome"] in ("failed", "warning"):
            print(f"  {s['outcome']} {s['key']}: {s['reason']}")
    return 0 if rep.failed == 0 else 1


def cmd_table(ns) -> int:
    from hybridshear.sweep.table import skipped_lines, write_csv
    root = Path(ns.store)
    if not root.is_dir():
        raise _input_error(f"store {root}: not a directory")
    from hybridshear.io.paths import check_paths
    check_paths({"--out": ns.out}, text=("--out",), stdout=("--out",))
    skipped: list = []
    text = write_csv(root, None if ns.out == "-" else ns.out, skipped)
    for line in skipped_lines(skipped):
        print(f"hybridshear table: {line}", file=sys.stderr)
    if ns.out in (None, "-"):
        sys.stdout.write(text)
    else:
        print(f"wrote {ns.out} ({text.count(chr(10)) - 1} rows)", file=sys.stderr)
    import csv
    from collections import Counter
    n = Counter(r["status"] for r in csv.DictReader(text.splitlines()))
    if n.get("warning") or n.get("failed"):
        print(f"hybridshear table: {n.get('ok', 0)} ok, {n.get('warning', 0)} with warnings "
              f"(failed_checks column), {n.get('failed', 0)} failed", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("sweep", help="a grid of state points on Dask into a resumable store",
                       description="The grid is the product of the comma-separated lists "
                       "(or start:stop:step ranges). Finished points are skipped, interrupted "
                       "EDMD points resume from DIR/<hash>.ck, failed points are kept as failed "
                       "unless --retry-failed.")
    add_sweep_arguments(p)
    p.set_defaults(func=cmd_sweep)
    t = sub.add_parser("table", help="collect a sweep store into CSV")
    t.add_argument("store", metavar="DIR", help="the store directory")
    t.add_argument("-o", "--out", metavar="CSV", help="write here (default stdout)")
    t.set_defaults(func=cmd_table)
