"""tools/q6_null.py: the split of the collision-averaged Q6 into the harmonics uniform shear
allows (even m) and forbids (odd m), and the solid-like fraction of a configuration."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import q6_null as Q  # noqa: E402

from hybridshear.edmd import layout as L  # noqa: E402
from hybridshear.edmd.kernel import _bond_order  # noqa: E402


def _accumulate(bonds):
    acc = np.zeros(L.N_ACC)
    for b in bonds:
        _bond_order(b[0], b[1], b[2], acc)
    return acc[L.A_Y6:L.A_Y6 + 14], len(bonds)


def _sheared_bonds(rng, n):
    """Anisotropic bonds (more along x = y, the compressional axis of u_x = γ̇y) made
    symmetric under the two symmetries of uniform shear: (x, y) → (−x, −y) and z → −z."""
    v = rng.normal(size=(n, 3))
    v[:, 0] += 0.8 * v[:, 1]                      # a skewed, non-isotropic distribution
    v /= np.linalg.norm(v, axis=1)[:, None]
    rot = v * np.array([-1.0, -1.0, 1.0])
    mir = v * np.array([1.0, 1.0, -1.0])
    return np.vstack([v, rot, mir, rot * np.array([1.0, 1.0, -1.0])])


def test_shear_symmetric_bonds_have_no_odd_part():
    y, n = _accumulate(_sheared_bonds(np.random.default_rng(1), 2000))
    q6, even, odd = Q.q6_parts(y, n)
    assert odd < 1e-12 < even                      # exact by symmetry, whatever the anisotropy
    assert q6 == pytest.approx(math.hypot(even, odd))
    assert even > 0.02                             # the anisotropy is real, not noise


def test_isotropic_bonds_put_6_of_13_of_the_noise_in_the_odd_part():
    rng = np.random.default_rng(2)
    ev, od = [], []
    for _ in range(60):
        v = rng.normal(size=(400, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        y, n = _accumulate(v)
        _, e, o = Q.q6_parts(y, n)
        ev.append(e ** 2 * n)
        od.append(o ** 2 * n)
    # E[Q6²] = 1/N_b for independent isotropic bonds, 7/13 of it in m = 0, ±2, ±4, ±6
    assert np.mean(ev) == pytest.approx(7 / 13, rel=0.2)
    assert np.mean(od) == pytest.approx(6 / 13, rel=0.2)


def test_solid_fraction_tells_a_crystal_from_a_liquid():
    from hybridshear.edmd.lattice import fcc_positions
    box = (500 * math.pi / 6 / 0.55) ** (1 / 3)
    pos = fcc_positions(500, box)
    sf, z = Q.solid_fraction(pos, box, 0.0)
    assert sf == 1.0 and z == 12.0
    # the same lattice across a Lees–Edwards boundary offset by a lattice vector stays a crystal
    a = box / 5
    sf, _ = Q.solid_fraction(pos, box, a)
    assert sf == 1.0
    rng = np.random.default_rng(3)
    sf, _ = Q.solid_fraction(rng.random((500, 3)) * box, box, 0.0)
    assert sf < 0.02
