"""Low-k Fourier amplitudes of one configuration: is the box homogeneous?

For a wave vector k and N particles at r_i with peculiar velocities c_i (lab velocity minus the
imposed shear profile γ̇ (y − L_y/2) x̂, minus the mean), T = ⟨c²⟩/3:

* density ``S{m}{d}`` = N |⟨e^{ik·r}⟩|² (the static structure factor S(k) of one sample);
* velocity ``V{m}{d}{a}`` = N |⟨c_a e^{ik·r}⟩|² / T, a ∈ {x, y, z};
* temperature ``Th{m}{d}`` = N |⟨(c²/3 − T) e^{ik·r}⟩|² / T²;

for modes m = 1, 2 along d ∈ {y, z, x}.  Their *self* parts (the value for particles without any
correlation between them) are recorded beside them: 1 for the density, ``Vself_{a}`` = ⟨c_a²⟩/T
and ``Thself`` = ⟨(c²/3 − T)²⟩/T² (2/3 for a Maxwellian, more for the anisotropic, non-Gaussian
velocities of a sheared granular gas).  In a fluid at equilibrium the velocities of different
particles are uncorrelated, so the velocity and temperature amplitudes have the self part as
mean; the density one has S(k), → S(0) as k → 0.  Every amplitude of a homogeneous fluid is
exponentially distributed sample by sample (a sum of many weakly correlated terms: a complex
Gaussian), so its mean over n independent samples is Gamma(n) distributed (used by
:func:`hybridshear.checks.homogeneity`).

Wave vectors and Lees–Edwards: along y and z, k = 2πm/L ŷ (ẑ).  These have k_x = 0, so
e^{ik·r} does not change under the image shift x → x + Δ of the Lees–Edwards boundary (y → y + L)
and is the same plane wave in the lab and the co-moving frame.  Along x, e^{ik_x x} alone is not
periodic across the sheared boundary; the admissible wave vectors at offset Δ are
k = (2π/L)(m, j − mΔ/L, 0) for integer j (then k·(Δ, L, 0) = 2πj).  We take the
least tilted one, Δ folded into [−L/2, L/2) and j = 0: k = (2πm/L)(1, −Δ/L, 0), |k| between
2πm/L and 1.118 × that (recorded as ``kx{m}`` for the density level).  The peculiar velocity is
continuous across the boundary (the kernel shifts v_x by ∓γ̇L at a crossing), so c_a e^{ik·r} is
too.  At γ̇ = 0 (Δ = 0) this is the plain k_x mode.

Cost: one complex exponential per particle and direction (the m = 2 phase is the square of the
m = 1 one), a few milliseconds for N = 10⁴.
"""
from __future__ import annotations

import math

import numpy as np

#: the directions (and their axis) sampled
DIRECTIONS = (("y", 1), ("z", 2), ("x", 0))
#: the modes sampled along each direction
MODES = (1, 2)


def peculiar(position: np.ndarray, velocity: np.ndarray, box: float, gdot: float
             ) -> np.ndarray:
    """Velocities minus the imposed profile γ̇ (y − L/2) x̂ and minus their mean."""
    c = np.array(velocity, dtype=float, copy=True)
    c[:, 0] -= gdot * (position[:, 1] - 0.5 * box)
    c -= c.mean(axis=0)
    return c


def amplitudes(position: np.ndarray, velocity: np.ndarray, box: float, gdot: float = 0.0,
               le_offset: float = 0.0, directions: str = "yzx") -> dict[str, float]:
    """The amplitudes of the module docstring of one configuration in a cubic box of side
    ``box`` (positions in [0, box)), with their self parts, T and the x-mode |k| (``kx{m}``).

    Parameters
    ----------
    position, velocity : ndarray (N, 3)
        Positions and lab-frame velocities.
    box : float
        Box side L.
    gdot : float
        Shear rate γ̇ (the profile γ̇ (y − L/2) x̂ is subtracted).
    le_offset : float
        Lees–Edwards offset Δ of the image above (sets the admissible k along x).
    directions : str
        Which of ``"yzx"`` to sample.
    """
    pos = np.asarray(position, dtype=float)
    n = len(pos)
    c = peculiar(pos, velocity, box, gdot)
    c2 = np.einsum("ij,ij->i", c, c)
    T = float(c2.mean() / 3.0)
    e = c2 / 3.0 - T
    out: dict[str, float] = {"T": T}
    for i, a in enumerate("xyz"):
        out[f"Vself_{a}"] = float(np.mean(c[:, i] ** 2) / T)
    out["Thself"] = float(np.mean(e * e) / T ** 2)
    weights = (c[:, 0], c[:, 1], c[:, 2], e)
    for d, ax in DIRECTIONS:
        if d not in directions:
            continue
        k1 = 2.0 * math.pi / box
        if d == "x":
            tilt = ((le_offset + 0.5 * box) % box - 0.5 * box) / box   # Δ/L in [−1/2, 1/2)
            arg = k1 * (pos[:, 0] - tilt * pos[:, 1])
        else:
            arg = k1 * pos[:, ax]
        ph1 = np.exp(1j * arg)
        ph = ph1
        for m in MODES:
            if m > 1:
                ph = ph * ph1
            if d == "x":
                out[f"kx{m}"] = float(m * k1 * math.sqrt(1.0 + tilt * tilt))
            out[f"S{m}{d}"] = float(n * abs(ph.mean()) ** 2)
            for a, w in zip("xyz", weights[:3]):
                out[f"V{m}{d}{a}"] = float(n * abs((w * ph).mean()) ** 2 / T)
            out[f"Th{m}{d}"] = float(n * abs((weights[3] * ph).mean()) ** 2 / T ** 2)
    return out


def amplitude_names(directions: str = "yzx") -> list[str]:
    """The amplitude keys :func:`amplitudes` gives (without T, the self parts and ``kx``)."""
    out = []
    for d, _ in DIRECTIONS:
        if d not in directions:
            continue
        for m in MODES:
            out += [f"S{m}{d}"] + [f"V{m}{d}{a}" for a in "xyz"] + [f"Th{m}{d}"]
    return out
