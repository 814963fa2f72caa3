"""``hybridshear edmd`` and ``hybridshear demo``."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from hybridshear.checks import warn
from hybridshear.edmd.scene import EDMDScene
from hybridshear.io.result import write_result
from hybridshear.progress import add_progress_flags
from hybridshear.scene import Scene, SceneError

#: the embedded default scene of ``hybridshear demo`` (Kumaran 2009's reference state, shorter run)
DEMO_SCENE = dict(phi=0.5, e_n=0.9, e_t=-1.0, n_particles=500, shear_rate=1.0, seed=1,
                  equilibrate=2000.0, produce=4000.0, n_blocks=20)


def summary(doc: dict[str, Any]) -> str:
    """The terminal summary of a result document (:meth:`~hybridshear.io.result.Result.summary`,
    the same format for every method)."""
    from hybridshear.io.result import Result
    return Result.from_dict(doc, validate=False).summary()


def _positive(name: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is invalid: allowed a number > 0")
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name}={text!r} is invalid: allowed a number > 0")
        return v
    return conv


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    EDMDScene.add_arguments(p)
    p.add_argument("--json", metavar="PATH", help="write the result document here")
    p.add_argument("--h5md", metavar="PATH",
                   help="write an H5MD trajectory here (name it *.h5md for MDAnalysis to "
                        "recognise it without format=\"H5MD\")")
    p.add_argument("--frame-every", type=_positive("frame_every"), metavar="STRAIN",
                   help="H5MD frame interval in strain units (time units if shear_rate = 0)")
    p.add_argument("--checkpoint", metavar="PATH", help="write checkpoints here (atomically)")
    p.add_argument("--checkpoint-every", type=_positive("checkpoint_every"), metavar="C",
                   help="checkpoint interval in collisions per particle (default produce/10)")
    p.add_argument("--resume", metavar="PATH", help="continue the run saved in this checkpoint")
    p.add_argument("--start-h5md", metavar="PATH", help="start from a frame of this H5MD file")
    p.add_argument("--start-frame", type=int, default=-1, metavar="K",
                   help="frame of --start-h5md to start from (default: the last)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --h5md file of another scene")
    add_progress_flags(p)


def _same_path(a: str | Path, b: str | Path) -> bool:
    return Path(a).expanduser().resolve() == Path(b).expanduser().resolve()


def _resume_outputs(ns: argparse.Namespace, sim) -> dict[str, Any]:
    """The outputs of a resumed run: those the checkpoint remembers, unless a flag asks for
    something that can be honoured (another JSON path or checkpoint interval); a flag that
    cannot (another H5MD file or frame interval) is refused in one line."""
    ck = ns.resume
    saved = sim.saved_outputs
    if saved is None:  # a checkpoint of an earlier version: it did not remember its outputs
        if sim.frames_written > 0 and not ns.h5md:
            raise SceneError(f"checkpoint {ck}: written by an earlier version that did not "
                             f"remember its H5MD trajectory ({sim.frames_written} frames "
                             "written); give --h5md and --frame-every of that run")
        return {"h5md": ns.h5md, "frame_every": ns.frame_every, "json": ns.json,
                "checkpoint_every": ns.checkpoint_every}
    h5, fe = saved.get("h5md"), saved.get("frame_every")
    if ns.h5md and not h5:
        raise SceneError(f"--h5md {ns.h5md} is invalid with --resume {ck}: that run writes no "
                         "trajectory (a trajectory starts with its run); allowed no --h5md")
    if ns.h5md and not _same_path(ns.h5md, h5):
        raise SceneError(f"--h5md {ns.h5md} is invalid with --resume {ck}: the run continues "
                         f"its trajectory {h5}; allowed that path (or no --h5md)")
    if ns.frame_every is not None and h5 and ns.frame_every != fe:
        raise SceneError(f"frame_every={ns.frame_every:g} is invalid with --resume {ck}: the "
                         f"trajectory {h5} has frames every {fe:g}; allowed {fe:g} (or no "
                         "--frame-every)")
    if ns.frame_every is not None and not h5:
        raise SceneError(f"frame_every={ns.frame_every:g} is invalid with --resume {ck}: that "
                         "run writes no trajectory; allowed no --frame-every")
    return {"h5md": h5, "frame_every": fe, "json": ns.json or saved.get("json"),
            "checkpoint_every": ns.checkpoint_every or saved.get("checkpoint_every")}


def build_from_args(ns: argparse.Namespace):
    """The simulation and its outputs from parsed flags (fresh, from an H5MD frame, or resumed
    from a checkpoint); refuses what cannot be honoured before any work."""
    from hybridshear.edmd.simulation import Simulation, steady_state_problem
    from hybridshear.io.checkpoint import load_checkpoint
    if ns.h5md and not ns.frame_every and not ns.resume:
        raise SceneError("frame_every is invalid: allowed a positive strain interval with --h5md")
    if ns.resume:
        if getattr(ns, "drive", None) not in (None, "none"):
            raise SceneError(f"drive={ns.drive!r} is invalid with --resume: allowed only a "
                             "fresh driven run (driven runs write no checkpoints)")
        if getattr(ns, "scene_file", None):
            raise SceneError(f"--scene {ns.scene_file} is invalid with --resume {ns.resume}: the "
                             "scene is in the checkpoint; allowed flags for the run lengths and "
                             "the collapse guard (--produce, --equilibrate, --n-blocks, "
                             "--collapse-guard, --tc-time, --v0)")
        if ns.start_h5md:
            raise SceneError(f"--start-h5md is invalid with --resume {ns.resume}: the state is "
                             "in the checkpoint; allowed one of them")
        header, _ = load_checkpoint(ns.resume, "edmd")
        if not isinstance(header.get("scene"), dict):
            raise SceneError(f"checkpoint {ns.resume}: its header has no scene")
        try:
            Scene.from_dict(header["scene"])
        except SceneError as exc:
            raise SceneError(f"checkpoint {ns.resume}: its scene is invalid ({exc})") from None
        base = dict(header["scene"])
        base.pop("method", None)
        for k in Scene.field_names():
            v = getattr(ns, k, None)
            if v is not None:
                base[k] = v
        sim = Simulation.from_checkpoint(ns.resume, Scene(**base))
        out = _resume_outputs(ns, sim)
        out["checkpoint"] = ns.checkpoint or ns.resume
        # the outputs the checkpoint remembers collide with new ones too (--checkpoint or --json
        # on the trajectory replaced it): refused before any work
        from hybridshear.io.paths import check_paths
        check_paths({"--json": out["json"], "the trajectory of --resume": out["h5md"],
                     "--checkpoint": out["checkpoint"]}, text=("--json",), stdout=("--json",),
                    inputs={"--resume": ns.resume}, same_ok=[("--checkpoint", "--resume")])
    else:
        scene = EDMDScene.from_args(ns)
        problem = steady_state_problem(scene)
        if problem:  # before building the state
            raise SceneError(problem)
        if ns.start_h5md:
            sim = Simulation.from_h5md(scene, ns.start_h5md, ns.start_frame)
        else:
            sim = Simulation(scene)
        out = {"h5md": ns.h5md, "frame_every": ns.frame_every, "json": ns.json,
               "checkpoint_every": ns.checkpoint_every, "checkpoint": ns.checkpoint}
    for k in ("h5md", "json"):
        if out.get(k) and out[k] != "-":  # "-": stdout
            out[k] = str(Path(out[k]).expanduser().resolve())
    if out.get("json"):
        sim.outputs["json"] = out["json"]
    return sim, out


def run_from_args(ns: argparse.Namespace) -> dict[str, Any]:
    """Build (or resume) a simulation from parsed flags and run it; return the result document."""
    sim, out = build_from_args(ns)
    return _run(sim, out, ns)


def _run(sim, out: dict[str, Any], ns: argparse.Namespace) -> dict[str, Any]:
    if sim.frames_written == 0:  # a fresh trajectory: do not overwrite another scene's
        from hybridshear.io.paths import check_h5md_target
        check_h5md_target(out["h5md"], sim.scene.to_dict(), overwrite=getattr(ns, "overwrite", False))
    return sim.run(checkpoint=out["checkpoint"], checkpoint_every=out["checkpoint_every"],
                   h5md=out["h5md"], frame_every=out["frame_every"],
                   progress=ns.progress)


def _check_folders(ns: argparse.Namespace) -> None:
    """Refuse output paths that cannot be written before running, not after."""
    from hybridshear.io.paths import check_paths
    check_paths({"--json": ns.json, "--h5md": ns.h5md, "--checkpoint": ns.checkpoint},
                text=("--json",), stdout=("--json",),
                inputs={"--resume": ns.resume, "--start-h5md": ns.start_h5md},
                same_ok=[("--checkpoint", "--resume")])


def _interrupted(exc: KeyboardInterrupt, sim, out: dict[str, Any] | None) -> int:
    """One line on stderr for an interrupted run; the exit code 128 + signal number."""
    import signal
    import sys
    signum = getattr(exc, "signum", signal.SIGINT)
    name = signal.Signals(signum).name
    where = f" at {2 * sim.collisions / sim.scene.n_particles:.6g} collisions per particle" \
        if sim is not None else ""
    ck = (out or {}).get("checkpoint")
    kept = (f"; checkpoint {ck} kept (continue with --resume {ck})" if ck and Path(ck).exists()
            else "; no checkpoint written")
    print(f"hybridshear edmd: interrupted by {name}{where}{kept}", file=sys.stderr)
    return 128 + int(signum)


def _edmd(ns: argparse.Namespace) -> int:
    from hybridshear.edmd.operations import interrupt_signals
    _check_folders(ns)
    sim = out = None
    with interrupt_signals():
        try:
            sim, out = build_from_args(ns)
            doc = _run(sim, out, ns)
            if out.get("json"):
                write_result(out["json"], doc)
        except KeyboardInterrupt as exc:
            return _interrupted(exc, sim, out)
    print(summary(doc))
    warn(doc, "hybridshear edmd")
    return 0 if doc["status"] != "failed" else 1


def _demo(ns: argparse.Namespace) -> int:
    from hybridshear.edmd.simulation import Simulation
    out = Path(ns.out)
    from hybridshear.io.paths import check_paths
    check_paths(dirs={"--out": out})  # (a file there was 'File exists', exit 1)
    out.mkdir(parents=True, exist_ok=True)
    scene = Scene(**DEMO_SCENE)
    print(f"hybridshear demo: event-driven MD, phi={scene.phi}, e_n={scene.e_n}, smooth, "
          f"N={scene.n_particles}, {scene.equilibrate:g} + {scene.produce:g} collisions/particle")
    sim = Simulation(scene)
    doc = sim.run(progress=None)
    write_result(out / "result.json", doc)
    plot_profiles(doc, out / "profiles.png")
    print(summary(doc))
    print(f"wrote {out / 'result.json'} and {out / 'profiles.png'}")
    warn(doc, "hybridshear demo")
    return 0 if doc["status"] != "failed" else 1


def plot_profiles(doc: dict[str, Any], path: Path) -> None:
    """PNG of the u_x, n and T profiles across the gradient direction (y vertical)."""
    import matplotlib
    matplotlib.use("Agg")
    from hybridshear.analysis.plotting import save
    from hybridshear.analysis.profiles import Profiles
    axs = Profiles.from_result(doc).plot()
    save(axs[0].figure, path, dpi=110)


def register(sub) -> None:
    p = sub.add_parser("edmd", help="event-driven MD of sheared inelastic hard spheres")
    add_run_arguments(p)
    p.set_defaults(func=_edmd)
    d = sub.add_parser("demo", help="the main job: φ=0.5, e_n=0.9 smooth spheres, N=500")
    d.add_argument("--out", default="hybridshear-demo", help="output folder")
    d.set_defaults(func=_demo)
