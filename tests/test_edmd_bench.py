"""``hybridshear bench edmd``: the N-growth table with and without the production accumulators,
and the comparison with a saved bench."""
from __future__ import annotations

import json

import pytest

from hybridshear.cli import main


def test_production_bench_compares_with_a_saved_one(tmp_path, capsys):
    plain, prod = tmp_path / "plain.json", tmp_path / "prod.json"
    args = ["bench", "edmd", "--scenes=", "--sizes=500", "--collisions=2000", "--repeats=1",
            "--warm=1"]
    assert main([*args, f"--json={plain}"]) == 0
    assert main([*args, "--production", f"--json={prod}", f"--against={plain}"]) == 0
    out = capsys.readouterr().out
    assert "production accumulators on" in out and "ratio" in out
    rows = json.loads(prod.read_text())
    assert {r["key"] for r in rows} == {"elastic", "sheared"}
    for r in rows:
        assert r["n"] == 500 and r["collisions_per_cpu_s"] > 0 and r["overlaps"] == 0
        assert 1.0 <= r["events_per_collision"] < 3.0


@pytest.mark.slow
def test_timed_loop_processes_the_same_events_as_the_kernel():
    """The in-loop profile times the kernel's own event loop: after the same events (rebases
    included, N above the prefetching threshold, accumulators on) its state is bit-identical to
    the kernel's, and its phases add up to no more than the whole."""
    import numpy as np

    from hybridshear.edmd import bench as B
    from hybridshear.edmd import kernel as K
    from hybridshear.edmd import layout as L
    from hybridshear.edmd.simulation import STATE, Simulation
    from hybridshear.scene import Scene

    n = 2048
    assert n >= K.PREFETCH_MIN_N
    sims = []
    for _ in range(2):
        sim = Simulation(Scene(n_particles=n, phi=0.5, e_n=0.9, e_t=0.5, shear_rate=1.0))
        sim.advance_collisions(2 * n)
        sim.start_measuring()
        sims.append(sim)
    a, b = sims
    events = 60_000
    rebases = int(a.s["cnt"][L.C_REBASE])
    cyc = np.zeros(len(B.PHASES) + 1, np.int64)
    B.run_timed(a, events, cyc)
    b._events(2**62, np.inf, int(b.s["cnt"][L.C_EVENTS]) + events)
    assert int(a.s["cnt"][L.C_REBASE]) > rebases  # the rebase path was taken
    for k in STATE:
        assert np.array_equal(a.s[k], b.s[k]), k
    assert np.all(cyc >= 0) and cyc[:-1].sum() <= cyc[-1]
