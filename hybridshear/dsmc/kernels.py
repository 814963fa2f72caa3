"""Numba kernels of the Enskog DSMC for inelastic smooth hard spheres in uniform shear flow.

The state is homogeneous in the Lagrangian frame (Montanero & Santos, Phys. Fluids 9, 2057 (1997);
PRE 54, 438 (1996)), so only the peculiar velocities ``V`` (shape (N, 3)) are stored.  Units: σ = m = 1.
One time step δt is

1. drive: the velocity rescaling left over from the previous step's collisions (anti-drag: the
   energy lost to inelasticity is given back, T → T + ΔE/(3N/2)), and for the driven runs the
   removal of the total momentum (zero up to rounding, which the rescaling would otherwise amplify
   by (1 + ζδt/2) per step) and of the momentum/energy change of the BGK-like redraws;
2. streaming: V_x → V_x − a V_y δt, exact, done in two halves with the kinetic pressure tensor
   P^k = n⟨VV⟩ sampled in between (the symmetric point of the step, so the O(δt) splitting error of
   the stress cancels);
3. collisions: NTC candidate pairs (i, j) and σ̂ (pointing from i to j), the shifted relative
   velocity g = V_i − V_j − σ a σ̂_y x̂ (the partner sits at r + σσ̂ where the flow is faster by a σ σ̂_y),
   acceptance Θ(σ̂·g)(σ̂·g)/W_max for a uniform σ̂, and the direct collision
   V_i' = V_i − b σ̂, V_j' = V_j + b σ̂ with b = (1 + α)/2 (σ̂·g).  The collisional transfer
   P^c_ab = n/(N δt) Σ σ σ̂_a b σ̂_b is summed over the step's collisions; the energy lost to
   inelasticity is Σ (1 − α²)/4 (σ̂·g)² (the rest of ΔK is the collisional viscous heating −a P^c_xy);
4. BGK-like term (drive ``bgk``): a fraction ζδt/2 of the particles redrawn from
   f0 = f_MB [1 + c S2(ξ²)] at the current temperature.

The acceptance is drawn in two stages (rejection from a pair majorant): with G = |V_i − V_j|,
μ = σ̂·(V_i − V_j)/G and h = |a|/2, σ̂·g = G μ − a σ̂_x σ̂_y ≤ G μ + h, so Θ(σ̂·g)(σ̂·g) ≤ (G μ + h)_+,
whose mean over σ̂ is W(G) = (G + h)²/(4G) for G > h (else h).  A candidate passes with
probability W(G)/W_max, W_max = W(G_max) for an adaptive majorant G_max of G; σ̂ is then drawn
with density ∝ (G μ + h)_+ and accepted with probability Θ(σ̂·g)(σ̂·g)/(G μ + h).  The product is
the acceptance above, with under a third of the candidates of a majorant of σ̂·g itself (0.2
instead of 0.66 per particle-step at δt = 0.1 mean free times).
The number of candidates per step is ½ N n σ² χ 4π W_max δt (the σ̂ integral runs over the whole
sphere), the collision frequency is then that of the Enskog operator σ² χ n ∫dV1 ∫dσ̂ Θ(σ̂·g)(σ̂·g) f.
Since T grows without bound in the driven runs, velocities, a and G_max are divided by √T whenever
T leaves [1/2, 2] (the dynamics is scale free; all outputs are ratios).

Speed: the particles are re-sorted every few steps into random groups of ~16384 (a counting sort)
and the candidates of a step are drawn within the groups; each group is streamed and collided
while it sits in cache (one pass over the velocities per step, two on a re-sort step).  The
streaming pass is vectorised (its sums reassociated); the first stage of the acceptance needs no
square root, and only the candidates that pass it (about 1 in 3) draw σ̂.  Chunks and groups run
in parallel over Numba threads, with random streams per chunk/group and partial sums combined in a
fixed order, so that results do not depend on the number of threads.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

DRIVE_NONE = 0
DRIVE_ANTIDRAG = 1
DRIVE_BGK = 2
DRIVE_CODES = {"none": DRIVE_NONE, "antidrag": DRIVE_ANTIDRAG, "bgk": DRIVE_BGK}

# --- layout of the per-chunk accumulator (sums over steps; divide by ACC_STEPS) ----------
ACC_STEPS = 0
ACC_PK = 1          # 6: P^k_ab/(nT) for xx, yy, zz, xy, xz, yz
ACC_PC = 7          # 6: P^c_ab/(nT)
ACC_LAMBDA = 13     # λ/l0 = a /(2π n σ² χ √T)
ACC_CUMULANT = 14   # c = 3<V⁴>/(5<V²>²) − 1
ACC_THETA = 15      # θ = T/(σ a)²
ACC_PXY_A2 = 16     # (P^k_xy + P^c_xy)/(n σ² a²)
ACC_COLL = 17       # collisions (count, not divided by steps)
ACC_ZETA = 18       # ζ/ν_M with ν_M = 4√π n σ² χ √T: inelastic cooling rate per collision time
ACC_NUC = 19        # measured collision frequency / ν_M
ACC_CPP = 20        # collisions per particle (sum, not divided by steps)
ACC_BGK = 21        # particles redrawn by the BGK-like term (count)
ACC_OVERMAX = 22    # candidates with |V_i − V_j| above the majorant (G_max raised)
ACC_MOMENTUM = 23   # largest |mean velocity| removed by the driven runs (rounding level), max
ACC_SIZE = 24
STATE_SIZE = 10

SQRT_PI = math.sqrt(math.pi)
U11 = np.uint64(11)
U17 = np.uint64(17)
U32 = np.uint64(32)
U45 = np.uint64(45)
U19 = np.uint64(19)
MASK32 = np.uint64(0xFFFFFFFF)
INV32 = 1.0 / 4294967296.0
INV53 = 1.0 / 9007199254740992.0


@njit(cache=True, inline="always")
def _xoshiro(s0, s1, s2, s3):
    """One step of xoshiro256+ (Blackman & Vigna 2018): (64 random bits, new state)."""
    res = s0 + s3
    t = s1 << U17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << U45) | (s3 >> U19)
    return res, s0, s1, s2, s3


def rng_state(seed: int) -> np.ndarray:
    """xoshiro256+ state from an integer seed (splitmix64, as its authors recommend)."""
    out = np.empty(4, np.uint64)
    x = int(seed) & 0xFFFFFFFFFFFFFFFF
    for k in range(4):
        x = (x + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
        out[k] = z ^ (z >> 31)
    return out


@njit(cache=True)
def seed_rng(seed):
    """Seed Numba's per-thread generator (separate from NumPy's)."""
    np.random.seed(seed)


@njit(cache=True)
def maxwellian(v, temperature):
    """Fill ``v`` with Maxwellian velocities at ``temperature``, zero total momentum, exact T."""
    n = v.shape[0]
    s = math.sqrt(temperature)
    for p in range(n):
        for k in range(3):
            v[p, k] = s * np.random.standard_normal()
    _fix_moments(v, temperature)


@njit(cache=True)
def _fix_moments(v, temperature):
    n = v.shape[0]
    mx = 0.0
    my = 0.0
    mz = 0.0
    for p in range(n):
        mx += v[p, 0]
        my += v[p, 1]
        mz += v[p, 2]
    mx /= n
    my /= n
    mz /= n
    k2 = 0.0
    for p in range(n):
        v[p, 0] -= mx
        v[p, 1] -= my
        v[p, 2] -= mz
        k2 += v[p, 0] ** 2 + v[p, 1] ** 2 + v[p, 2] ** 2
    f = math.sqrt(3.0 * n * temperature / k2)
    for p in range(n):
        v[p, 0] *= f
        v[p, 1] *= f
        v[p, 2] *= f


@njit(cache=True)
def sample_f0(temperature, c, fmax):
    """One velocity from f0 = f_MB(T) [1 + c S2(ξ²)], S2(x) = x²/2 − 5x/2 + 15/8, ξ² = V²/(2T).

    Rejection from the Maxwellian with bound ``fmax`` ≥ max(1 + c S2); negative values clip to 0.
    """
    s = math.sqrt(temperature)
    while True:
        vx = s * np.random.standard_normal()
        vy = s * np.random.standard_normal()
        vz = s * np.random.standard_normal()
        x = (vx * vx + vy * vy + vz * vz) / (2.0 * temperature)
        w = 1.0 + c * (0.5 * x * x - 2.5 * x + 1.875)
        if np.random.random() * fmax < w:
            return vx, vy, vz


#: particles per collision group (the pairs of a step are drawn within groups of about this size,
#: 384 kB of velocities: they stay in a 512 kB L2 cache; twice the groups of 8192 re-sorted half as
#: often, the same chance for a pair to meet again, 6-9 % faster at N = 1e5-1e6 on AMD EPYC)
GROUP = 16384
#: particles per chunk of the sorting pass (the unit of parallel work there)
CHUNK = 16384
#: smallest N whose passes run in parallel (below, one step is too short to share out: the threads
#: would mostly wait for each other, above all on a loaded machine); results do not depend on it
PARALLEL_MIN = 100_000
#: steps between two re-sorts into new random groups (the step count is kept in state[9])
SORT_EVERY = 8
#: columns of the per-group sums: 0–5 collisional transfer (xx, yy, zz, xy, xz, yz), 6 energy lost,
#: 7 ΔK of the collisions, 8 collisions, 9 majorant raised, 10 the group's majorant, 11–16 kinetic
#: sums Σ V_a V_b at mid-stream, 17 Σ V⁴, 18–20 total momentum after streaming
_GS = 21


@njit(cache=True, inline="always")
def _splitmix(x):
    """splitmix64 (Steele, Lea & Flood 2014): (output, next x)."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    z = x
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31)), x


@njit(cache=True, inline="always")
def _stream(seed, k, salt):
    """Independent xoshiro256+ state number k of a step (salt tells the passes apart)."""
    x = seed ^ (np.uint64(k) * np.uint64(0xD1B54A32D192ED03) + np.uint64(salt))
    s0, x = _splitmix(x)
    s1, x = _splitmix(x)
    s2, x = _splitmix(x)
    s3, x = _splitmix(x)
    return s0, s1, s2, s3


@njit(cache=True, inline="always")
def _chunk_count(c, nn, seed, u_g, cnt):
    """Count the particles of chunk c per random group (the keys are drawn again, from the same
    stream, by :func:`_chunk_scatter`: no key array is written or read)."""
    for g in range(cnt.shape[1]):
        cnt[c, g] = 0
    r0, r1, r2, r3 = _stream(seed, c, 1)
    for _p in range(c * CHUNK, min(nn, (c + 1) * CHUNK)):
        r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
        cnt[c, np.int64(((r >> U32) * u_g) >> U32)] += 1


@njit(cache=True, inline="always")
def _chunk_scatter(c, nn, seed, u_g, src, out, cnt):
    """Copy the velocities of chunk c to their group's place in ``out`` (counting sort: ``cnt``
    holds the chunk's first destination in every group)."""
    r0, r1, r2, r3 = _stream(seed, c, 1)
    for p in range(c * CHUNK, min(nn, (c + 1) * CHUNK)):
        r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
        kg = np.int64(((r >> U32) * u_g) >> U32)
        d = cnt[c, kg]
        cnt[c, kg] = d + 1
        out[d, 0] = src[p, 0]
        out[d, 1] = src[p, 1]
        out[d, 2] = src[p, 2]


@njit(cache=True, inline="always")
def _majorant(gm, hs):
    """W(G) = ½∫_{−1}^{1} dμ (Gμ + hs)_+, the mean over σ̂ of the bound (G μ + hs)_+ of
    Θ(σ̂·g)(σ̂·g), μ = σ̂·ĝ0, for a relative speed G = |V_i − V_j| and hs = |a|/2."""
    if gm > hs:
        return (gm + hs) * (gm + hs) / (4.0 * gm)
    return hs


@njit(cache=True, inline="always")
def _pair_passes(g2, y, hs, h2):
    """Whether W(G) > y (:func:`_majorant`, G² = g2, h2 = hs², y ≥ 0), decided without the square
    root: for G > hs, W > y ⇔ G² + hs² > c G with c = 4y − 2hs, ⇔ (G² + hs²)² > c² G² (for c < 0
    both hold: |c| ≤ 2hs and G² + hs² ≥ 2 hs G); for G ≤ hs, W = hs."""
    c = 4.0 * y - 2.0 * hs
    q = g2 + h2
    big = g2 > h2
    return (big & (q * q > c * c * g2)) | ((~big) & (hs > y))


@njit(cache=True, inline="always")
def _propose(dvx, dvy, dvz, g2, hs, r0, r1, r2, r3):
    """A direction σ̂ with density ∝ (G μ + hs)_+ over the sphere, μ = σ̂·ĝ0, ĝ0 = (V_i − V_j)/G,
    G² = g2: μ by inverting its linear distribution, the azimuth uniform about ĝ0.
    Returns (σ̂, G μ + hs, new random state)."""
    gg = math.sqrt(g2)
    r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
    us = float(r >> U11) * INV53
    if gg > 1e-12 * hs:
        inv = 1.0 / gg
        nx = dvx * inv
        ny = dvy * inv
        nz = dvz * inv
        # s = G μ + hs has density ∝ s on [max(0, hs − G), hs + G]
        s0 = max(0.0, hs - gg)
        s1 = gg + hs
        mu = (math.sqrt(s0 * s0 + us * (s1 * s1 - s0 * s0)) - hs) * inv
        mu = min(1.0, max(-1.0, mu))
    else:
        # G → 0: the bound is the constant hs, σ̂ uniform
        nx = 0.0
        ny = 0.0
        nz = 1.0
        mu = 2.0 * us - 1.0
    st = math.sqrt(max(0.0, 1.0 - mu * mu))
    # azimuth: (cos φ, sin φ) from a point of the unit disc by the double angle (von Neumann 1951)
    while True:
        r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
        c1 = 2.0 * float(r >> U32) * INV32 - 1.0
        c2 = 2.0 * float(r & MASK32) * INV32 - 1.0
        rho = c1 * c1 + c2 * c2
        if (rho < 1.0) & (rho > 0.0):
            break
    irho = st / rho
    cp = (c1 * c1 - c2 * c2) * irho
    sp = 2.0 * c1 * c2 * irho
    # orthonormal pair perpendicular to ĝ0 without a square root (Duff et al., JCGT 6, 1 (2017))
    sg = math.copysign(1.0, nz)
    fa = -1.0 / (sg + nz)
    fb = nx * ny * fa
    kx = mu * nx + cp * (1.0 + sg * nx * nx * fa) + sp * fb
    ky = mu * ny + cp * (sg * fb) + sp * (sg + ny * ny * fa)
    kz = mu * nz - cp * (sg * nx) - sp * ny
    return kx, ky, kz, gg * mu + hs, r0, r1, r2, r3


@njit(cache=True, inline="always")
def _stream_body(src, dst, scale, shx, shy, shz, h, out):
    """The pending drive correction V → scale (V − shift) and the two half-streams
    V_x → V_x − h V_y of the velocities ``src`` (flat x, y, z triples) into ``dst``, with the
    kinetic sums at mid-stream into out[0:7] (Σ V_a V_b: xx, yy, zz, xy, xz, yz; Σ V⁴) and the
    total momentum after streaming into out[7:10]."""
    sxx = 0.0
    syy = 0.0
    szz = 0.0
    sxy = 0.0
    sxz = 0.0
    syz = 0.0
    s4 = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    for p in range(src.shape[0] // 3):
        vy = scale * (src[3 * p + 1] - shy)
        vz = scale * (src[3 * p + 2] - shz)
        vx = scale * (src[3 * p] - shx) - h * vy
        sxx += vx * vx
        syy += vy * vy
        szz += vz * vz
        sxy += vx * vy
        sxz += vx * vz
        syz += vy * vz
        q = vx * vx + vy * vy + vz * vz
        s4 += q * q
        vx -= h * vy
        mx += vx
        my += vy
        mz += vz
        dst[3 * p] = vx
        dst[3 * p + 1] = vy
        dst[3 * p + 2] = vz
    out[0] = sxx
    out[1] = syy
    out[2] = szz
    out[3] = sxy
    out[4] = sxz
    out[5] = syz
    out[6] = s4
    out[7] = mx
    out[8] = my
    out[9] = mz


# The streaming pass vectorises (SIMD) only with its sums reassociated and with the source and
# destination either distinct or visibly the same array: two entry points.  The reassociated sums
# are still the same for every thread count (one compiled loop over the same groups).
@njit(cache=True, fastmath={"reassoc", "contract"})
def _stream_copy(src, dst, scale, shx, shy, shz, h, out):
    _stream_body(src, dst, scale, shx, shy, shz, h, out)


@njit(cache=True, fastmath={"reassoc", "contract"})
def _stream_inplace(x, scale, shx, shy, shz, h, out):
    _stream_body(x, x, scale, shx, shy, shz, h, out)


@njit(cache=True)
def _group_step(g, nn, m, seed, fresh, inp, v, gstart, gsum, scale, shx, shy, shz, h, gmax, a,
                bcoef, lcoef):
    """One step of group g, in cache: the pending drive correction and the two half-streams of its
    velocities (read from ``inp`` if ``fresh``, else from ``v``, written to ``v`` at the same
    places) with the kinetic sums between, then its NTC candidates (its share of the step's m by size) and their collisions;
    the sums into gsum[g]."""
    base = gstart[g]
    end = gstart[g + 1]
    size = end - base
    out = gsum[g, 11:21]
    if fresh:
        _stream_copy(inp.reshape(-1)[3 * base:3 * end], v.reshape(-1)[3 * base:3 * end], scale,
                     shx, shy, shz, h, out)
    else:
        _stream_inplace(v.reshape(-1)[3 * base:3 * end], scale, shx, shy, shz, h, out)
    mg = (m * end) // nn - (m * base) // nn
    r0, r1, r2, r3 = _stream(seed, g, 2)
    u_n = np.uint64(size)
    u_n1 = np.uint64(max(size - 1, 1))
    gm = gmax
    # NTC with the pair majorant W(G) (G = |V_i − V_j|): a candidate passes with probability
    # W(G)/W(G_max), then σ̂ is drawn from the bound (G μ + |a|/2)_+ ≥ Θ(σ̂·g)(σ̂·g) (since
    # σ̂·g = G μ − a σ̂_x σ̂_y and |σ̂_x σ̂_y| ≤ ½) and accepted with probability
    # Θ(σ̂·g)(σ̂·g)/(G μ + |a|/2): together Θ(σ̂·g)(σ̂·g)/W(G_max) for a uniform σ̂
    hs = 0.5 * abs(a)
    h2 = hs * hs
    wm = _majorant(gm, hs)
    cxx = 0.0
    cyy = 0.0
    czz = 0.0
    cxy = 0.0
    cxz = 0.0
    cyz = 0.0
    eloss = 0.0
    dk = 0.0
    ncoll = 0
    over = 0
    if size < 2:
        mg = 0
    for _c in range(mg):
        r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
        i = np.int64(((r >> U32) * u_n) >> U32)
        j = np.int64(((r & MASK32) * u_n1) >> U32)
        j += np.int64(j >= i) + base
        i += base
        r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
        u = float(r >> U11) * INV53
        dvx = v[i, 0] - v[j, 0]
        dvy = v[i, 1] - v[j, 1]
        dvz = v[i, 2] - v[j, 2]
        g2 = dvx * dvx + dvy * dvy + dvz * dvz
        if not _pair_passes(g2, u * wm, hs, h2):
            continue
        if g2 > gm * gm:
            gm = math.sqrt(g2)
            wm = _majorant(gm, hs)
            over += 1
        kx, ky, kz, sb, r0, r1, r2, r3 = _propose(dvx, dvy, dvz, g2, hs, r0, r1, r2, r3)
        r, r0, r1, r2, r3 = _xoshiro(r0, r1, r2, r3)
        # g = V_i − V_j − σ a σ̂_y x̂
        x = kx * (dvx - a * ky) + ky * dvy + kz * dvz
        if not x > float(r >> U11) * INV53 * sb:
            continue
        b = bcoef * x
        jx = b * kx
        jy = b * ky
        jz = b * kz
        v[i, 0] -= jx
        v[i, 1] -= jy
        v[i, 2] -= jz
        v[j, 0] += jx
        v[j, 1] += jy
        v[j, 2] += jz
        # ΔK = −b σ̂·(V_i − V_j) + b²
        dk += b * (b - (kx * dvx + ky * dvy + kz * dvz))
        cxx += kx * jx
        cyy += ky * jy
        czz += kz * jz
        cxy += kx * jy
        cxz += kx * jz
        cyz += ky * jz
        eloss += lcoef * x * x
        ncoll += 1
    gsum[g, 0] = cxx
    gsum[g, 1] = cyy
    gsum[g, 2] = czz
    gsum[g, 3] = cxy
    gsum[g, 4] = cxz
    gsum[g, 5] = cyz
    gsum[g, 6] = eloss
    gsum[g, 7] = dk
    gsum[g, 8] = ncoll
    gsum[g, 9] = over
    gsum[g, 10] = gm


@njit(cache=True, inline="always")
def _offsets(cnt, gstart):
    """Destination offsets of the counting sort, group-major with the chunks in order; the
    group starts into ``gstart``."""
    n_groups = cnt.shape[1]
    o = 0
    for g in range(n_groups):
        gstart[g] = o
        for c in range(cnt.shape[0]):
            k = cnt[c, g]
            cnt[c, g] = o
            o += k
    gstart[n_groups] = o


# The passes of a step, over chunks or groups: in parallel (prange) from PARALLEL_MIN particles,
# serially below (two small wrappers: pinning the thread count to one inside run_steps instead
# would keep it from being cached).
@njit(cache=True, parallel=True)
def _sort_parallel(nn, seed, u_g, v, w_buf, cnt, gstart):
    for c in prange(cnt.shape[0]):
        _chunk_count(c, nn, seed, u_g, cnt)
    _offsets(cnt, gstart)
    for c in prange(cnt.shape[0]):
        _chunk_scatter(c, nn, seed, u_g, v, w_buf, cnt)


@njit(cache=True)
def _sort_serial(nn, seed, u_g, v, w_buf, cnt, gstart):
    for c in range(cnt.shape[0]):
        _chunk_count(c, nn, seed, u_g, cnt)
    _offsets(cnt, gstart)
    for c in range(cnt.shape[0]):
        _chunk_scatter(c, nn, seed, u_g, v, w_buf, cnt)


@njit(cache=True, parallel=True)
def _groups_parallel(nn, m, seed, fresh, inp, v, gstart, gsum, drv):
    for g in prange(gsum.shape[0]):
        _group_step(g, nn, m, seed, fresh, inp, v, gstart, gsum, *drv)


@njit(cache=True)
def _groups_serial(nn, m, seed, fresh, inp, v, gstart, gsum, drv):
    for g in range(gsum.shape[0]):
        _group_step(g, nn, m, seed, fresh, inp, v, gstart, gsum, *drv)


def workspace(n: int) -> tuple:
    """Scratch arrays of :func:`run_steps` for ``n`` particles: the buffer the counting sort
    writes into, the chunk × group counts, the group starts and the per-group sums."""
    g = max(1, n // GROUP)
    c = max(1, -(-n // CHUNK))
    return (np.empty((n, 3)), np.zeros((c, g), np.int64), np.zeros(g + 1, np.int64),
            np.zeros((g, _GS)))


@njit(cache=True)
def run_steps(v, n_steps, state, prm, acc, rng, work):
    """Advance the DSMC by ``n_steps`` time steps, adding step averages into ``acc``.

    Every :data:`SORT_EVERY` steps the particles are re-sorted into random groups of about
    :data:`GROUP` (a counting sort), and every step draws the NTC candidate pairs within each
    group, with the per-particle candidate rate of the whole system: the Enskog operator of a
    homogeneous state does not care which particles are paired, only how often, and the frequent
    regrouping keeps them uncorrelated (a pair meets again between two re-sorts with probability
    ~ ν δt SORT_EVERY/GROUP ≈ 5e-5, the 1/N of a system of GROUP particles).  Each group is
    streamed and collided while it sits in cache, and chunks and groups run in parallel
    (``prange``).
    Every random stream is derived from the master state, the step and the chunk or group
    number, and partial sums are combined in a fixed order, so the result does not depend on the
    number of threads.

    Parameters
    ----------
    v : ndarray, shape (N, 3)
        Peculiar velocities, modified in place (their order is permuted).  Their total momentum
        must be zero.
    n_steps : int
    state : ndarray, shape (STATE_SIZE,)
        Scalars carried between calls: [a, G_max, ntc_remainder, scale, shift_x, shift_y, shift_z,
        bgk_remainder, T, steps done].  ``a`` is the shear rate in the current velocity units
        (divided by the same factor as the velocities when they are renormalised); ``G_max`` the
        majorant of the relative speed |V_i − V_j| of a candidate pair (raised when a pair
        exceeds it); ``scale``/``shift`` the pending drive correction V → scale (V − shift); ``T`` the
        temperature after that correction.
    prm : ndarray, shape (8,)
        Constants [n, chi, alpha, dt_mft, drive, c_f0, fmax_f0, renormalise].  ``dt_mft`` is δt in
        mean free times 1/ν_M, ν_M = 4√π n σ² χ √T (the Enskog collision frequency of a Maxwellian).
    acc : ndarray, shape (ACC_SIZE,)
        Accumulator, see the ``ACC_*`` offsets.
    rng : ndarray of uint64, shape (4,)
        xoshiro256+ master state (the BGK redraws use Numba's generator).
    work : tuple
        Scratch arrays from :func:`workspace`.

    Returns the kinetic energy (non-finite if the state broke).
    """
    nn = v.shape[0]
    w_buf, cnt, gstart, gsum = work
    n_chunks = cnt.shape[0]
    n_groups = cnt.shape[1]
    u_g = np.uint64(n_groups)
    par = nn >= PARALLEL_MIN and n_groups > 1
    s0, s1, s2, s3 = rng[0], rng[1], rng[2], rng[3]
    n, chi, alpha, dt_mft, c0, fmax0 = prm[0], prm[1], prm[2], prm[3], prm[5], prm[6]
    drive = int(prm[4])
    renorm = prm[7] > 0.0
    a, gmax, rem, scale, shx, shy, shz, brem, t_cur = (state[0], state[1], state[2], state[3],
                                                       state[4], state[5], state[6], state[7],
                                                       state[8])
    bcoef = 0.5 * (1.0 + alpha)
    lcoef = 0.25 * (1.0 - alpha * alpha)
    k_now = 0.0
    if n_groups == 1:
        gstart[0] = 0
        gstart[1] = nn
    tot = np.zeros(_GS)
    for _step in range(n_steps):
        seed, s0, s1, s2, s3 = _xoshiro(s0, s1, s2, s3)
        nu_m = 4.0 * SQRT_PI * n * chi * math.sqrt(t_cur)
        dt = dt_mft / nu_m
        h = 0.5 * a * dt
        # --- a random group for every particle: counted per chunk, the destination offsets
        # (group-major, chunks in order), and the scatter into the scratch buffer ----------------
        fresh = n_groups > 1 and (state[9] % SORT_EVERY == 0 or gstart[n_groups] != nn)
        if fresh:
            if par:
                _sort_parallel(nn, seed, u_g, v, w_buf, cnt, gstart)
            else:
                _sort_serial(nn, seed, u_g, v, w_buf, cnt, gstart)
        # --- the step's m NTC candidates, shared among the groups by size ------------------------
        mreal = 0.5 * nn * n * chi * 4.0 * math.pi * _majorant(gmax, 0.5 * abs(a)) * dt + rem
        m = int(mreal)
        rem = mreal - m
        # --- per group, in cache: pending drive correction, streaming in two halves with the
        # kinetic sampling between, collisions (back into v) ---------------------------------------
        drv = (scale, shx, shy, shz, h, gmax, a, bcoef, lcoef)
        if par:
            _groups_parallel(nn, m, seed, fresh, w_buf, v, gstart, gsum, drv)
        else:
            _groups_serial(nn, m, seed, fresh, w_buf, v, gstart, gsum, drv)
        # the group sums in group order (whatever the thread count); column 10 is a maximum
        tot[:] = 0.0
        for g in range(n_groups):
            for k in range(_GS):
                tot[k] += gsum[g, k]
            gmax = max(gmax, gsum[g, 10])
        acc[ACC_OVERMAX] += tot[9]
        cxx, cyy, czz, cxy, cxz, cyz, eloss, dk, ncoll = (tot[0], tot[1], tot[2], tot[3], tot[4],
                                                           tot[5], tot[6], tot[7], tot[8])
        sxx, syy, szz, sxy, sxz, syz, s4, mx, my, mz = (tot[11], tot[12], tot[13], tot[14],
                                                        tot[15], tot[16], tot[17], tot[18],
                                                        tot[19], tot[20])
        tt = (sxx + syy + szz) / (3.0 * nn)
        nt = nn * tt
        # kinetic energy after the second half-stream: Σ(vx − h vy)² = Σvx² − 2h Σvx vy + h² Σvy²
        k_now = 0.5 * (sxx - 2.0 * h * sxy + h * h * syy + syy + szz)
        acc[ACC_PK + 0] += sxx / nt
        acc[ACC_PK + 1] += syy / nt
        acc[ACC_PK + 2] += szz / nt
        acc[ACC_PK + 3] += sxy / nt
        acc[ACC_PK + 4] += sxz / nt
        acc[ACC_PK + 5] += syz / nt
        acc[ACC_CUMULANT] += 3.0 * (s4 / nn) / (5.0 * (3.0 * tt) ** 2) - 1.0
        acc[ACC_LAMBDA] += a / (2.0 * math.pi * n * chi * math.sqrt(tt))
        if a != 0.0:
            acc[ACC_THETA] += tt / (a * a)
        k_before = k_now
        k_now += dk
        # The collisional sums run over a step in which T changes by O(ζδt) (cooling, then the
        # anti-drag restores it), so they belong to the step-mean temperature t_avg.  P^c_ab/(nT)
        # is normalised with t_avg; its shear parts, used as η*_c = −(P^c_xy/nT) ν0/a with ν0 taken
        # at the sampling instant of P^k (T = tt), carry ν0(t_avg)/ν0(tt) = √(t_avg/tt); the
        # undriven P^c_xy (∝ a√T) is referred to tt by √(tt/t_avg), the rates (∝ √T) likewise.
        t_avg = (k_before + k_now) / (3.0 * nn)
        rt = math.sqrt(tt / t_avg)
        # P^c/(nT) = [n/(N δt) Σ σ σ̂_a b σ̂_b]/(n T)
        fd = 1.0 / (nn * dt * t_avg)
        fo = fd / rt
        acc[ACC_PC + 0] += cxx * fd
        acc[ACC_PC + 1] += cyy * fd
        acc[ACC_PC + 2] += czz * fd
        acc[ACC_PC + 3] += cxy * fo
        acc[ACC_PC + 4] += cxz * fo
        acc[ACC_PC + 5] += cyz * fo
        if a != 0.0:
            acc[ACC_PXY_A2] += (sxy / nn + cxy * rt / (nn * dt)) / (a * a)
        rc = math.sqrt(t_cur / t_avg)
        acc[ACC_COLL] += ncoll
        acc[ACC_CPP] += 2.0 * ncoll / nn
        acc[ACC_NUC] += 2.0 * ncoll / (nn * dt_mft) * rc
        acc[ACC_ZETA] += eloss / (1.5 * nn * t_avg * dt_mft) * rc
        acc[ACC_STEPS] += 1.0
        state[9] += 1.0
        # --- drive correction for the next pass ---------------------------------------------------
        shx = 0.0
        shy = 0.0
        shz = 0.0
        k_target = k_now
        if drive != DRIVE_NONE:
            # The total peculiar momentum is zero and collisions conserve it, but the anti-drag
            # rescaling (a factor 1 + ζδt/2 per step) would amplify its rounding error
            # exponentially: remove it (measured in the pass above, collisions do not change it).
            shx = mx / nn
            shy = my / nn
            shz = mz / nn
            k_now -= 0.5 * nn * (shx * shx + shy * shy + shz * shz)
            dm = math.sqrt(shx * shx + shy * shy + shz * shz)
            acc[ACC_MOMENTUM] = max(acc[ACC_MOMENTUM], dm)
            # anti-drag F = ζ/2 V: restore exactly the energy lost to inelasticity in this step
            k_target = k_now + eloss
        if drive == DRIVE_BGK:
            # BGK-like term: a fraction ζδt/2 of the particles redrawn from f0 at the current T
            sc = math.sqrt(k_target / k_now)
            t_now = 2.0 * k_target / (3.0 * nn)
            zdt = eloss / k_now  # ζδt = ΔE/((3/2) N T) and (3/2) N T = K
            breal = 0.5 * zdt * nn + brem
            nb = int(breal)
            brem = breal - nb
            px = 0.0
            py = 0.0
            pz = 0.0
            for _b in range(nb):
                p = int(np.random.random() * nn)
                wx, wy, wz = sample_f0(t_now, c0, fmax0)
                # stored velocities are in the units before the anti-drag rescaling
                wx /= sc
                wy /= sc
                wz /= sc
                px += wx - v[p, 0]
                py += wy - v[p, 1]
                pz += wz - v[p, 2]
                k_now += 0.5 * (wx * wx + wy * wy + wz * wz
                                - v[p, 0] ** 2 - v[p, 1] ** 2 - v[p, 2] ** 2)
                v[p, 0] = wx
                v[p, 1] = wy
                v[p, 2] = wz
            acc[ACC_BGK] += nb
            # the BGK term conserves momentum and energy on average; enforce both exactly
            k_now += 0.5 * nn * (shx * shx + shy * shy + shz * shz)
            shx += px / nn
            shy += py / nn
            shz += pz / nn
            k_now -= 0.5 * nn * (shx * shx + shy * shy + shz * shz)
        t_cur = 2.0 * k_target / (3.0 * nn)
        if renorm and (t_cur > 2.0 or t_cur < 0.5):
            # keep T of order one: divide velocities and a by √T (the dynamics is scale free)
            rn = 1.0 / math.sqrt(t_cur)
            k_target *= rn * rn
            a *= rn
            gmax *= rn
            t_cur = 1.0
        scale = math.sqrt(k_target / k_now)
    for k, x in enumerate((a, gmax, rem, scale, shx, shy, shz, brem, t_cur)):
        state[k] = x
    for k, x in enumerate((s0, s1, s2, s3)):
        rng[k] = x
    return k_now


@njit(cache=True)
def apply_pending(v, state):
    """Apply the pending drive correction V → scale (V − shift) so that ``v`` is the current state."""
    nn = v.shape[0]
    scale = state[3]
    for p in range(nn):
        v[p, 0] = scale * (v[p, 0] - state[4])
        v[p, 1] = scale * (v[p, 1] - state[5])
        v[p, 2] = scale * (v[p, 2] - state[6])
    state[3] = 1.0
    state[4] = 0.0
    state[5] = 0.0
    state[6] = 0.0


@njit(cache=True)
def marginal_histogram(v, xi_max, hist):
    """Add the particles with V_y > 0 to ``hist`` by ξ_x = V_x/√(2T) on [−xi_max, xi_max].

    Returns P^k_xy/(nT) = ⟨V_x V_y⟩/T of the same state (the normalisation of R_x^odd).
    """
    nn = v.shape[0]
    nb = hist.shape[0]
    k2 = 0.0
    sxy = 0.0
    for p in range(nn):
        k2 += v[p, 0] ** 2 + v[p, 1] ** 2 + v[p, 2] ** 2
        sxy += v[p, 0] * v[p, 1]
    t = k2 / (3.0 * nn)
    inv = 1.0 / math.sqrt(2.0 * t)
    w = 2.0 * xi_max / nb
    for p in range(nn):
        if v[p, 1] > 0.0:
            b = int(math.floor((v[p, 0] * inv + xi_max) / w))
            if 0 <= b < nb:
                hist[b] += 1.0
    return sxy / (nn * t)
