"""The steady sheared states of seed 001 (Kumaran 2009) read from a sweep store.

Part of the library side of ``workflows/kumaran2009.py``: a family's documents from a
:class:`hybridshear.sweep.Store` (:func:`family_docs`), the eq. 3.25 fit of ν* (Table 2,
:func:`fit_family`) and the simple kinetic-theory values beside Figs 20–22
(:func:`chapman_enskog`).  Table 1 (the stability limit from the checks) is
:mod:`hybridshear.workflow.sheared_tables`.
"""
from __future__ import annotations

import math

import numpy as np

from hybridshear.analysis.collision_fit import fit_collision_divergence
from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, scene_hash

#: the eq. 3.25 fit (Table 2) uses φ ≥ this
PHI_FIT_MIN = 0.52
#: the random-state level: Q6 below this (seed 001: Q6 ≈ 0 random, > 0.5 ordered)
Q6_RANDOM = 0.1


def value(doc: dict, key: str) -> tuple[float, float]:
    """(value, standard error) of an observable of a document, NaN where absent."""
    v = doc["observables"].get(key)
    e = doc["errors"].get(key)
    return (math.nan if v is None else float(v)), (math.nan if e is None else float(e))


def family_docs(store: Store, scenes: list[Scene], e_n: float, e_t: float, n: int = 500):
    """(φ, document) of a family, sorted by φ."""
    out = []
    for sc in scenes:
        if sc.e_n == e_n and sc.e_t == e_t and sc.n_particles == n:
            doc = store.read(scene_hash(sc.to_dict()))
            if doc is not None:
                out.append((sc.phi, doc))
    return sorted(out, key=lambda x: x[0])


def chapman_enskog(doc: dict) -> dict:
    """The simple kinetic-theory values of p/ν, −σ_xy/ν, D/(νT) at the measured T and ν (see the
    module docstring)."""
    sc = doc["scene"]
    phi, e_n, e_t = sc["phi"], sc["e_n"], sc["e_t"]
    T, _ = value(doc, "T")
    nu, _ = value(doc, "nu")
    n = 6.0 * phi / math.pi
    chi = nu / (2.0 * n * n * math.sqrt(math.pi * T))  # eq. 3.21
    p = n * T * (1.0 + 2.0 * (1.0 + e_n) * phi * chi)
    eta0 = 5.0 / 16.0 * math.sqrt(T / math.pi)
    eta = eta0 * ((1.0 + 1.6 * phi * chi) ** 2 / chi + 768.0 / (25.0 * math.pi) * phi ** 2 * chi)
    d_over = (1.0 - e_n ** 2) if e_t in (-1.0, 1.0) else math.nan
    return {"chi": chi, "p_over_nu": p / nu, "shear_over_nu": eta * sc["shear_rate"] / nu,
            "dissipation_over_nuT": d_over}


def fit_family(docs, phi_max: float) -> dict | None:
    """The eq. 3.25 fit ν* = ν0*/(φ_ad − φ)^a of a family's ok points with PHI_FIT_MIN ≤ φ ≤
    ``phi_max`` (:func:`hybridshear.analysis.collision_fit.fit_collision_divergence`); None with
    fewer than three points."""
    pts = [(phi, value(d, "nu_star")[0]) for phi, d in docs
           if d["status"] == "ok" and PHI_FIT_MIN <= phi <= phi_max + 1e-9]
    if len(pts) < 3:
        return None
    phi, nu = np.array(pts).T
    fit = fit_collision_divergence(phi, nu, phi_min=PHI_FIT_MIN, phi_max=phi_max + 1e-9)
    return fit
