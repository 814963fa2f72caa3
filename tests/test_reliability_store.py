"""The sweep store: bad documents are named, moved aside (never deleted) and recomputed.

Cases of issue 15 ("Files and store"): a document holding ``null`` or ``42`` (TypeError traceback
in ``table`` and ``sweep`` before), a truncated or garbage document (silently dropped by ``table``
and silently recomputed), another point's valid document (counted as done), a read-only store
(four Dask tracebacks before one line).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hybridshear.cli import main
from hybridshear.scene import Scene
from hybridshear.sweep import Store, grid, scene_hash

distributed = pytest.importorskip("distributed")

TINY = dict(n_particles=108, equilibrate=20.0, produce=20.0, n_blocks=2)
PHIS = [0.3, 0.32, 0.34, 0.36, 0.38, 0.4]
BAD = {  # content written over a point's document
    "null": "null\n",
    "42": "42\n",
    "truncated": None,     # the first half of a real document
    "garbage": "\x00\x01 not json at all {{{",
    "empty": "",
}


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    """A store of six tiny EDMD points, computed once; each test works on a copy."""
    from hybridshear.sweep.runner import run_sweep
    root = tmp_path_factory.mktemp("store") / "s"
    scenes = grid("edmd", dict(TINY), {"phi": PHIS})
    rep = run_sweep(scenes, root, n_workers=2, progress=False)
    assert rep.ok == len(PHIS), rep.line()
    return root, scenes


def _copy(computed, tmp_path) -> tuple[Path, list[Scene], list[str]]:
    import shutil
    root, scenes = computed
    dst = tmp_path / "store"
    shutil.copytree(root, dst)
    return dst, scenes, [scene_hash(s.to_dict()) for s in scenes]


def _spoil(store: Path, keys: list[str]) -> dict[str, bytes]:
    """Spoil the first six points' documents, one way each; return what was written."""
    written = {}
    kinds = list(BAD) + ["another point"]
    for k, kind in zip(keys, kinds):
        p = store / f"{k}.json"
        if kind == "truncated":
            text = p.read_text()[: len(p.read_text()) // 2]
        elif kind == "another point":
            text = (store / f"{keys[0]}.json").read_text() if keys[0] != k else None
            text = (store / f"{keys[-1]}.json").read_text() if text is None else text
        else:
            text = BAD[kind]
        p.write_text(text)
        written[k] = p.read_bytes()
    return written


def test_table_names_and_counts_what_it_skips(computed, tmp_path, capsys):
    store, scenes, keys = _copy(computed, tmp_path)
    spoiled = [keys[0], keys[2], keys[3], keys[4], keys[5]]
    for k, text in zip(spoiled[:4], ["null", "42", None, "\x00garbage{"]):
        p = store / f"{k}.json"
        p.write_text(p.read_text()[:300] if text is None else text)
    # point 1's (valid) document under point 5's name: "another point"
    (store / f"{keys[5]}.json").write_text((store / f"{keys[1]}.json").read_text())
    rc = main(["table", str(store)])
    out = capsys.readouterr()
    assert rc == 0
    assert "Traceback" not in out.err
    rows = out.out.strip().splitlines()[1:]
    assert len(rows) == 1 and rows[0].startswith(keys[1])  # point 1 once, not twice
    err = out.err.strip().splitlines()
    assert "skipped 5 bad document(s)" in err[0]
    assert "1 another point" in err[0] and "2 not a result document" in err[0]
    assert "2 unreadable" in err[0]
    for k in spoiled:
        assert any(f"{k}.json" in line for line in err[1:]), k
    assert any("holds null" in line for line in err)
    assert any("holds 42" in line for line in err)
    assert any(f"holds the document of point {keys[1]}" in line for line in err)
    assert not (store / "quarantine").exists()  # table only reads: nothing moved


def test_sweep_moves_bad_documents_aside_and_recomputes_them(computed, tmp_path):
    from hybridshear.sweep.runner import run_sweep
    store, scenes, keys = _copy(computed, tmp_path)
    written = _spoil(store, keys)
    rep = run_sweep(scenes, store, n_workers=2, progress=False)
    assert rep.ok == len(PHIS) and rep.skipped == 0, rep.line()
    assert len(rep.quarantined) == len(PHIS)
    assert "moved to" in rep.line() and "quarantine" in rep.line()
    st = Store(store)
    for k in keys:  # recomputed: usable and its own
        doc = st.read(k)
        assert doc is not None and scene_hash(doc["scene"]) == k
    moved = sorted((store / "quarantine").glob("*.json"))
    assert len(moved) == len(PHIS)
    # never deleted: every spoiled content is in quarantine, each with its reason
    assert sorted(p.read_bytes() for p in moved) == sorted(written.values())
    for p in moved:
        why = p.with_suffix(".why").read_text()
        assert why.strip()
    assert not list(store.glob("*.tmp")) and not list(store.glob(".*.tmp"))


def test_sweep_cli_says_what_it_moved(computed, tmp_path):
    store, scenes, keys = _copy(computed, tmp_path)
    (store / f"{keys[0]}.json").write_text("42\n")
    r = subprocess.run([sys.executable, "-m", "hybridshear", "sweep", "--store", str(store),
                        "--phi", "0.3", *[f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()],
                        "--workers", "1", "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert "1 bad document(s) moved to" in r.stdout
    assert f"{keys[0]}.json: holds 42" in r.stderr


def test_dry_run_shows_bad(computed, tmp_path, capsys):
    store, scenes, keys = _copy(computed, tmp_path)
    (store / f"{keys[0]}.json").write_text("null")
    rc = main(["sweep", "--store", str(store), "--phi", "0.3",
               *[f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()], "--dry-run"])
    out = capsys.readouterr().out
    assert rc == 0 and f"{keys[0]}  bad" in out


def test_store_write_never_overwrites_a_bad_document(tmp_path):
    from hybridshear.io.result import make_result
    st = Store(tmp_path)
    sc = Scene(**TINY).to_dict()
    k = scene_hash(sc)
    st.result_path(k).write_text("[1, 2")
    st.write(k, make_result("edmd", sc, {}, {}, {}, {}, status="failed", reason="x"))
    assert st.read(k)["reason"] == "x"
    (moved,) = (tmp_path / "quarantine").glob("*.json")
    assert moved.read_text() == "[1, 2"


def test_lammps_document_with_derived_scene_keys_is_its_point(tmp_path):
    # a LAMMPS document's scene carries the time step, block strain … derived from the scene (the
    # registry's `derived` keys): the point is still the scene's, so a finished point is done
    # (before, every rerun of a LAMMPS sweep moved it aside as "another point" and recomputed it)
    from hybridshear.io.result import make_result
    from hybridshear.lammps.scene import LammpsScene
    st = Store(tmp_path)
    sc = LammpsScene(phi=0.3, e_n=0.9, n_particles=108).to_dict()
    k = scene_hash(sc)
    derived = dict(sc, kt_ratio=0.0, time_step=1e-3, block_strain=0.05, sample_every=1,
                   overlap_every=10, mpi_ranks=1)
    st.write(k, make_result("lammps", derived, {"T": 1.0}, {"T": 0.1}, {}, {}))
    assert st.status(k) == "ok" and st.read(k)["scene"]["time_step"] == 1e-3
    # a key no method derives still makes it another point's document
    st.write(k, make_result("lammps", dict(sc, stiffness=2e4), {}, {}, {}, {}))
    assert st.status(k) == "bad"
    assert "another point" in st.inspect(k)[1].kind


@pytest.fixture()
def readonly_store(computed, tmp_path):
    store, scenes, keys = _copy(computed, tmp_path)
    for k in keys[:2]:
        (store / f"{k}.json").unlink()  # two points still to compute
    import os
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(store)], capture_output=True).returncode != 0:
            pytest.skip("root cannot make a read-only folder here (no chattr)")
        yield store, scenes
        subprocess.run(["chattr", "-i", str(store)])
    else:
        store.chmod(0o555)
        yield store, scenes
        store.chmod(0o755)


def test_readonly_store_is_one_line(readonly_store):
    store, scenes = readonly_store
    r = subprocess.run([sys.executable, "-m", "hybridshear", "sweep", "--store", str(store),
                        "--phi", ",".join(map(str, PHIS)),
                        *[f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()],
                        "--workers", "1", "--quiet"],
                       capture_output=True, text=True, timeout=600)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode != 0
    assert len(lines) == 1 and str(store) in lines[0] and "writable" in lines[0], r.stderr[-2000:]


def test_readonly_store_through_the_api(readonly_store):
    from hybridshear.sweep.runner import run_sweep
    from hybridshear.sweep.store import StoreError
    store, scenes = readonly_store
    with pytest.raises(StoreError, match="cannot be written"):
        run_sweep(scenes, store, n_workers=1, progress=False)


def test_readonly_finished_store_needs_no_write(computed, tmp_path):
    """All points done: a sweep over a read-only store reports, it does not fail."""
    import os
    from hybridshear.sweep.runner import run_sweep
    store, scenes, keys = _copy(computed, tmp_path)
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(store)], capture_output=True).returncode != 0:
            pytest.skip("no chattr")
    else:
        store.chmod(0o555)
    try:
        rep = run_sweep(scenes, store, n_workers=1, progress=False)
        assert rep.skipped == len(PHIS)
    finally:
        if os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(store)])
        else:
            store.chmod(0o755)


def test_dry_run_on_a_store_that_is_a_file_is_one_line(tmp_path, capsys):
    # it was "existing.txt/<hash>.json: Not a directory", exit 1
    f = tmp_path / "existing.txt"
    f.write_text("x\n")
    rc = main(["sweep", "--store", str(f), "--phi", "0.3",
               *[f"--{k.replace('_', '-')}={v}" for k, v in TINY.items()], "--dry-run"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "is a file; allowed a folder" in err[0], err
    assert f.read_text() == "x\n"


def test_a_sweep_spec_that_is_a_folder_is_one_line(tmp_path, capsys):
    # it was "hybridshear sweep: error: DIR: Is a directory", exit 1
    rc = main(["sweep", str(tmp_path), "--dry-run"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "is a directory; allowed a file" in err[0], err
