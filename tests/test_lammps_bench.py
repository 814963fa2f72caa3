"""``hybridshear bench lammps``: LAMMPS and EDMD CPU seconds per unit strain on one scene, the ratio."""
from __future__ import annotations

import json

import pytest

from hybridshear.cli import main


@pytest.mark.parametrize("argv, name", [
    (["--strain=0"], "--strain"), (["--edmd-strain=-1"], "--edmd-strain"),
    (["--repeats=0"], "--repeats"), (["--equilibrate-strain=0"], "--equilibrate-strain"),
    (["--warm=-1"], "--warm"), (["--n-particles=400"], "n_particles"),
    (["--warm=nan"], "--warm"), (["--strain=inf"], "--strain"),  # tracebacks before
    (["--json=/"], "--json"),                                   # after the bench before
])
def test_bad_input_is_one_line(argv, name, capsys):
    rc = main(["bench", "lammps", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and name in err[0], (rc, err)


def test_small_scene_gives_both_costs_and_their_ratio(tmp_path, capsys):
    out = tmp_path / "b.json"
    rc = main(["bench", "lammps", "--n-particles=500", "--stiffness=1e4", "--strain=0.05",
               "--equilibrate-strain=0.05", "--warm=5", "--edmd-strain=0.3", "--repeats=1",
               f"--json={out}"])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["lammps_cpu_s_per_strain"] > 0 and d["edmd_cpu_s_per_strain"] > 0
    assert d["ratio"] == pytest.approx(d["lammps_cpu_s_per_strain"] / d["edmd_cpu_s_per_strain"])
    # the EDMD stretch covers about the strain asked for (sized from the warm-up's rate)
    assert 0.1 < d["edmd"][0]["strain"] < 1.0
    assert "ratio LAMMPS/EDMD" in capsys.readouterr().out
