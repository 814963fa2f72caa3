"""``hybridshear bench dsmc``: flags, saved benches and another kernels file refused in one line
(exit 2) before anything is timed."""
from __future__ import annotations

import json

import pytest

from hybridshear.cli import main


@pytest.fixture
def files(tmp_path, monkeypatch):
    from hybridshear.dsmc import bench

    def refuse(*a, **k):
        raise AssertionError("timed before the flags were checked")
    for f in ("measure", "alternate", "profile"):
        monkeypatch.setattr(bench, f, refuse)
    # the --json of a --kernels-from run: no ns_per_particle_step (KeyError after the bench)
    (tmp_path / "ab.json").write_text(json.dumps([{"n_particles": 1000, "threads": 1,
                                                   "other_ns": [1, 2, 3]}]))
    (tmp_path / "edmd.json").write_text(json.dumps([{"n": 500, "key": "elastic"}]))
    (tmp_path / "plain.json").write_text(json.dumps([{"n_particles": 1000, "threads": 1,
                                                      "ns_per_particle_step": 6.0}]))
    (tmp_path / "empty.json").write_text("")
    (tmp_path / "other_tool.py").write_text("X = 1\n")  # imports, but is no kernels module
    return tmp_path


@pytest.mark.parametrize("flags, words", [
    (["--particle-steps=nan"], "--particle-steps=nan"),   # ValueError traceback before
    (["--particle-steps=inf"], "--particle-steps=inf"),   # OverflowError traceback before
    (["--particle-steps=-5"], "--particle-steps"),        # silently 5 steps before
    (["--sizes=inf"], "--sizes"),
    (["--phi=0.7"], "phi=0.7"),
    (["--against=ab.json"], "--against"),
    (["--against=edmd.json"], "--against"),
    (["--against=empty.json"], "--against"),
    (["--against=plain.json", "--profile"], "--profile"),  # silently ignored before
    (["--against=plain.json", "--kernels-from=other_tool.py"], "--kernels-from"),
    (["--kernels-from=other_tool.py"], "--kernels-from"),  # AttributeError traceback before
    (["--kernels-from=other_tool.py", "--profile"], "--profile"),  # --profile ignored before
    (["--json=."], "--json"),                              # after the whole bench before
])
def test_bad_flags_are_one_line_before_any_timing(files, flags, words, monkeypatch, capsys):
    monkeypatch.chdir(files)
    assert main(["bench", "dsmc", "--sizes=1000", "--threads=1", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "allowed" in err
