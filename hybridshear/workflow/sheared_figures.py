"""The figures of seed 001's steady sheared states (Figs 3–4, 15, 17–22) from judged families.

:func:`write_figures` draws them all into ``OUT``; :func:`families_plot` is one observable of every
family against φ (smooth and rough side by side, ok points only), :func:`order_plot` the order
parameters Q6 and q6 by box size.  The kinetic-theory markers are
:func:`hybridshear.workflow.sheared_states.chapman_enskog`.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from hybridshear.analysis.collision_fit import nu_star_elastic
from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store
from hybridshear.workflow.sheared_paper import ORDER_E_N, ORDER_N
from hybridshear.workflow.sheared_states import PHI_FIT_MIN, chapman_enskog, family_docs
from hybridshear.workflow.sheared_states import value as _get

Family = tuple[float, float]
Docs = Mapping[Family, Sequence[tuple[float, Mapping[str, Any]]]]
#: (value, error) of a document
Getter = Callable[[Mapping[str, Any]], tuple[float, float]]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def label(e_n: float, e_t: float) -> str:
    """The legend label of a family."""
    return f"e_n={e_n:g}, e_t={e_t:g}"


def families_plot(path: Path, fams: Docs, key: Getter, ylabel: str, title: str, *,
                  theory: Callable[[Mapping[str, Any]], float] | None = None,
                  logy: bool = False, fits: Mapping[Family, dict | None] | None = None) -> None:
    """One observable of every family against φ, smooth and rough spheres side by side.

    Parameters
    ----------
    path : path
        The PNG written.
    fams : mapping
        (e_n, e_t) → list of (φ, document); only ``ok`` documents are drawn.
    key : callable
        Document → (value, standard error).
    ylabel, title : str
    theory : callable, optional
        Document → the kinetic-theory value, drawn as open squares.
    logy : bool
        Logarithmic y axis.
    fits : mapping, optional
        (e_n, e_t) → an eq. 3.25 fit (``phi_ad``, ``a``, ``nu0``), drawn as 1/ν* lines with the
        elastic (Torquato) 1/ν* beside them.
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, kind in zip(axes, ("smooth", "rough")):
        for i, ((e_n, e_t), docs) in enumerate(fams.items()):
            if (e_t == -1.0) != (kind == "smooth"):
                continue
            ok = [(phi, d) for phi, d in docs if d["status"] == "ok"]
            if not ok:
                continue
            color = f"C{i % 10}"
            x = np.array([phi for phi, _ in ok])
            ys = np.array([key(d) for _, d in ok])
            y, e = ys[:, 0], ys[:, 1]
            ax.errorbar(x, y, yerr=e, fmt="o", ms=4, color=color, label=label(e_n, e_t))
            if theory is not None:
                th = np.array([theory(d) for _, d in ok])
                if np.isfinite(th).any():
                    ax.plot(x, th, "s", mfc="none", color=color, ms=5)
            if fits and fits.get((e_n, e_t)):
                f = fits[(e_n, e_t)]
                xx = np.linspace(PHI_FIT_MIN, min(f["phi_ad"] - 1e-3, 0.64), 100)
                ax.plot(xx, (f["phi_ad"] - xx) ** f["a"] / f["nu0"], "-", color=color, lw=1)
        if fits is not None:
            xx = np.linspace(0.49, 0.635, 100)
            ax.plot(xx, 1.0 / nu_star_elastic(xx), "k--", lw=1, label="elastic (Torquato)")
        ax.set_title(f"{kind} spheres")
        ax.set_xlabel("φ")
        if logy:
            ax.set_yscale("log")
        ax.legend(fontsize=7)
    axes[0].set_ylabel(ylabel)
    fig.suptitle(title + ("   (open squares: kinetic theory)" if theory else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def order_plot(path: Path, store: Store, scenes: Sequence[Scene],
               fams: Sequence[tuple[float, float, int]], title: str) -> None:
    """Q6 and q6 against φ of the ok points of each (e_n, e_t, N) in ``fams``.

    Parameters
    ----------
    path : path
        The PNG written.
    store : Store
    scenes : sequence of Scene
        The declared points.
    fams : sequence of (e_n, e_t, N)
    title : str
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    markers = {256: "o", 500: "s", 1372: "^"}
    for i, (e_n, e_t, n) in enumerate(fams):
        docs = [(phi, d) for phi, d in family_docs(store, scenes, e_n, e_t, n)
                if d["status"] == "ok"]
        if not docs:
            continue
        x = [phi for phi, _ in docs]
        for ax, key in zip(axes, ("Q6", "q6")):
            ys = np.array([_get(d, key) for _, d in docs])
            ax.errorbar(x, ys[:, 0], yerr=ys[:, 1], fmt=markers.get(n, "o") + "-", ms=4, lw=0.8,
                        color=f"C{ORDER_E_N.index(e_n) if e_n in ORDER_E_N else i}",
                        mfc="none" if n == 256 else None,
                        label=f"{label(e_n, e_t)}, N={n}")
    for ax, key in zip(axes, ("Q6 (eq. 3.3)", "q6 (eq. 3.2)")):
        ax.set_xlabel("φ")
        ax.set_ylabel(key)
        ax.legend(fontsize=6, ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def inverse_nu_star(d: Mapping[str, Any]) -> tuple[float, float]:
    """1/ν* and its error."""
    v, e = _get(d, "nu_star")
    return 1.0 / v, e / v ** 2


def per_collision(key: str) -> Getter:
    """Observable ``key`` over the collision frequency ν, with the two errors combined."""
    def f(d):
        v, e = _get(d, key)
        nu, enu = _get(d, "nu")
        r = v / nu
        return r, abs(r) * math.hypot(e / v if v else 0.0, enu / nu)
    return f


def dissipation_over_nu_t(d: Mapping[str, Any]) -> tuple[float, float]:
    """D/(νT) and its error (the error of D only)."""
    v, e = _get(d, "dissipation")
    nu, _ = _get(d, "nu")
    T, _ = _get(d, "T")
    return v / (nu * T), e / (nu * T)


#: the figure names :func:`write_figures` writes
FIGURES = ("fig15_temperature.png", "fig17_nu.png", "fig18_nu_star.png", "fig19_inv_nu_star.png",
           "fig20_p_over_nu.png", "fig21_shear_over_nu.png", "fig22_dissipation.png",
           "fig03_order_smooth.png", "fig04_order_rough.png")


def write_figures(out: Path, fams: Docs, fits: Mapping[Family, dict | None], store: Store,
                  scenes: Sequence[Scene], order_e_n: Sequence[float]) -> None:
    """Draw :data:`FIGURES` into ``out``.

    Parameters
    ----------
    out : path
        The output folder.
    fams : mapping
        The judged families (:func:`hybridshear.workflow.sheared_tables.judge_families`).
    fits : mapping
        Their eq. 3.25 fits (Fig. 19).
    store : Store
    scenes : sequence of Scene
        Every declared point (the order parameters of Figs 3–4 are read from the store).
    order_e_n : sequence of float
        The e_n of Fig. 3's smooth families.
    """
    families_plot(out / "fig15_temperature.png", fams, lambda d: _get(d, "T"), "T/(γ̇d)²",
                  "Fig. 15: translational temperature")
    families_plot(out / "fig17_nu.png", fams, lambda d: _get(d, "nu"), "ν/γ̇ (per d³)",
                  "Fig. 17: collision frequency per unit volume", logy=True)
    families_plot(out / "fig18_nu_star.png", fams, lambda d: _get(d, "nu_star"), "ν*",
                  "Fig. 18: scaled collision frequency ν* = ν/(φ²√T)", logy=True)
    families_plot(out / "fig19_inv_nu_star.png", fams, inverse_nu_star, "1/ν*",
                  "Fig. 19: 1/ν* with the eq. 3.25 fits (lines)", fits=fits)
    families_plot(out / "fig20_p_over_nu.png", fams, per_collision("pressure"), "p/ν",
                  "Fig. 20: pressure / collision frequency",
                  theory=lambda d: chapman_enskog(d)["p_over_nu"])
    families_plot(out / "fig21_shear_over_nu.png", fams, per_collision("shear_stress"),
                  "−σ_xy/ν", "Fig. 21: shear stress / collision frequency",
                  theory=lambda d: chapman_enskog(d)["shear_over_nu"])
    families_plot(out / "fig22_dissipation.png", fams, dissipation_over_nu_t, "D/(νT)",
                  "Fig. 22: dissipation / (ν T)",
                  theory=lambda d: chapman_enskog(d)["dissipation_over_nuT"])
    order_plot(out / "fig03_order_smooth.png", store, scenes,
               [(a, -1.0, n) for n in ORDER_N for a in order_e_n],
               "Fig. 3: order parameters, smooth spheres (open: N=256, squares: 500, "
               "triangles: 1372)")
    order_plot(out / "fig04_order_rough.png", store, scenes,
               [(a, 1.0, 500) for a in ORDER_E_N] + [(0.9, 0.9, 500), (0.8, 0.8, 500)],
               "Fig. 4: order parameters, rough spheres, N = 500")
