"""``hybridshear bench edmd``: the N-growth table with and without the production accumulators,
and the comparison with a saved bench."""
from __future__ import annotations

import json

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
