"""The figures of seed 001's dynamics (Figs 5–8, 10–14) from the analysed points of
:mod:`hybridshear.workflow.dynamics`; a missing point leaves its curve out."""
from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np

from hybridshear.workflow.dynamics import D_FAMILIES, lookup, lookup_all, pooled_vacf
from hybridshear.workflow.dynamics import family as _family

_EN_MARK = {0.95: "D", 0.8: "^", 0.6: "o", 1.0: "x", 0.9: "v"}


def _legend(ax, **kw) -> None:
    """A legend only when something was drawn (a missing point leaves an empty panel)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def fig05_sizes(A: dict[str, dict]) -> list[int]:
    """The box sizes of Fig. 5's points (the small box that orders, and N = 500)."""
    return sorted({a["point"]["n"] for a in A.values() if "fig05" in a["point"]["figs"]})


def _fig05_msd(get, A, ax) -> None:
    for n, col in zip(fig05_sizes(A) or [256, 500], ("C0", "C3", "C2")):
        a = get(0.58, 0.9, -1.0, n=n, fig="fig05")
        if a is None:
            continue
        t = np.array(a["msd"]["time"])
        seed = a["point"].get("seed")
        for k, ls in (("xx", "-"), ("yy", "--"), ("zz", ":")):
            ax.loglog(t[1:], np.array(a["msd"][k])[1:], ls, color=col,
                      label=f"N={n} ⟨Δ{k[0]}²⟩" + (f" (Q6={a['Q6']:.2f}"
                                                   + (f", seed {seed})" if seed else ")")
                                                   if k == "xx" else ""))
    tt = np.array([0.1, 10.0])
    ax.loglog(tt, 0.05 * tt, "k-", lw=0.8, label="slope 1")
    ax.set_xlabel("t γ̇")
    ax.set_ylabel("MSD / d²")
    ax.set_title("Fig. 5: smooth e_n=0.9, φ=0.58")
    _legend(ax, fontsize=7)


def _fig06_diffusion(get, A, ax) -> None:
    for e_n, ls in ((0.95, "-"), (0.6, "--")):
        rows = _family(A, e_n, -1.0)
        if not rows:
            continue
        phi = [a["point"]["phi"] for a in rows]
        for k, mk, col in (("xx", "o", "C0"), ("yy", "^", "C1"), ("zz", "D", "C2")):
            ax.errorbar(phi, [a["D"][k] for a in rows], yerr=[a["D_err"][k] for a in rows],
                        fmt=mk + ls, color=col, ms=4, capsize=2, label=f"D_{k} e_n={e_n:g}")
    ax.set_xlabel("φ")
    ax.set_ylabel("D / (γ̇ d²)")
    ax.set_title("Fig. 6: smooth spheres")
    _legend(ax, fontsize=7, ncol=2)


def _fig_dxx(get, A, ax, scaled: bool) -> None:
    """Figs 7 (D_xx/γ̇d²) and 8 (D_xx/(d√T_t), with the elastic equilibrium points)."""
    for (e_n, e_t) in D_FAMILIES:
        rows = _family(A, e_n, e_t)
        if not rows:
            continue
        phi = [a["point"]["phi"] for a in rows]
        s = [math.sqrt(a["T"]) if scaled else 1.0 for a in rows]
        ax.errorbar(phi, [a["D"]["xx"] / f for a, f in zip(rows, s)],
                    yerr=[a["D_err"]["xx"] / f for a, f in zip(rows, s)],
                    fmt=_EN_MARK[e_n] + ("-" if e_t == -1.0 else "--"), ms=4, capsize=2,
                    color={0.95: "C0", 0.8: "C1", 0.6: "C2"}[e_n],
                    label=f"{'smooth' if e_t == -1 else 'rough'} e_n={e_n:g}")
    if scaled:
        rows = _family(A, 1.0, -1.0, shear=0.0)
        rows = [a for a in rows if a["point"]["phi"] >= 0.35]
        if rows:
            ax.errorbar([a["point"]["phi"] for a in rows],
                        [a["D"]["xx"] / math.sqrt(a["T"]) for a in rows],
                        yerr=[a["D_err"]["xx"] / math.sqrt(a["T"]) for a in rows],
                        fmt="x-", color="k", ms=6, capsize=2, label="elastic, equilibrium")
    ax.set_xlabel("φ")
    ax.set_ylabel("D_xx / (d √T_t)" if scaled else "D_xx / (γ̇ d²)")
    ax.set_yscale("log" if scaled else "linear")
    ax.set_title(f"Fig. {8 if scaled else 7}")
    _legend(ax, fontsize=7)


def _fig10_fs_equilibrium(get, A, ax) -> None:
    for phi, mk in ((0.45, "o"), (0.50, "^")):
        a = get(phi, 1.0, 1.0, shear=0.0)
        if a is None:
            continue
        t = np.array(a["isf"]["time"]) * math.sqrt(a["T"])
        F = np.mean([np.array(a["isf"][nm]["re"]) for nm in ("kx1", "ky1", "kz1")], axis=0)
        k = a["isf"]["kx1"]["k"][0]
        ax.semilogy(t, np.clip(F, 1e-4, None), mk + "-", ms=3, markevery=0.05,
                    label=f"elastic φ={phi:g}, k={k:.4f} (Q6={a['Q6']:.2f})")
    a = get(0.57, 0.9, 1.0)
    if a is not None:
        t = np.array(a["isf"]["time"]) * math.sqrt(a["T"])
        for name, mk in (("ky1", "v"), ("kz1", "D")):
            k = max(a["isf"][name]["k"])
            ax.semilogy(t, np.clip(a["isf"][name]["re"], 1e-4, None), mk + "-", ms=3,
                        markevery=0.05, label=f"e_n=0.9 φ=0.57 k_{name[1]}={k:.4f}")
    ax.set_xlabel("t √T_t / d")
    ax.set_ylabel("F_s(k, t)")
    ax.set_ylim(0.2, 1.05)
    ax.set_xlim(left=0)
    ax.set_title("Fig. 10 (rough, e_t = 1)")
    _legend(ax, fontsize=7)


def _fig11_fs_flow(get, A, ax) -> None:
    a57 = get(0.57, 0.9, 1.0)
    for phi, names, styles in ((0.57, ("kx1", "kx2", "kx3"), ("-", "--", ":")),
                               (0.55, ("kx1",), ("o",)), (0.50, ("kx1",), ("^",))):
        a = get(phi, 0.9, 1.0)
        if a is None:
            continue
        for name, st in zip(names, styles):
            k = a["isf"][name]["k"][0]
            x = np.array(a["isf"]["time"]) * k
            ax.semilogy(x, np.clip(a["isf"][name]["abs"], 1e-4, None), st, ms=3,
                        markevery=3 if st in ("o", "^") else None,
                        label=f"φ={phi:g}, k_x={k:.5f}")
    if a57 is not None:
        L = a57["box"][1]
        x = np.linspace(1e-3, 5, 500)
        ax.semilogy(x, np.abs(np.sinc(x * L / 2 / math.pi)), "k-", lw=0.6,
                    label="|sinc(k_x γ̇ t L/2)| (advection)")
    ax.set_xlabel("t γ̇ k_x d")
    ax.set_ylabel("|F_s(k_x, t)|")
    ax.set_xlim(0, 5)
    ax.set_ylim(1e-3, 1.2)
    ax.set_title("Fig. 11: e_n=0.9, e_t=1")
    _legend(ax, fontsize=7)


def _fig12_fs_gradient_vorticity(get, A, ax) -> None:
    a57 = get(0.57, 0.9, 1.0)
    if a57 is not None:
        t = np.array(a57["isf"]["time"])
        for d, col in (("y", "C0"), ("z", "C3")):
            for n, ls in ((1, "-"), (2, "--"), (3, ":")):
                name = f"k{d}{n}"
                k = max(a57["isf"][name]["k"])
                ax.semilogy(t * k * k, np.clip(a57["isf"][name]["re"], 1e-4, None), ls, color=col,
                            label=f"k_{d}={k:.5f}")
            D = a57["D"][d + d]
            x = np.linspace(0, 12, 50)
            ax.semilogy(x, np.exp(-D * x), "-", color="k" if d == "y" else "0.5", lw=0.7,
                        label=f"exp(−D_{d}{d} k² t), D_{d}{d}={D:.4f} (MSD)")
    ax.set_xlabel("t γ̇ (k d)²")
    ax.set_ylabel("F_s(k, t)")
    ax.set_xlim(0, 12)
    ax.set_ylim(0.3, 1.05)
    ax.set_title("Fig. 12: e_n=0.9, e_t=1, φ=0.57")
    _legend(ax, fontsize=7)


def fig13_curve(A: dict[str, dict], phi: float, fig: str = "fig13") -> dict | None:
    """The |ψ| curve of Fig. 13 at ``phi``: the replicas of a melted start pooled
    (:func:`~hybridshear.workflow.dynamics.pooled_vacf`), else the one point feeding ``fig``;
    {t (in d/√T), iso, iso_err, label}."""
    hits = [a for a in lookup_all(A, phi, 1.0, -1.0, 500, 0.0, "fine", need="vacf", fig=fig)
            if fig in a["point"]["figs"]]
    if not hits:
        return None
    pool = pooled_vacf(hits)
    if pool is not None:
        return {**pool, "label": f"melt, {pool['windows']} windows of {pool['replicas']} runs"}
    a = hits[0]
    return {"t": np.array(a["vacf"]["time"]) * math.sqrt(a["T"]),
            "iso": np.array(a["vacf"]["iso"]), "iso_err": np.array(a["vacf"]["iso_err"]),
            "label": "FCC start" + (f", Q6={a['Q6']:.2f}" if a.get("Q6") else ""),
            "windows": len(a["vacf"].get("iso_windows", [])) or None, "replicas": 1}


def _fig13_vacf_elastic(get, A, ax) -> None:
    for phi, mk, col in ((0.2, "o", "C0"), (0.45, "^", "C1"), (0.5, "v", "C2"), (0.55, "D", "C3")):
        get(phi, 1.0, -1.0, shear=0.0, kind="fine", fig="fig13")  # for the redraw bookkeeping
        for fig, face in (("fig13", col), ("fig13_fcc", "none")):
            c = fig13_curve(A, phi, fig)
            if c is None:
                continue
            t, psi, err = c["t"], np.abs(c["iso"]), c["iso_err"]
            ok = psi > 2 * err  # above the noise
            ax.loglog(t[1:][ok[1:]], psi[1:][ok[1:]], mk, ms=2.5 if fig == "fig13" else 3,
                      color=col, mfc=face, mew=0.6,
                      label=f"φ={phi:g}" + (f" ({c['label']})" if phi > 0.494 else ""))
    tt = np.array([0.5, 20.0])
    ax.loglog(tt, 0.05 * tt ** -1.5, "k--", label="t^(−3/2)")
    ax.set_xlabel("t √T / d")
    ax.set_ylabel("|ψ(t)|")
    ax.set_title("Fig. 13: elastic, equilibrium (points above 2σ)", fontsize=9)
    _legend(ax, fontsize=6)


def _fig14_vacf(get, A, axs) -> None:
    for phi, mk, col in ((0.45, "^", "C0"), (0.5, "v", "C1"), (0.55, "D", "C2")):
        a = get(phi, 0.9, 1.0, kind="fine")
        if a is None:
            continue
        t = np.array(a["vacf"]["time"])
        for k, ls in (("xx", "-"), ("yy", "--"), ("zz", ":")):
            axs[0].plot(t, a["vacf"][k], ls, color=col, label=f"φ={phi:g} ψ_{k}")
        psi = np.abs(np.array(a["vacf"]["iso"]))
        err = np.array(a["vacf"]["iso_err"])
        ok = psi > 2 * err
        axs[1].loglog(t[1:][ok[1:]], psi[1:][ok[1:]], mk, ms=2.5, color=col, label=f"φ={phi:g}")
    tt = np.array([0.1, 0.5])
    axs[1].loglog(tt, 0.03 * (tt / 0.2) ** -4.5, "k--", label="t^(−9/2)")
    axs[0].axvline(1.0, color="0.6", lw=0.6)
    axs[0].set_xlim(0, 1.5)
    axs[0].set_xlabel("t γ̇")
    axs[0].set_ylabel("ψ_ii(t)")
    _legend(axs[0], fontsize=6, ncol=3)
    axs[1].set_xlabel("t γ̇")
    axs[1].set_ylabel("|ψ(t)| (isotropic mean, points above 2σ)")
    _legend(axs[1], fontsize=7)
    axs[0].figure.suptitle("Fig. 14: e_n=0.9, e_t=1, sheared")


#: every figure: file name, the function drawing it on its axes, the figure size, the panels,
#: the curve its points must hold (None: the scalars every point has)
FIGURES = [
    ("fig05_msd.png", _fig05_msd, (5.5, 4.5), 1, "msd"),
    ("fig06_diffusion.png", _fig06_diffusion, (5.5, 4.5), 1, None),
    ("fig07_dxx_strain.png", partial(_fig_dxx, scaled=False), (5.5, 4.5), 1, None),
    ("fig08_dxx_temperature.png", partial(_fig_dxx, scaled=True), (5.5, 4.5), 1, None),
    ("fig10_fs_equilibrium.png", _fig10_fs_equilibrium, (5.5, 4.5), 1, "isf"),
    ("fig11_fs_flow.png", _fig11_fs_flow, (5.5, 4.5), 1, "isf"),
    ("fig12_fs_gradient_vorticity.png", _fig12_fs_gradient_vorticity, (5.5, 4.5), 1, "isf"),
    ("fig13_vacf_elastic.png", _fig13_vacf_elastic, (5.5, 4.5), 1, "vacf"),
    ("fig14_vacf.png", _fig14_vacf, (10, 4.3), 2, "vacf"),
]


def make_figures(A: dict[str, dict], out: Path, names=None) -> tuple[list[str], list[str]]:
    """Draw the figures of :data:`FIGURES` (all, or those named in ``names``) from the analysed
    points in ``A`` (name → analysis) into ``out``; missing points are absent from the plots.

    A curve figure none of whose points holds its curve, though some of them are there (points
    migrated from ``diffusion.csv`` keep only the scalars), is not redrawn: the file already there
    stays.  Returns the names (written, not redrawn).
    """
    plt = _plt()
    written, skipped = [], []
    for fname, draw, size, panels, need in FIGURES:
        if names is not None and fname not in names:
            continue
        drawn, bare = [], []

        def get(phi, e_n, e_t, n=500, shear=1.0, kind="D", fig=None, _need=need):
            a = lookup(A, phi, e_n, e_t, n, shear, kind, need=_need, fig=fig)
            drawn.append(a is not None)
            bare.append(a is None and lookup(A, phi, e_n, e_t, n, shear, kind) is not None)
            return a

        fig, ax = plt.subplots(1, panels, figsize=size)
        draw(get, A, ax)
        if need is not None and not any(drawn) and any(bare):
            plt.close(fig)
            skipped.append(fname)
            continue
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        written.append(fname)
    return written, skipped
