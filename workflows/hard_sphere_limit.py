"""The soft → hard sphere limit: LAMMPS stiffness ladder against event-driven hard spheres.

T, p, −P_xy, ν and the mean coordination number Z against the contact stiffness k, with the EDMD
value drawn as the k → ∞ point beside the linear-in-t_c extrapolation of the stiffest rungs; and the
cost per unit strain against k beside EDMD's (one half of the speed–accuracy chart).

    python workflows/hard_sphere_limit.py --ladder DIR [--reference EDMD.json] [--out DIR]
    python workflows/hard_sphere_limit.py --run --phi 0.5 --e-n 0.9 --n-particles 4000 \
        --stiffness 1e4,1e5,1e6,1e7 --ladder DIR [--edmd]

``DIR`` holds the rung result documents ``lammps_k*.json`` (as written by ``hybridshear ladder``);
every document found there with the same φ, e_n, e_t and N is used.  Writes ``hard_sphere_limit.png``,
``hard_sphere_limit.md`` (the ladder table) and ``ladder.json`` to ``--out``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hybridshear.io.result import read_result
from hybridshear.lammps import ladder as L
from hybridshear.workflow.protocol import out_folder

PANELS = (("T", "T / (γ̇d)²"), ("pressure", "p / (mγ̇²/d)"), ("shear_stress", "−P_xy / (mγ̇²/d)"),
          ("nu", "ν (contact starts / volume / time)"), ("coordination", "Z (contacts per sphere)"))


def load_rungs(ladder_dir: Path) -> list[dict]:
    docs = []
    for p in sorted(ladder_dir.glob("lammps_k*.json")):
        try:
            docs.append(read_result(p))
        except ValueError as exc:
            print(f"skipping {p}: {exc}", file=sys.stderr)
    if not docs:
        raise SystemExit(f"no lammps_k*.json result documents in {ladder_dir}: run "
                         f"`hybridshear ladder --out {ladder_dir}` or this script with --run")
    key = ("phi", "e_n", "e_t", "n_particles")
    first = docs[0]["scene"]
    same = [d for d in docs if all(d["scene"].get(k) == first.get(k) for k in key)]
    # one document per stiffness: the longest production run
    best: dict[float, dict] = {}
    for d in same:
        k = d["scene"]["stiffness"]
        if d["status"] == "ok" and (k not in best or d["scene"]["produce_strain"]
                                    > best[k]["scene"]["produce_strain"]):
            best[k] = d
    return [best[k] for k in sorted(best)]


def plot(rep: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rep["rows"] if r["status"] == "ok"]
    ks = np.array([r["k"] for r in rows])
    k_inf = ks.max() * 10 ** 1.2          # where the k → ∞ points are drawn
    ref = rep.get("reference") or {}
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    for ax, (key, label) in zip(axes.flat, PANELS):
        y = np.array([r[key] for r in rows], dtype=float)
        e = np.array([r[key + "_err"] or 0.0 for r in rows], dtype=float)
        ax.errorbar(ks, y, yerr=e, fmt="o-", color="C0", capsize=3, label="LAMMPS")
        f = rep["fits"].get(key)
        if f is not None:
            ax.errorbar([k_inf * 0.8], [f["intercept"]], yerr=[f["intercept_err"]], fmt="s",
                        color="C0", mfc="white", capsize=3, label="fit → k = ∞")
        if ref.get(key) is not None:
            ax.errorbar([k_inf], [ref[key]], yerr=[ref.get(key + "_err") or 0.0], fmt="*",
                        ms=12, color="C3", capsize=3, label="EDMD (k = ∞)")
            ax.axhspan(ref[key] * (1 - L.TOLERANCE), ref[key] * (1 + L.TOLERANCE), color="C3",
                       alpha=0.12, lw=0)
        elif key == "coordination":
            ax.plot([k_inf], [0.0], "*", ms=12, color="C3", label="hard spheres")
        ax.set_xscale("log")
        ax.set_xlabel("stiffness k_n / (mγ̇²)")
        ax.set_ylabel(label)
        ticks = list(ks) + [k_inf]
        ax.set_xticks(ticks, [f"1e{np.log10(k):.0f}" for k in ks] + ["∞"])
        ax.minorticks_off()
    axes.flat[0].legend(fontsize=8)
    ax = axes.flat[5]
    c = np.array([r["cpu_s_per_strain"] or np.nan for r in rows], dtype=float)
    cd = np.array([r["cpu_s_per_strain_dynamics"] or np.nan for r in rows], dtype=float)
    ax.loglog(ks, c, "o-", color="C0", label="LAMMPS (with every-step sampling)")
    ax.loglog(ks, cd, "o--", color="C2", label="LAMMPS dynamics only")
    if ref.get("cpu_s_per_strain"):
        ax.axhline(ref["cpu_s_per_strain"], color="C3", ls=":", label="EDMD")
    ax.set_xlabel("stiffness k_n / (mγ̇²)")
    ax.set_ylabel("CPU s per unit strain")
    ax.legend(fontsize=8)
    sc = rep["scene"]
    fig.suptitle(f"soft → hard spheres: φ = {sc.get('phi')}, e_n = {sc.get('e_n')}, "
                 f"e_t = {sc.get('e_t')}, N = {sc.get('n_particles')} "
                 f"(shaded: EDMD ± {100 * L.TOLERANCE:.0f} %)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ladder", required=True, type=Path, help="directory of lammps_k*.json")
    ap.add_argument("--reference", type=Path, default=None, help="EDMD result document")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default --ladder)")
    ap.add_argument("--fit-points", type=int, default=3)
    ap.add_argument("--run", action="store_true", help="run (or resume) the ladder first")
    ap.add_argument("--edmd", action="store_true", help="with --run: run the EDMD reference too")
    ap.add_argument("--phi", type=float, default=0.5)
    ap.add_argument("--e-n", type=float, default=0.9)
    ap.add_argument("--e-t", type=float, default=-1.0)
    ap.add_argument("--n-particles", type=int, default=4000)
    ap.add_argument("--stiffness", default="1e4,1e5,1e6,1e7")
    ap.add_argument("--equilibrate-strain", type=float, default=5.0)
    ap.add_argument("--produce-strain", type=float, default=20.0)
    ns = ap.parse_args(argv)
    out = ns.out or ns.ladder
    try:
        out_folder(out)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    if ns.run:
        from hybridshear.cli import main as cli
        args = ["ladder", "--phi", str(ns.phi), "--e-n", str(ns.e_n), "--e-t", str(ns.e_t),
                "--n-particles", str(ns.n_particles), "--stiffness", ns.stiffness,
                "--equilibrate-strain", str(ns.equilibrate_strain),
                "--produce-strain", str(ns.produce_strain), "--out", str(ns.ladder)]
        if ns.edmd:
            args.append("--edmd")
        elif ns.reference:
            args += ["--reference", str(ns.reference)]
        cli(args)
    docs = load_rungs(ns.ladder)
    ref = None
    if ns.reference:
        ref = read_result(ns.reference)
    elif (ns.ladder / "edmd.json").exists():
        ref = read_result(ns.ladder / "edmd.json")
    rep = L.analyse(docs, ref, fit_points=ns.fit_points)
    L.write_report(out / "ladder.json", rep)
    text = L.format_report(rep)
    (out / "hard_sphere_limit.md").write_text("```\n" + text + "\n```\n")
    plot(rep, out / "hard_sphere_limit.png")
    print(text)
    print(f"wrote {out / 'hard_sphere_limit.png'}, {out / 'hard_sphere_limit.md'}, "
          f"{out / 'ladder.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
