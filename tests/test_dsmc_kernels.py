"""The collision decision of the Enskog DSMC kernel (hybridshear.dsmc.kernels), piece by piece.

A candidate pair with relative velocity g0 = V_i − V_j (G = |g0|) in a shear a collides along σ̂
with probability Θ(σ̂·g)(σ̂·g)/w for a uniform σ̂, g = g0 − a σ̂_y x̂.  The kernel does this in two
stages: the pair passes with probability W(G)/W_max, W(G) = ½∫dμ (Gμ + |a|/2)_+ (decided without a
square root), then σ̂ is drawn from the density ∝ (Gμ + |a|/2)_+ and accepted with probability
Θ(σ̂·g)(σ̂·g)/(Gμ + |a|/2).  Here: the square-root-free decision against the direct one case by
case, the bound case by case, and the product of the two stages against a quadrature of the
Enskog kernel.  Each check is shown to reject two deliberately wrong variants.
"""
import math

import numpy as np
from numba import njit

from hybridshear.dsmc import kernels as K


# --- stage 1: W(G) > y without the square root --------------------------------------------
def _direct_w(g, hs):
    """W(G) with the square root, from its definition ½∫_{−1}^{1} (Gμ + hs)_+ dμ."""
    return np.where(g > hs, (g + hs) ** 2 / (4.0 * np.maximum(g, 1e-300)), hs)


def _boundary_cases(n=40_000, seed=7):
    """G², y, hs around the decision boundary y = W(G): G both below and above hs (hs = 0
    included), y a factor 0.5, 1 ∓ 1e-6, 1 ∓ 1e-9, 2 from W, and y below hs/2 (4y − 2hs < 0)."""
    rng = np.random.default_rng(seed)
    hs = rng.choice([0.0, 0.2, 1.0, 5.0], size=n)
    g = np.where(rng.random(n) < 0.3, hs * rng.random(n), hs + rng.exponential(2.0, n))
    w = _direct_w(g, hs)
    f = rng.choice([0.5, 1 - 1e-6, 1 + 1e-6, 1 - 1e-9, 1 + 1e-9, 2.0], size=n)
    y = np.where(rng.random(n) < 0.15, 0.5 * hs * rng.random(n), w * f)
    return g * g, y, hs, w


@njit(cache=True)
def _kernel_decisions(g2, y, hs, h2):
    out = np.empty(g2.size, np.bool_)
    for k in range(g2.size):
        out[k] = K._pair_passes(g2[k], y[k], hs[k], h2[k])
    return out


def _mismatches(decide):
    """Cases where ``decide(g2, y, hs, h2)`` (arrays) differs from the direct W(G) > y beyond
    rounding."""
    g2, y, hs, w = _boundary_cases()
    got = decide(g2, y, hs, hs * hs)
    want = w > y
    assert want.sum() > 0.2 * g2.size and (~want).sum() > 0.2 * g2.size
    return int(np.sum((got != want) & (np.abs(w - y) > 1e-12 * (1.0 + w + y))))


def _no_small_g_branch(g2, y, hs, h2):
    # wrong: the G > hs formula also for G ≤ hs (where (G + hs)²/(4G) exceeds hs)
    c = 4.0 * y - 2.0 * hs
    q = g2 + h2
    return q * q > c * c * g2


def _without_hs2(g2, y, hs, h2):
    # wrong: hs² left out of G² + hs²
    c = 4.0 * y - 2.0 * hs
    return np.where(g2 > h2, g2 * g2 > c * c * g2, hs > y)


def test_square_root_free_pair_test_is_the_direct_test():
    # 40 000 cases around the boundary: the kernel's decision equals the direct one except where
    # W(G) and y agree to rounding; the same check finds the two wrong variants out
    assert _mismatches(_kernel_decisions) == 0
    assert _mismatches(_no_small_g_branch) > 100
    assert _mismatches(_without_hs2) > 100


# --- stage 2: the direction drawn from the bound --------------------------------------------
@njit(cache=True)
def _draw(g0, hs, n, seed):
    """n directions from the kernel's proposal for relative velocity g0 and hs, with the bound
    G μ + hs of each and the uniform number of its acceptance test: rows (σ̂, bound, u)."""
    r0, r1, r2, r3 = K._stream(np.uint64(seed), 0, 3)
    g2 = g0[0] * g0[0] + g0[1] * g0[1] + g0[2] * g0[2]
    out = np.empty((n, 5))
    for k in range(n):
        kx, ky, kz, sb, r0, r1, r2, r3 = K._propose(g0[0], g0[1], g0[2], g2, hs, r0, r1, r2, r3)
        r, r0, r1, r2, r3 = K._xoshiro(r0, r1, r2, r3)
        out[k, 0] = kx
        out[k, 1] = ky
        out[k, 2] = kz
        out[k, 3] = sb
        out[k, 4] = float(r >> K.U11) * K.INV53
    return out


def _x(k, g0, a):
    """σ̂·g with the shifted relative velocity g = g0 − a σ̂_y x̂."""
    return k[:, 0] * (g0[0] - a * k[:, 1]) + k[:, 1] * g0[1] + k[:, 2] * g0[2]


#: (g0, a): G above hs = |a|/2, G below it, no shear, and a typical USF pair
CASES = [((1.3, -0.4, 0.9), 0.8), ((0.15, 0.2, -0.1), 2.0), ((0.7, 1.1, 0.3), 0.0),
         ((-1.9, 0.6, 1.2), 0.4)]


def test_proposal_is_a_unit_vector_and_bounds_the_kernel():
    # case by case: |σ̂| = 1, the bound G μ + |a|/2 ≥ σ̂·g and ≥ 0 (so that accepting with
    # probability σ̂·g/bound is a probability)
    for g0, a in CASES:
        g0 = np.array(g0)
        d = _draw(g0, 0.5 * abs(a), 20_000, 1)
        k, sb = d[:, :3], d[:, 3]
        assert np.allclose(np.sum(k * k, axis=1), 1.0, rtol=0.0, atol=1e-12)
        assert np.all(sb >= -1e-12)
        assert np.all(_x(k, g0, a) <= sb + 1e-12 * (1.0 + sb))


def _quadrature(g0, a, m=600):
    """∫dσ̂/(4π) of Θ(x)x and of Θ(x)x f(σ̂) (f: σ̂_aσ̂_b x for the collisional transfer, x² for the
    energy loss), x = σ̂·g, by the midpoint rule on (cos θ, φ) about the z axis."""
    c = (np.arange(m) + 0.5) / m * 2.0 - 1.0
    p = (np.arange(2 * m) + 0.5) / (2 * m) * 2.0 * math.pi
    cc, pp = np.meshgrid(c, p, indexing="ij")
    s = np.sqrt(1.0 - cc * cc)
    k = np.stack([s * np.cos(pp), s * np.sin(pp), cc], axis=-1).reshape(-1, 3)
    x = _x(k, g0, a)
    w = np.maximum(x, 0.0)
    return w.mean(), {name: (w * f).mean() / w.mean() for name, f in _moments(k, x).items()}


def _moments(k, x):
    return {"xx": k[:, 0] * k[:, 0] * x, "xy": k[:, 0] * k[:, 1] * x, "yz": k[:, 1] * k[:, 2] * x,
            "zz": k[:, 2] * k[:, 2] * x, "x2": x * x}


def _zscores(k, sb, u, g0, a, hs):
    """|z| of the two-stage estimates against the quadrature: W(G)·P(accept | stage 1) against
    ⟨Θ(x)x⟩ (W with the given hs), and the means over the accepted directions of the moments."""
    w = float(_direct_w(np.linalg.norm(g0), hs))
    x = _x(k, g0, a)
    acc = x > u * sb
    mean, mom = _quadrature(g0, a)
    p = acc.mean()
    # (with a = 0 the proposal is the kernel itself: every draw is accepted)
    z = [abs(w * p - mean) / (w * math.sqrt(max(p * (1 - p), 1.0 / acc.size) / acc.size))]
    for name, f in _moments(k[acc], x[acc]).items():
        z.append(abs(f.mean() - mom[name]) / (f.std() / math.sqrt(f.size)))
    return max(z)


def _uniform_s(g0, hs, n, seed):
    # wrong: s = G μ + hs drawn uniformly on its range instead of with density ∝ s
    rng = np.random.default_rng(seed)
    g = np.linalg.norm(g0)
    s0, s1 = max(0.0, hs - g), g + hs
    mu = np.clip((s0 + rng.random(n) * (s1 - s0) - hs) / g, -1.0, 1.0)
    ph = rng.random(n) * 2.0 * math.pi
    e1 = np.cross(g0 / g, [0.3, -0.5, 0.8])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(g0 / g, e1)
    st = np.sqrt(1.0 - mu * mu)
    k = (mu[:, None] * g0 / g + (st * np.cos(ph))[:, None] * e1
         + (st * np.sin(ph))[:, None] * e2)
    return k, g * mu + hs, rng.random(n)


def test_two_stages_give_the_enskog_collision_kernel():
    # W(G) times the acceptance of the drawn directions is the collision rate ⟨Θ(σ̂·g)σ̂·g⟩ of a
    # uniform σ̂, and the accepted σ̂ carry the moments of Θ(σ̂·g)σ̂·g (collisional transfer,
    # energy loss): 200 000 draws per case against a quadrature, within 4.5σ
    n = 200_000
    worst = {"bound without the shift": 0.0, "uniform s": 0.0}
    for c, (g0, a) in enumerate(CASES):
        g0 = np.array(g0)
        hs = 0.5 * abs(a)
        d = _draw(g0, hs, n, 10 + c)
        assert _zscores(d[:, :3], d[:, 3], d[:, 4], g0, a, hs) < 4.5, (g0, a)
        # the same check on two wrong variants: the bound without the shift term (misses the
        # directions where −a σ̂_x σ̂_y makes σ̂·g positive), and a wrong density of μ
        d = _draw(g0, 0.0, n, 20 + c)
        z_shift = _zscores(d[:, :3], d[:, 3], d[:, 4], g0, a, 0.0)
        z_uniform = _zscores(*_uniform_s(g0, hs, n, 30 + c), g0, a, hs)
        worst["bound without the shift"] = max(worst["bound without the shift"], z_shift)
        worst["uniform s"] = max(worst["uniform s"], z_uniform)
    assert min(worst.values()) > 10.0, worst
