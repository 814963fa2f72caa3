"""workflows/kumaran2009.py run as a user would (``--table2 --analyse-only``) on the committed
store: Table 1 from the checks (first_failure named, never "none in grid") and the Table 2 refit
without the points the checks reject."""
import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "workflows/results/kumaran2009_table2"


@pytest.mark.slow
@pytest.mark.skipif(not (RESULTS / "store").is_dir(), reason="committed store not present")
def test_tables_from_the_committed_store(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "store").symlink_to(RESULTS / "store")
    (out / "table2.csv").write_bytes((RESULTS / "table2.csv").read_bytes())
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(ROOT / "workflows/kumaran2009.py"), str(out),
                        "--table2", "--analyse-only"], capture_output=True, text=True, env=env,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    t1 = {(float(x["e_n"]), float(x["e_t"])): x for x in csv.DictReader((out / "table1.csv").open())}
    assert len(t1) == 14 and all("none in grid" not in x["first_failure"] for x in t1.values())
    # the crystallised φ = 0.63 (Q6 0.164) stops smooth 0.98; the step below it, 0.625, passed
    assert t1[(0.98, -1.0)]["first_failure"] == "ordering_Q6"
    assert float(t1[(0.98, -1.0)]["phi_first_failure"]) == 0.63
    assert float(t1[(0.98, -1.0)]["phi_max"]) == 0.625
    # rough 0.7: the 7 % collapse-guard point 0.57 failed first; the step below it, 0.565, fails
    # too (T drifts), so φ_max is the 0.56 of the Table 2 sweep
    assert float(t1[(0.7, 1.0)]["phi_first_failure"]) == 0.565
    assert t1[(0.7, 1.0)]["first_failure"] == "steady_state_T"
    assert float(t1[(0.7, 1.0)]["phi_max"]) == 0.56
    assert all(x["complete"] == "True" or "walk unfinished" in x["first_failure"]
               for x in t1.values())
    t2 = {(float(x["e_n"]), float(x["e_t"])): x for x in csv.DictReader((out / "table2.csv").open())}
    row = t2[(0.7, 1.0)]
    assert "0.57:" in row["excluded"] and "0.565:steady_state_T" in row["excluded"]
    # without the collapse-guard point the family's φ_ad is the paper's (0.583), not 0.574
    assert float(row["phi_ad"]) == pytest.approx(0.583, abs=0.004)
    assert float(row["phi_ad_before"]) == pytest.approx(0.574, abs=0.001)


def test_an_invalid_until_is_one_line_and_exit_2(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "workflows/kumaran2009.py"), str(tmp_path),
                        "--table1", "--until", "25:00"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip() == "--until '25:00' is invalid: allowed HH:MM (00:00 to 23:59)"
    assert not (tmp_path / "store").exists()
