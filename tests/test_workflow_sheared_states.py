"""hybridshear.workflow.sheared_states (seed 001 steady states from a store): the kinetic-theory
comparison, a family read from a store, and the eq. 3.25 fit on exact data."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hybridshear.edmd.scene import Scene
from hybridshear.sweep import Store, scene_hash
from hybridshear.workflow import sheared_states as k09


def _doc(phi, e_n, T, nu, status="ok", **obs):
    return {"scene": {"phi": phi, "e_n": e_n, "e_t": -1.0, "shear_rate": 1.0}, "status": status,
            "observables": {"T": T, "nu": nu, **obs}, "errors": {}}


def test_theory_recovers_carnahan_starling_for_elastic_spheres_at_the_cs_collision_rate():
    phi, T = 0.3, 1.7
    n = 6 * phi / math.pi
    chi = (1 - phi / 2) / (1 - phi) ** 3
    nu = 2 * n * n * chi * math.sqrt(math.pi * T)  # eq. 3.21
    ce = k09.chapman_enskog(_doc(phi, 1.0, T, nu))
    assert ce["chi"] == pytest.approx(chi, rel=1e-12)
    z_cs = (1 + phi + phi ** 2 - phi ** 3) / (1 - phi) ** 3
    assert ce["p_over_nu"] * nu / (n * T) == pytest.approx(z_cs, rel=1e-12)
    assert ce["dissipation_over_nuT"] == 0.0
    # dilute limit of the viscosity: η → η0 = (5/16)√(T/π) (Chapman–Enskog, first Sonine)
    ce0 = k09.chapman_enskog(_doc(1e-8, 1.0, T, 2 * (6e-8 / math.pi) ** 2 * math.sqrt(math.pi * T)))
    eta = ce0["shear_over_nu"] * 2 * (6e-8 / math.pi) ** 2 * math.sqrt(math.pi * T)
    assert eta == pytest.approx(5 / 16 * math.sqrt(T / math.pi), rel=1e-6)


def test_value_is_nan_where_the_document_lacks_the_observable():
    v, e = k09.value({"observables": {"T": 2}, "errors": {}}, "T")
    assert (v, math.isnan(e)) == (2.0, True)
    assert all(math.isnan(x) for x in k09.value({"observables": {}, "errors": {}}, "nu"))


def test_family_docs_reads_one_family_and_size_sorted_by_phi(tmp_path, steady_doc):
    store = Store(tmp_path / "store")
    run = dict(equilibrate=10, produce=10, n_blocks=5)
    scenes = [Scene(phi=p, e_n=0.9, e_t=e_t, n_particles=n, **run)
              for p in (0.56, 0.52, 0.54) for e_t in (-1.0, 1.0) for n in (256, 500)]
    for sc in scenes:
        if sc.phi != 0.54:          # 0.54 not run
            doc = steady_doc(sc.phi, sc.e_n, sc.e_t)
            doc["scene"] = sc.to_dict()
            store.write(scene_hash(sc.to_dict()), doc)
    got = k09.family_docs(store, scenes, 0.9, 1.0, 500)
    assert [phi for phi, _ in got] == [0.52, 0.56]
    assert all(d["scene"]["e_t"] == 1.0 and d["scene"]["n_particles"] == 500 for _, d in got)
    assert k09.family_docs(store, scenes, 0.8, 1.0) == []


def test_fit_family_recovers_exact_eq_3_25_data_and_uses_only_the_ok_points_in_range():
    phi_ad, a, nu0 = 0.605, 1.3, 7.0
    phis = [0.50, 0.52, 0.53, 0.54, 0.55, 0.56, 0.57, 0.58]

    def doc(phi, status="ok"):
        return {"status": status, "observables": {"nu_star": nu0 / (phi_ad - phi) ** a},
                "errors": {}}
    docs = [(p, doc(p)) for p in phis]
    # a wrong point outside the range (φ < 0.52, φ > φ_max) and a rejected one inside it
    docs[0] = (0.50, {"status": "ok", "observables": {"nu_star": 1e3}, "errors": {}})
    docs[-1] = (0.58, {"status": "ok", "observables": {"nu_star": 1e3}, "errors": {}})
    docs[3] = (0.54, dict(doc(0.54, "warning"), observables={"nu_star": 1e3}))
    fit = k09.fit_family(docs, 0.57)
    assert fit["n_points"] == 5
    assert fit["phi_ad"] == pytest.approx(phi_ad, abs=1e-4)
    assert fit["a"] == pytest.approx(a, rel=1e-3)
    assert fit["nu0"] == pytest.approx(nu0, rel=1e-2)
    assert k09.fit_family(docs, 0.53) is None          # two points only


def test_fit_family_of_exact_data_has_no_error():
    phis = np.array([0.52, 0.54, 0.56, 0.58])
    docs = [(p, {"status": "ok", "observables": {"nu_star": 3.0 / (0.62 - p) ** 1.1},
                 "errors": {}}) for p in phis]
    assert k09.fit_family(docs, 0.58)["average_error"] < 1e-8
