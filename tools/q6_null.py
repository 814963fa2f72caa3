"""The random-state level of Q6 measured on sheared states: what a disordered run gives.

For each state point (φ, e_n, e_t, N) one EDMD run at the Kumaran 2009 Table 2 protocol
(FCC start, 2×10⁴ + 2×10⁴ collisions per particle, 20 blocks) and, from its production blocks:

* the collision-averaged bond harmonics ȳ_6m (m = 0…6) of every block and of the whole run
  (Kumaran 2009 eqs 3.3–3.4: the average is over all collisions), split into the components that
  uniform shear allows and those it forbids.  Flow x, gradient y, vorticity z is the polar axis of
  Y_6m; the mean state is invariant under the rotation by π about z ((x, y) → (−x, −y)) and under
  z → −z, which multiply Y_6m by (−1)^m and (−1)^(6+m): only even m survive the average.  So
  Q6² = Q6_even² + Q6_odd² where Q6_odd (m = ±1, ±3, ±5, 6 of the 13 real degrees of freedom)
  is pure sampling noise — the run's own random-state level, with every correlation between bonds
  in it — and Q6_even holds the shear-induced anisotropy A of the contact distribution plus 7/6 of
  that noise.  A² = Q6_even² − (7/6) Q6_odd² (≥ 0 within noise).
* the variance factor of the bond average against independent collisions,
  g = (13/6) Q6_odd² N_coll (= 1 for N_coll independent isotropic bonds).
* a structural certificate from the final configuration that does not use Q6: the fraction of
  solid-like particles (ten Wolde, Ruiz-Montero & Frenkel, J. Chem. Phys. 104, 9932 (1996): local
  q6 vectors over neighbours within 1.4 d, a bond is solid-like when the normalised
  q6(i)·q6(j)* > 0.7, a particle when it has ≥ 7 such bonds; a liquid has a few per cent, a
  crystal most of its particles).

Each run's result document also goes into the sweep store (``--store``) under its scene hash,
like a sweep point (the N ≠ 500 points are those of Kumaran 2009 Figs 3–4).  Rows are appended to
``--out`` (CSV); points already in it are skipped, so the tool resumes.

    python tools/q6_null.py --out workflows/results/kumaran2009_table2/q6_null.csv \\
        --store workflows/results/kumaran2009_table2/store --point 0.57,0.8,1,1372 ...
"""
from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

#: columns of the output CSV
COLUMNS = ("phi", "e_n", "e_t", "n_particles", "seed", "status", "Q6", "Q6_err", "Q6_even",
           "Q6_odd", "anisotropy", "Q6_block_mean", "Q6_odd_block_rms", "n_coll", "g_factor",
           "strain", "solid_fraction", "bonds_per_particle", "cpu_s", "q6", "q6_re", "q6_im",
           "q6_im_block_rms")


def q6_parts(acc_y: np.ndarray, ncoll: float) -> tuple[float, float, float]:
    """(Q6, Q6_even, Q6_odd) of summed Y_6m accumulators (7 × (Re, Im), m = 0…6)."""
    y = np.asarray(acc_y, dtype=float).reshape(7, 2) / ncoll
    w = np.array([1.0] + [2.0] * 6)          # m and −m: |ȳ_{−m}| = |ȳ_m|
    s = w * np.sum(y ** 2, axis=1)
    even = float(np.sum(s[0::2]))
    odd = float(np.sum(s[1::2]))
    c = 4.0 * math.pi / 13.0
    return math.sqrt(c * (even + odd)), math.sqrt(c * even), math.sqrt(c * odd)


def _min_image(d: np.ndarray, box: float, delta: float) -> np.ndarray:
    """Lees–Edwards minimum image of pair separations d (…, 3) in a cubic box of edge ``box``
    (the image above is shifted by +δ in x)."""
    d = d.copy()
    ny = np.round(d[..., 1] / box)
    d[..., 1] -= ny * box
    d[..., 0] -= ny * delta
    d[..., 0] -= np.round(d[..., 0] / box) * box
    d[..., 2] -= np.round(d[..., 2] / box) * box
    return d


def solid_fraction(pos: np.ndarray, box: float, delta: float, rc: float = 1.4,
                   dot_min: float = 0.7, min_bonds: int = 7) -> tuple[float, float]:
    """Fraction of solid-like particles (ten Wolde et al. 1996) and neighbours per particle."""
    from scipy.special import sph_harm_y
    n = len(pos)
    d = _min_image(pos[None, :, :] - pos[:, None, :], box, delta)
    r = np.linalg.norm(d, axis=-1)
    i, j = np.nonzero((r < rc) & (r > 0))
    u = d[i, j] / r[i, j, None]
    theta = np.arccos(np.clip(u[:, 2], -1.0, 1.0))
    ph = np.arctan2(u[:, 1], u[:, 0])
    q = np.zeros((n, 13), dtype=complex)
    for k, m in enumerate(range(-6, 7)):
        np.add.at(q[:, k], i, sph_harm_y(6, m, theta, ph))
    nb = np.bincount(i, minlength=n).astype(float)
    q /= np.maximum(nb, 1.0)[:, None]
    qn = q / np.maximum(np.linalg.norm(q, axis=1), 1e-300)[:, None]
    dots = np.real(np.sum(qn[i] * np.conj(qn[j]), axis=1))
    xi = np.bincount(i[dots > dot_min], minlength=n)
    return float(np.mean(xi >= min_bonds)), float(np.mean(nb))


def measure(phi: float, e_n: float, e_t: float, n: int, seed: int = 1, *,
            equilibrate: float = 2e4, produce: float = 2e4, n_blocks: int = 20,
            store: Path | None = None) -> dict:
    """One run and its Q6 decomposition (module docstring); its document into ``store``."""
    from hybridshear.edmd import layout as L
    from hybridshear.edmd.simulation import Simulation
    from hybridshear.scene import Scene
    from hybridshear.sweep.point import judge_overlaps
    from hybridshear.sweep.store import Store, scene_hash
    sc = Scene(phi=phi, e_n=e_n, e_t=e_t, n_particles=n, seed=seed, equilibrate=equilibrate,
               produce=produce, n_blocks=n_blocks)
    c0 = time.process_time()
    sim = Simulation(sc)
    doc = sim.run(progress=False)
    doc = judge_overlaps(doc, 0)
    if store is not None:
        st = Store(store)
        key = scene_hash(sc.to_dict())
        if st.read(key) is None:
            st.write(key, doc)
    blocks = np.array(sim.blocks)
    tot = blocks.sum(axis=0)
    nc = float(tot[L.A_NCOLL])
    q6, ev, od = q6_parts(tot[L.A_Y6:L.A_Y6 + 14], nc)
    per = np.array([q6_parts(b[L.A_Y6:L.A_Y6 + 14], b[L.A_NCOLL]) for b in blocks])
    # planar q6 = |⟨exp 6iθ⟩| (θ in the x–z plane): (x, z) → (−x, z) and z → −z conjugate it, so
    # uniform shear allows the real part and forbids the imaginary part (noise)
    c6 = tot[L.A_Q6P:L.A_Q6P + 2] / nc
    im_b = np.array([b[L.A_Q6P + 1] / b[L.A_NCOLL] for b in blocks])
    snap = sim.snapshot()
    sf, nbp = solid_fraction(np.asarray(snap["position"]), float(sim.box[0]),
                             float(snap["le_offset"]))
    obs, err = doc.get("observables") or {}, doc.get("errors") or {}
    return {"phi": phi, "e_n": e_n, "e_t": e_t, "n_particles": n, "seed": seed,
            "status": doc.get("status"), "Q6": q6, "Q6_err": err.get("Q6"), "Q6_even": ev,
            "Q6_odd": od, "anisotropy": math.sqrt(max(ev ** 2 - 7.0 / 6.0 * od ** 2, 0.0)),
            "Q6_block_mean": float(per[:, 0].mean()),
            "Q6_odd_block_rms": float(np.sqrt(np.mean(per[:, 2] ** 2))),
            "n_coll": nc, "g_factor": 13.0 / 6.0 * od ** 2 * nc,
            "strain": (doc.get("diagnostics") or {}).get("strain"),
            "solid_fraction": sf, "bonds_per_particle": nbp,
            "cpu_s": time.process_time() - c0, "Q6_doc": obs.get("Q6"),
            "q6": float(math.hypot(*c6)), "q6_re": float(c6[0]), "q6_im": float(c6[1]),
            "q6_im_block_rms": float(np.sqrt(np.mean(im_b ** 2)))}


def _consts() -> tuple[float, float, float]:
    from hybridshear import checks as C
    return C.Q6_ANISOTROPY, C.Q6_NOISE_K, C.Q6_MIN_STRAIN


def pooled_k(rows: list[dict], store_dir: Path, solid_max: float = 0.01) -> tuple[float, float, int]:
    """Mean K of the certified disordered runs' odd parts and its upper 95 % limit (each K is
    a χ²₆/6 sample of its run's E[η²] N S)."""
    from scipy.stats import chi2
    ks = [r["_k_run"] for r in rows if r["_certified"] and math.isfinite(r["_k_run"])]
    if not ks:
        return math.nan, math.nan, 0
    m = float(np.mean(ks))
    dof = 6 * len(ks)
    return m, m * dof / float(chi2.ppf(0.05, dof)), len(ks)


def summary(csv_path: Path, store_dir: Path, solid_max: float = 0.01) -> str:
    """The null from the measured rows: per run the anisotropy A and the noise constant
    K = (13/6) Q6_odd² N S (S the production strain, from the run's document in the store), the
    runs certified disordered (solid-like fraction < ``solid_max``), and the Table 2 store's K from
    the block errors, 13 σ(Q6)² N S, by φ (the store's documents hold no odd-m part)."""
    from hybridshear.checks import production_strain
    from hybridshear.scene import Scene
    from hybridshear.sweep.store import Store, scene_hash
    st = Store(store_dir)
    lines = ["# The random-state level of Q6 in sheared flow (tools/q6_null.py)", "",
             "Each row: one EDMD run at the Table 2 protocol; Q6 split into the harmonics uniform "
             "shear allows (even m) and forbids (odd m: pure noise in a disordered state); "
             "A = √(Q6_even² − 7/6 Q6_odd²) the shear anisotropy; K = E[η²] N S the noise "
             "constant (S production strain) from the odd part of the whole run, of the blocks, "
             "and from the block error of Q6 (what the store's documents allow); solid-like: "
             "fraction of particles with ≥ 7 solid-like bonds (ten Wolde et al. 1996) in the final "
             "configuration.  The check's constants (hybridshear.checks): A = "
             f"{_consts()[0]:g} (largest A of a certified run of the state with the largest "
             f"Table 2 Q6), K = {_consts()[1]:g} (the certified runs' odd-part K pooled, upper "
             f"95 % limit), S ≥ {_consts()[2]:g}.", "",
             "| φ | e_n | e_t | N | seed | Q6 | Q6_even | Q6_odd | A | K (odd, run) | "
             "K (odd, blocks) | K (σ(Q6)) | solid-like | certified disordered (no solid-like particle, no other check fails) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    with csv_path.open() as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        sc = Scene(phi=float(r["phi"]), e_n=float(r["e_n"]), e_t=float(r["e_t"]),
                   n_particles=int(r["n_particles"]), seed=int(r["seed"]), equilibrate=2e4,
                   produce=2e4, n_blocks=20)
        doc = st.read(scene_hash(sc.to_dict())) or {}
        s = production_strain(doc) if doc else math.nan
        n = int(r["n_particles"])
        od, obr, e = float(r["Q6_odd"]), float(r["Q6_odd_block_rms"]), float(r["Q6_err"])
        k_run = 13.0 / 6.0 * od ** 2 * n * s
        k_blk = 13.0 / 6.0 * obr ** 2 * n * s / 20.0
        k_err = 13.0 * e ** 2 * n * s
        # certified: disordered (no solid-like particles) and a valid run by every other check
        from hybridshear.sweep.verdict import verdict_of
        other = [c for c in (verdict_of(doc, rejudge=True)["failed_checks"] if doc else ["none"])
                 if not c.startswith("ordering_")]
        ok = float(r["solid_fraction"]) < solid_max and not other
        r["_other"] = other
        r["_k_run"], r["_certified"], r["_s"] = k_run, ok, s
        lines.append(f"| {r['phi']} | {r['e_n']} | {r['e_t']} | {n} | {r['seed']} | "
                     f"{float(r['Q6']):.4f} | {float(r['Q6_even']):.4f} | {od:.4f} | "
                     f"{float(r['anisotropy']):.4f} | {k_run:.3g} | {k_blk:.3g} | {k_err:.3g} | "
                     f"{float(r['solid_fraction']):.3f} | "
                     f"{'yes' if ok else 'no' + (' (fails ' + ', '.join(other) + ')' if other else '')} |")
    m, hi, nk = pooled_k(rows, store_dir, solid_max)
    cert = [r for r in rows if r["_certified"]]
    lines += ["", f"Certified disordered runs: {len(cert)}; largest A {max(float(r['anisotropy']) for r in cert):.4f}; "
              f"odd-part K pooled over {nk} runs: mean {m:.3g}, upper 95 % limit {hi:.3g}."
              if cert else "", ""]
    planar = [r for r in rows if r.get("q6_im") not in (None, "")]
    if planar:
        from scipy.stats import chi2
        lines += ["Planar q6 = |⟨exp 6iθ⟩| of the same runs (real part allowed by the shear, "
                  "imaginary part forbidden: noise):", "",
                  "| φ | e_n | e_t | N | seed | q6 | Re | Im | A_q | K_q (2 Im² N S) | certified |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        kq = []
        for r in planar:
            re_, im_ = float(r["q6_re"]), float(r["q6_im"])
            k = 2.0 * im_ ** 2 * int(r["n_particles"]) * r["_s"]
            aq = math.sqrt(max(re_ ** 2 - im_ ** 2, 0.0))
            if r["_certified"]:
                kq.append(k)
            lines.append(f"| {r['phi']} | {r['e_n']} | {r['e_t']} | {r['n_particles']} | "
                         f"{r['seed']} | {float(r['q6']):.4f} | {re_:+.4f} | {im_:+.4f} | "
                         f"{aq:.4f} | {k:.3g} | {'yes' if r['_certified'] else 'no'} |")
        if kq:
            m = float(np.mean(kq))
            lines += ["", f"K_q pooled over {len(kq)} certified runs: mean {m:.3g}, upper 95 % "
                      f"limit {m * len(kq) / float(chi2.ppf(0.05, len(kq))):.3g}.", ""]
    ks: dict[tuple, list] = {}
    for _, doc in st.documents():
        sc, obs, err = doc.get("scene", {}), doc.get("observables", {}), doc.get("errors", {})
        s = production_strain(doc)
        if sc.get("n_particles") != 500 or s is None or "Q6" not in err:
            continue
        b = min((0.40, 0.45, 0.50, 0.55, 0.58, 0.60), key=lambda x: abs(x - sc["phi"])
                if sc["phi"] >= x else 9)
        ks.setdefault(b, []).append((13.0 * err["Q6"] ** 2 * 500 * s, obs["Q6"], sc))
    lines += ["", "Table 2 store (N = 500): K from the block errors by φ", "",
              "| φ from | runs | median K | max K | max at |", "|---|---|---|---|---|"]
    for b in sorted(ks):
        v = sorted(ks[b], key=lambda x: x[0])
        top = v[-1][2]
        lines.append(f"| {b:g} | {len(v)} | {np.median([x[0] for x in v]):.3g} | {v[-1][0]:.3g} "
                     f"| φ={top['phi']:g} e_n={top['e_n']:g} e_t={top['e_t']:g} |")
    return "\n".join(lines)


def _point(text: str) -> tuple[float, float, float, int]:
    try:
        p, a, t, n = text.split(",")
        return float(p), float(a), float(t), int(n)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--point {text!r} is invalid: allowed phi,e_n,e_t,N")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--out", type=Path, required=True, help="CSV of rows (appended; resumes)")
    ap.add_argument("--store", type=Path, default=None, help="sweep store for the documents")
    ap.add_argument("--point", type=_point, action="append", default=[],
                    help="phi,e_n,e_t,N (repeat)")
    ap.add_argument("--summary", action="store_true",
                    help="print the null's table from --out and --store (no runs)")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    if a.summary:
        if a.store is None:
            ap.error("--summary needs --store")
        print(summary(a.out, a.store))
        return 0
    done = set()
    if a.out.is_file():
        with a.out.open() as fh:
            done = {(float(r["phi"]), float(r["e_n"]), float(r["e_t"]), int(r["n_particles"]),
                     int(r["seed"])) for r in csv.DictReader(fh)}
    for p in a.point:
        if (*p, a.seed) in done:
            continue
        row = measure(*p, seed=a.seed, store=a.store)
        new = not a.out.is_file()
        with a.out.open("a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
        print(" ".join(f"{k}={row[k]:.4g}" if isinstance(row[k], float) else f"{k}={row[k]}"
                       for k in COLUMNS + ("Q6_doc",)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
