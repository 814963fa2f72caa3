"""workflows/kumaran2009_ordering.py (Figs 3–4 by N and seed): tabulating and drawing a store, run
as a user would (the EDMD points themselves are the sweep's, tested in tests/test_sweep.py)."""
from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STORE = ROOT / "workflows" / "results" / "kumaran2009_ordering" / "store"


def test_no_run_tabulates_the_store(tmp_path):
    docs = sorted(STORE.glob("*.json"))
    assert docs, "the committed ordering store is empty"
    (tmp_path / "store").mkdir()
    shutil.copy(docs[0], tmp_path / "store" / docs[0].name)
    scene = json.loads(docs[0].read_text())["scene"]
    r = subprocess.run([sys.executable, str(ROOT / "workflows" / "kumaran2009_ordering.py"),
                        str(tmp_path), "--no-run"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(tmp_path / "order.csv")))
    # the copied point, plus the N = 500 seed-1 points adopted from the Table 2 store
    mine = [r for r in rows if int(r["N"]) == scene["n_particles"] and int(r["seed"]) == scene["seed"]
            and float(r["phi"]) == scene["phi"] and float(r["e_n"]) == scene["e_n"]]
    assert len(mine) == 1
    assert all((r["ordered"] == "True") == (float(r["Q6"]) > 0.1) for r in rows)
    for f in ("fig03_order_smooth.png", "fig04_order_rough.png", "report.md"):
        assert (tmp_path / f).is_file(), f
    assert f"{len(rows)} of" in (tmp_path / "report.md").read_text()


def test_an_invalid_until_is_one_line_and_exit_2(tmp_path):
    # (a valid HH:MM is the next such time, as for every workflow: tests/test_workflow_protocol.py)
    r = subprocess.run([sys.executable, str(ROOT / "workflows" / "kumaran2009_ordering.py"),
                        str(tmp_path), "--until", "25:00"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert r.stderr.strip() == "--until '25:00' is invalid: allowed HH:MM (00:00 to 23:59)"
    assert not (tmp_path / "store").exists()
