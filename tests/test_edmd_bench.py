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


def test_json_dash_is_standard_output_not_a_file(tmp_path, monkeypatch, capsys):
    # it used to write a file named '-' in the working folder, the table on stderr
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "edmd", "--scenes=", "--sizes=32", "--collisions=200", "--repeats=1",
                 "--warm=0", "--json=-"]) == 0
    assert not (tmp_path / "-").exists()
    rows = json.loads(capsys.readouterr().out)
    assert [r["n"] for r in rows] == [32, 32]


def _no_timing(monkeypatch):
    from hybridshear.edmd import bench

    def refuse(*a, **k):
        raise AssertionError("timed before the flags were checked")
    monkeypatch.setattr(bench, "measure", refuse)
    monkeypatch.setattr(bench, "profile", refuse)


@pytest.mark.parametrize("flags, words", [
    (["--warm=nan"], "--warm=nan"), (["--warm=inf"], "--warm=inf"), (["--warm=-1"], "--warm"),
    (["--sizes=300"], "n_particles=300"),            # after the N = 4000 table, before
    (["--against=FOREIGN"], "--against"),             # KeyError traceback before
    (["--against=PROFILE"], "--against"),
    (["--profile", "--against=PLAIN"], "--profile"),  # silently ignored before
    (["--json=DIR"], "--json"),                       # after the whole bench before
])
def test_bad_flags_are_one_line_before_any_timing(flags, words, tmp_path, monkeypatch, capsys):
    _no_timing(monkeypatch)
    (tmp_path / "foreign.json").write_text(json.dumps([{"n_particles": 1000, "threads": 1}]))
    (tmp_path / "profile.json").write_text(json.dumps([{"n": 4000, "key": "elastic",
                                                        "ns_per_collision": 1.0}]))
    (tmp_path / "plain.json").write_text(json.dumps([{"n": 500, "key": "elastic",
                                                      "table": "scaling",
                                                      "collisions_per_cpu_s": 1.0}]))
    subs = {"FOREIGN": tmp_path / "foreign.json", "PROFILE": tmp_path / "profile.json",
            "PLAIN": tmp_path / "plain.json", "DIR": tmp_path}
    for k, v in subs.items():
        flags = [f.replace(k, str(v)) for f in flags]
    assert main(["bench", "edmd", "--scenes=sheared", "--sizes=32", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and ("invalid" in err or "allowed" in err)
