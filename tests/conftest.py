"""Shared fixtures of the test suite."""
from __future__ import annotations

import pytest


@pytest.fixture
def steady_doc():
    """A factory of hand-built EDMD result documents of seed 001 steady sheared states.

    ``steady_doc(phi, e_n=0.9, e_t=-1.0, pr=None, fail=(), status="ok", **observables)`` gives
    a valid result document whose scene is
    :func:`hybridshear.workflow.sheared_table1.family_scene` of the point under the protocol
    ``pr`` (default: 10 + 10 collisions per particle, 5 blocks).  Its data pass the checks they
    reach, except those named in ``fail``: ``ordering_Q6`` (Q6 = 0.6), ``collapse_guard`` (5 %
    of the collisions guarded), ``overlaps`` (3 pairs).  ``status="failed"`` is a broken run.
    """
    from hybridshear.io.result import make_result
    from hybridshear.workflow.sheared_table1 import family_scene

    def make(phi, e_n=0.9, e_t=-1.0, *, pr=None, fail=(), status="ok", **observables):
        pr = pr or {"equilibrate": 10.0, "produce": 10.0, "n_blocks": 5}
        sc = family_scene(phi, e_n, e_t, pr).to_dict()
        obs = {"T": 0.01, "nu": 50.0, "nu_star": 20.0, "pressure": 1.0, "shear_stress": 0.3,
               "dissipation": 0.3, "Q6": 0.6 if "ordering_Q6" in fail else 0.01}
        obs.update(observables)
        err = {k: 0.01 * abs(v) for k, v in obs.items()}
        collisions = 1e7
        diag = {"overlaps": 3 if "overlaps" in fail else 0,
                "collapse_guard_collisions": 0.05 * collisions if "collapse_guard" in fail else 0}
        doc = make_result("edmd", sc, obs, err, diag, {"collisions": collisions, "cpu_s": 10.0,
                                                       "wall_s": 20.0},
                          status=status, reason="broken" if status == "failed" else None)
        return dict(doc)
    return make
