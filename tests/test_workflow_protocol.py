"""hybridshear.workflow.protocol: the ``--until HH:MM`` deadline and the ``OUT`` folder."""
from __future__ import annotations

import datetime as dt

import pytest

from hybridshear.workflow.protocol import deadline, out_folder, workflow_arguments


def test_deadline_is_today_or_tomorrow_at_that_time():
    assert deadline(None) is None and deadline("") is None
    now = dt.datetime.now()
    soon = (now + dt.timedelta(minutes=2)).replace(second=0, microsecond=0)
    past = (now - dt.timedelta(minutes=2)).replace(second=0, microsecond=0)
    if soon.date() != now.date() or past.date() != now.date():
        pytest.skip("too close to midnight")
    assert deadline(soon.strftime("%H:%M")) == soon.timestamp()
    assert deadline(past.strftime("%H:%M")) == (past + dt.timedelta(days=1)).timestamp()
    assert deadline(past.strftime("%H:%M"), next_day=False) == past.timestamp()


@pytest.mark.parametrize("text", ["25:00", "12", "12:00:00", "noon", "12:61"])
def test_an_invalid_deadline_is_refused_naming_the_flag(text):
    with pytest.raises(ValueError, match=r"--until .* is invalid: allowed HH:MM"):
        deadline(text)


def test_out_folder_is_made_or_refused_in_one_line(tmp_path, capsys):
    assert out_folder(tmp_path / "a" / "b").is_dir()
    (tmp_path / "f").write_text("x")
    # a file as OUT was a FileExistsError traceback (atlas.py --report, every workflow's mkdir)
    with pytest.raises(ValueError, match=r"^OUT .*f: is a file; allowed a folder$"):
        out_folder(tmp_path / "f")
    with pytest.raises(ValueError, match=r"OUT .*sub: has a file as a parent folder"):
        out_folder(tmp_path / "f" / "sub")
    with pytest.raises(SystemExit) as e:
        workflow_arguments("doc", [str(tmp_path / "f")], "quick")
    assert e.value.code == 2
    assert capsys.readouterr().err.strip().endswith("is a file; allowed a folder")
    assert (tmp_path / "f").read_text() == "x"


def test_out_folder_refuses_standard_output_and_a_fifo(tmp_path, monkeypatch):
    import os
    # "-" was taken as a folder named "-" in the working directory
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=r"^OUT -: standard output is not a folder"):
        out_folder("-")
    assert not (tmp_path / "-").exists()
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(ValueError, match=r"fifo: is not a folder \(a FIFO"):
        out_folder(tmp_path / "fifo")


def test_the_dynamics_workflow_refuses_a_file_as_out(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    f = tmp_path / "f"
    f.write_text("x")
    script = Path(__file__).resolve().parents[1] / "workflows" / "kumaran2009_dynamics.py"
    r = subprocess.run([sys.executable, str(script), str(f), "--no-run"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().endswith("is a file; allowed a folder")
    assert f.read_text() == "x"
