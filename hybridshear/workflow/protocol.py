"""A workflow as a protocol: its points, how one point runs, how it is analysed, what is written.

:func:`run_points` is the loop every point-by-point workflow shares: run each point (resumable:
the runner skips finished points), analyse it (the analysis may be cached), and count the CPU
time of both; the workflow then draws its figures and writes its tables from the analyses.
Workflows whose points are plain scenes declare them as scenes, run them into the sweep store
``OUT/store`` (:func:`run_in_store` one by one in this process, or
:func:`hybridshear.sweep.run_sweep` on Dask) and read them back from its
:class:`hybridshear.sweep.Store` (:func:`stored`); :func:`workflow_arguments` is the command line
they share (``OUT``, ``--quick``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterable

from hybridshear.io.result import cpu_seconds
from hybridshear.sweep.point import run_point
from hybridshear.sweep.store import Store, scene_hash


def workflow_arguments(doc: str, argv: list[str] | None, quick_help: str, *,
                       configure: Callable[[argparse.ArgumentParser], None] | None = None,
                       out_default: Path | None = None) -> tuple[argparse.Namespace, Store]:
    """Parse a store-backed workflow's command line: ``OUT`` (created) and ``--quick``.

    Parameters
    ----------
    doc : str
        The workflow's docstring (its first line is the description).
    argv : list of str or None
        The arguments (None: ``sys.argv``).
    quick_help : str
        Help of ``--quick``.
    configure : callable, optional
        Adds the workflow's own flags to the parser.
    out_default : path, optional
        Makes ``OUT`` optional with this default.

    Returns
    -------
    args : argparse.Namespace
    store : Store
        The sweep store ``OUT/store``.
    """
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    if out_default is None:
        ap.add_argument("out", type=Path, help="output folder (the store is OUT/store)")
    else:
        ap.add_argument("out", type=Path, nargs="?", default=out_default,
                        help="output folder (the store is OUT/store)")
    ap.add_argument("--quick", action="store_true", help=quick_help)
    if configure is not None:
        configure(ap)
    args = ap.parse_args(argv)
    try:
        out_folder(args.out)
    except ValueError as exc:
        ap.exit(2, f"{exc}\n")
    return args, Store(args.out / "store")


def out_folder(path: Path) -> Path:
    """Make a workflow's output folder ``OUT`` (with its parents), or refuse it in one line.

    Raises
    ------
    ValueError
        ``path`` is a file, lies under a file, or its nearest existing folder cannot be written
        (before, ``mkdir`` failed with a traceback, or the run failed when it first wrote).
    """
    from hybridshear.errors import InputError
    from hybridshear.io.paths import check_paths
    try:
        check_paths(dirs={"OUT": path})
    except InputError as exc:
        raise ValueError(str(exc)) from None
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def deadline(text: str | None, *, next_day: bool = True) -> float | None:
    """The clock time of a workflow's ``--until HH:MM`` (start no new point after it).

    Parameters
    ----------
    text : str or None
        ``HH:MM``, a local time of day; None or empty: no deadline.
    next_day : bool
        A time already past today means that time tomorrow (else it lies in the past, and the
        workflow starts nothing).

    Returns
    -------
    float or None
        Seconds since the epoch.

    Raises
    ------
    ValueError
        ``text`` is not a time of day ``HH:MM``.
    """
    import datetime as dt

    if not text:
        return None
    try:
        h, m = (int(x) for x in text.split(":"))
        now = dt.datetime.now()
        when = now.replace(hour=h, minute=m, second=0, microsecond=0)
    except ValueError:
        raise ValueError(f"--until {text!r} is invalid: allowed HH:MM (00:00 to 23:59)") from None
    if next_day and when < now:
        when += dt.timedelta(days=1)
    return when.timestamp()


def run_in_store(store: Store, scene, *, overlap_tolerance: int | None = 0
                 ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Compute one scene into ``store`` in this process unless it is there already.

    A thin wrapper of :func:`hybridshear.sweep.point.run_point` (the sweep's point runner: locked,
    a finished or failed point is not run again, an interrupted EDMD point resumes).

    Returns
    -------
    summary : dict
        The point runner's summary (``outcome`` ``ok``/``warning``/``failed`` or ``done…``).
    doc : dict
        The point's result document.
    """
    d = scene.to_dict()
    summary = run_point(scene.method, d, str(store.root), overlap_tolerance=overlap_tolerance)
    doc = store.read(scene_hash(d))
    if doc is None:
        raise RuntimeError(f"point {scene_hash(d)} of {store.root} has no usable document "
                           f"after its run ({summary['outcome']})")
    return summary, doc


def adopt(store: Store, scene, path: Path) -> bool:
    """Move a workflow's cached document of before the store (``path``) into ``store`` as the
    document of ``scene``; True if it moved.

    The document's scene (without the keys its method derives,
    :func:`hybridshear.methods.point_scene`) must be exactly ``scene``, else
    :class:`ValueError` names the file and nothing moves.  When the store has the point already,
    the old file is only removed.
    """
    import json

    from hybridshear.methods import point_scene
    path = Path(path)
    if not path.exists():
        return False
    doc = json.loads(path.read_text())
    want = scene.to_dict()
    if point_scene(doc.get("scene", {})) != want:
        raise ValueError(f"{path}: its scene is not the one the workflow declares for it "
                         "(not moved into the store)")
    key = scene_hash(want)
    if store.read(key) is None:
        store.write(key, doc)
    path.unlink()
    for d in (path.parent, path.parent.parent):  # the emptied cache folders
        if d.is_dir() and not any(d.iterdir()):
            d.rmdir()
    return True


def stored(store: Store, scene) -> dict[str, Any] | None:
    """The result document of ``scene`` in ``store`` (None when it has not been run)."""
    return store.read(scene_hash(scene.to_dict()))


def run_points(points: Iterable[Any], run: Callable[[Any], Any] | None,
               analyse: Callable[[Any], dict | None], *, desc: str = "points",
               progress: bool = True) -> tuple[dict[str, dict], dict[str, float]]:
    """Run (unless ``run`` is None) and analyse every point, in order.

    Parameters
    ----------
    points : iterable
        The points; each has a ``name`` (the key of its analysis).
    run, analyse : callable
        ``run(point)`` computes (or skips) the point; ``analyse(point)`` returns its analysis
        dict, or None when the point has nothing to analyse (not run yet).

    Returns
    -------
    analyses : dict
        name → analysis of every point that has one.
    runtime : dict
        ``cpu_run``, ``cpu_analysis`` (CPU seconds of this call) and ``wall``.
    """
    from tqdm import tqdm

    runtime = {"cpu_run": 0.0, "cpu_analysis": 0.0}
    t0 = time.time()
    out: dict[str, dict] = {}
    bar = tqdm(list(points), desc=desc, unit="pt", file=sys.stderr, disable=not progress)
    for p in bar:
        bar.set_postfix_str(p.name)
        if run is not None:
            c0 = cpu_seconds()
            run(p)
            runtime["cpu_run"] += cpu_seconds() - c0
        c0 = cpu_seconds()
        a = analyse(p)
        runtime["cpu_analysis"] += cpu_seconds() - c0
        if a is not None:
            out[p.name] = a
    bar.close()
    runtime["wall"] = time.time() - t0
    return out, runtime
