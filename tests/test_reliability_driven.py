"""Driven (anti-drag) EDMD runs judge themselves without false alarms at their default blocks."""
from __future__ import annotations

import numpy as np
import pytest

from hybridshear.edmd import Simulation
from hybridshear.edmd.scene import N_BLOCKS_DRIVEN, N_BLOCKS_PLAIN, EDMDScene
from hybridshear.scene import Scene

#: a standard good driven scene (the viscosity cross-check's α 0.9, φ 0.1, at N 108); seed 2 is
#: one of the 4 of 24 seeds that warned on decorrelation_eta_star at 20 blocks
GOOD = dict(phi=0.1, e_n=0.9, n_particles=108, drive="antidrag", equilibrate=20)


def test_driven_default_blocks_and_plain_scenes_unchanged():
    assert EDMDScene(**GOOD).n_blocks == N_BLOCKS_DRIVEN == 10
    assert EDMDScene(**GOOD, n_blocks=20).n_blocks == 20  # an explicit count is kept
    plain = EDMDScene(phi=0.3, e_n=0.9)
    assert plain.n_blocks == N_BLOCKS_PLAIN == 20
    assert plain.to_dict() == Scene(phi=0.3, e_n=0.9).to_dict()  # sweep-store keys unchanged


def test_good_driven_run_passes_its_decorrelation_check():
    """Seed 2 of the good driven scene: at the old default of 20 blocks its window blocks were
    7 rows against the rule's 5 g = 7.2 (``decorrelation_eta_star`` warned; 4 of 24 seeds did);
    at the default 10 blocks they are 15 rows and every check passes."""
    doc = Simulation(EDMDScene(**GOOD, seed=2)).run(progress=False)
    failed = [c["name"] for c in doc["checks"] if c.get("passed") is False]
    assert doc["status"] == "ok" and not failed, failed
    dec = next(c for c in doc["checks"] if c["name"] == "decorrelation_eta_star")
    assert dec["passed"] is True and dec["value"] >= 2 * 5  # rows per block, at least 10


@pytest.mark.slow
def test_block_count_changes_no_trajectory():
    """The block count only blocks the window: the time series of 10 and 20 blocks are equal."""
    a = Simulation(EDMDScene(**GOOD, seed=3)).run(progress=False)
    b = Simulation(EDMDScene(**GOOD, seed=3, n_blocks=20)).run(progress=False)
    for k, v in a["observables"]["time_series"].items():
        assert np.array_equal(np.asarray(v), np.asarray(b["observables"]["time_series"][k])), k
    assert a["observables"]["eta_star"] == b["observables"]["eta_star"]
