"""Enskog DSMC of inelastic smooth hard spheres in uniform shear flow: state, run loop, results.

:class:`DSMCReplica` owns one replica (velocities, shear rate in the current velocity units, RNG,
accumulators) and records a time series, one row per chunk of about half a collision per particle.
:class:`DSMCSimulation` runs the ``n_replicas`` replicas of a :class:`DSMCScene` and combines them
into the long-time η* (transient runs), the steady θ, τ_xy (undriven USF) or the cumulant (HCS),
with standard errors, and into a result document.

Reduced units follow :mod:`hybridshear.theory` (:data:`NU_CONVENTION`): ν0 = (16/5)√π n σ² √(T/m)
with no χ, a* = a/ν0, η* = −ν0 P_xy/(a n T) = η/η0.  The λ/l0 clock of the USF lecture is
λ/l0 = a/(2π n σ² χ √T) = (8/(5√π χ)) a*.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from hybridshear import stats
from hybridshear.dsmc import kernels as K
from hybridshear.dsmc.scene import DSMCScene
from hybridshear.io.observables import pressure_of, shear_stress_of
from hybridshear.checks import finish
from hybridshear.io.result import Result, cpu_seconds, make_result
from hybridshear.progress import bar as progress_bar
from hybridshear.progress import wanted
from hybridshear.theory import NU_CONVENTION, chi_cs, nu0, sonine_c

#: columns of the time series (one row per chunk, averaged over its steps)
SERIES_COLUMNS = ("collisions", "lambda_l0", "a_star", "T_over_T0", "theta",
                  "Pk_xx", "Pk_yy", "Pk_zz", "Pk_xy", "Pk_xz", "Pk_yz",
                  "Pc_xx", "Pc_yy", "Pc_zz", "Pc_xy", "Pc_xz", "Pc_yz",
                  "eta_star_kinetic", "eta_star_collisional", "eta_star", "cumulant",
                  "tau_xy", "zeta_star", "nu_over_nuM")
_PAIRS = ("xx", "yy", "zz", "xy", "xz", "yz")
_PAIR_INDEX = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
#: ξ_x range and bins of the marginal distribution φ_x
XI_MAX = 3.0
XI_BINS = 60


def _seed_for(seed: int, replica: int) -> tuple[int, int]:
    ss = np.random.SeedSequence([int(seed), int(replica)])
    a, b = ss.generate_state(2, dtype=np.uint64)
    return int(a) % (2 ** 32), int(b)


def block_error(x: np.ndarray, n_blocks: int) -> tuple[float, float]:
    """Mean and standard error of a time series from ``n_blocks`` consecutive block means."""
    return stats.block_error(x, n_blocks)


class DSMCReplica:
    """One DSMC replica of a :class:`DSMCScene`.

    Parameters
    ----------
    scene : DSMCScene
    replica : int
        Replica index; with ``scene.seed`` it fixes the random streams.
    """

    def __init__(self, scene: DSMCScene, replica: int = 0) -> None:
        self.scene = scene
        self.replica = replica
        s = scene
        self.phi = s.phi
        self.n = s.number_density
        self.chi = float(chi_cs(s.phi))
        self.alpha = s.e_n
        np_seed, x_seed = _seed_for(s.seed, replica)
        K.seed_rng(np_seed)
        self._rng = K.rng_state(x_seed)
        self._v = np.empty((s.n_particles, 3))
        K.maxwellian(self._v, 1.0)
        self._work = K.workspace(s.n_particles)
        # initial λ/l0 fixes the shear rate in units where T(0) = 1
        a0 = s.lambda_start * 2.0 * math.pi * self.n * self.chi if s.shear_rate > 0 else 0.0
        self._state = np.zeros(K.STATE_SIZE)
        self._state[0] = a0
        self._state[1] = 4.5 * math.sqrt(2.0)
        self._state[3] = 1.0
        self._state[8] = 1.0
        self._a0 = a0
        c = float(sonine_c(self.alpha))
        xs = np.array([0.0, 2.5, 40.0])
        fmax = float(np.max(1.0 + c * (0.5 * xs ** 2 - 2.5 * xs + 1.875)))
        self._prm = np.array([self.n, self.chi, self.alpha, s.dt, K.DRIVE_CODES[s.drive], c,
                              fmax, 1.0])
        self._acc = np.zeros(K.ACC_SIZE)
        # half a collision per particle per chunk, but at most ~5e7 particle-steps per kernel
        # call, so that a tiny dt still returns to Python (Ctrl-C, SIGTERM) about once a second
        self.chunk_steps = max(1, min(int(round(0.5 / s.dt)), max(1000, int(5e7 / s.n_particles))))
        self._rows: list[np.ndarray] = []
        self._collisions = 0.0          # per particle
        self._n_coll_total = 0
        self._steps = 0
        self._hist = np.zeros(XI_BINS)
        self._hist_samples = 0
        self._hist_pxy = 0.0
        self._bgk_redraws = 0
        self._overmax = 0
        self._mom_max = 0.0
        self.wall_s = 0.0

    # --- state ---------------------------------------------------------------------------
    @property
    def velocities(self) -> np.ndarray:
        """Current peculiar velocities (a copy), in units where the run keeps T of order one."""
        K.apply_pending(self._v, self._state)
        return self._v.copy()

    @property
    def temperature(self) -> float:
        """T in the current velocity units."""
        return float(self._state[8])

    @property
    def shear_rate_units(self) -> float:
        """The shear rate a in the current velocity units."""
        return float(self._state[0])

    @property
    def lambda_l0(self) -> float:
        """Current λ/l0 = a/(2π n σ² χ √T)."""
        return self.shear_rate_units / (2.0 * math.pi * self.n * self.chi
                                        * math.sqrt(self.temperature))

    @property
    def collisions_per_particle(self) -> float:
        return self._collisions

    @property
    def steps(self) -> int:
        return self._steps

    def a_star_of(self, lam):
        """a* = a/ν0 from λ/l0 (ν0 of :mod:`hybridshear.theory`, no χ)."""
        return 5.0 * math.sqrt(math.pi) * self.chi / 8.0 * np.asarray(lam)

    # --- stepping ------------------------------------------------------------------------
    def advance(self, n_steps: int) -> np.ndarray:
        """Run ``n_steps`` steps as one chunk; append and return its time-series row."""
        acc = self._acc
        acc[:] = 0.0
        t0 = time.perf_counter()
        kin = K.run_steps(self._v, int(n_steps), self._state, self._prm, acc, self._rng,
                          self._work)
        self.wall_s += time.perf_counter() - t0
        if not math.isfinite(kin):
            raise FloatingPointError("DSMC velocities became non-finite")
        ns = acc[K.ACC_STEPS]
        pk = acc[K.ACC_PK:K.ACC_PK + 6] / ns
        pc = acc[K.ACC_PC:K.ACC_PC + 6] / ns
        lam = acc[K.ACC_LAMBDA] / ns
        ast = float(self.a_star_of(lam))
        self._collisions += acc[K.ACC_CPP]
        self._n_coll_total += int(acc[K.ACC_COLL])
        self._steps += int(ns)
        self._bgk_redraws += int(acc[K.ACC_BGK])
        self._overmax += int(acc[K.ACC_OVERMAX])
        self._mom_max = max(self._mom_max, float(acc[K.ACC_MOMENTUM]))
        if ast > 0:
            ek, ec = -pk[3] / ast, -pc[3] / ast
        else:
            ek = ec = math.nan
        theta = acc[K.ACC_THETA] / ns if self._a0 > 0 else math.nan
        # τ_xy = −φ P_xy/(n σ² a²) (Montanero et al. 1999)
        tau = -self.phi * acc[K.ACC_PXY_A2] / ns if self._a0 > 0 else math.nan
        # T/T0 in physical units: T_units · (a_phys/a_units)², with a_phys ≡ a0 (T0 = 1)
        t_ratio = (self.temperature * (self._a0 / self.shear_rate_units) ** 2
                   if self._a0 > 0 else math.nan)
        row = np.array([self._collisions, lam, ast, t_ratio, theta, *pk, *pc, ek, ec, ek + ec,
                        acc[K.ACC_CUMULANT] / ns, tau,
                        acc[K.ACC_ZETA] / ns * 1.25 * self.chi,   # ζ/ν0 = (ζ/ν_M)(5/4)χ
                        acc[K.ACC_NUC] / ns])
        self._rows.append(row)
        return row

    def sample_marginal(self) -> None:
        """Add the current state to the marginal distribution φ_x (particles with V_y > 0)."""
        K.apply_pending(self._v, self._state)
        self._hist_pxy += K.marginal_histogram(self._v, XI_MAX, self._hist)
        self._hist_samples += 1

    def run(self, progress=None) -> "DSMCReplica":
        """Run this replica to the end of its scene (see :class:`DSMCScene`).

        ``progress`` is an optional callable receiving the fraction done (0–1).
        """
        s = self.scene
        cap = s.max_collisions
        if s.kind == "transient":
            lam0, lam_end = self.lambda_l0, s.lambda_end
            span = math.log(lam0 / lam_end)
            while self._collisions < cap:
                row = self.advance(self.chunk_steps)
                lam = row[1]
                if lam <= s.lambda_window:
                    self.sample_marginal()
                if progress is not None:
                    progress(min(1.0, math.log(lam0 / max(lam, 1e-300)) / span))
                if lam <= lam_end:
                    break
        else:
            total = min(cap, s.equilibrate + s.produce)
            self._produce_from = None
            while self._collisions < total:
                row = self.advance(self.chunk_steps)
                if self._collisions >= s.equilibrate:
                    if self._produce_from is None:
                        self._produce_from = len(self._rows)
                    self.sample_marginal()
                if progress is not None:
                    progress(min(1.0, self._collisions / total))
        return self

    # --- results -------------------------------------------------------------------------
    @property
    def time_series(self) -> dict[str, np.ndarray]:
        """The recorded time series, one array per :data:`SERIES_COLUMNS` name."""
        arr = np.array(self._rows) if self._rows else np.zeros((0, len(SERIES_COLUMNS)))
        return {k: arr[:, i] for i, k in enumerate(SERIES_COLUMNS)}

    @property
    def window(self) -> np.ndarray:
        """Boolean mask of the rows averaged for the long-time / steady values."""
        ts = self.time_series
        if self.scene.kind == "transient":
            return ts["lambda_l0"] <= self.scene.lambda_window
        start = getattr(self, "_produce_from", None)
        mask = np.zeros(len(ts["collisions"]), bool)
        if start is not None:
            mask[start:] = True
        return mask

    def window_mean(self, name: str) -> tuple[float, float]:
        """Mean over the averaging window and its block-average standard error."""
        x = self.time_series[name][self.window]
        return block_error(x, self.scene.n_blocks)

    @property
    def marginal(self) -> dict[str, np.ndarray]:
        """φ_x(ξ_x) for V_y > 0 (normalised to n = 1), its even/odd parts, R_x^even and R_x^odd.

        φ_x^MB = e^{−ξ²}/(2√π);  R_x^even = φ_x^even/φ_x^MB;
        R_x^odd = φ_x^odd √π n T/(φ_x^MB 2 P^k_xy) (USF lecture); both are 1 and ξ_x for the Sonine f.
        """
        edges = np.linspace(-XI_MAX, XI_MAX, XI_BINS + 1)
        xi = 0.5 * (edges[1:] + edges[:-1])
        m = max(self._hist_samples, 1)
        dens = self._hist / (m * self.scene.n_particles * (edges[1] - edges[0]))
        even = 0.5 * (dens + dens[::-1])
        odd = 0.5 * (dens - dens[::-1])
        mb = np.exp(-xi ** 2) / (2.0 * math.sqrt(math.pi))
        pxy = self._hist_pxy / m  # ⟨P^k_xy/(nT)⟩ of the sampled states
        with np.errstate(divide="ignore", invalid="ignore"):
            r_odd = odd * math.sqrt(math.pi) / (mb * 2.0 * pxy) if pxy != 0 else odd * math.nan
        return {"xi": xi, "phi_x": dens, "even": even, "odd": odd, "mb": mb,
                "R_even": even / mb, "R_odd": r_odd, "Pk_xy_over_nT": pxy,
                "samples": self._hist_samples}


class DSMCSimulation:
    """All replicas of one :class:`DSMCScene` and their combined results.

    Examples
    --------
    >>> sim = DSMCSimulation(DSMCScene(phi=0.2, e_n=0.8, n_particles=20000)).run()  # doctest: +SKIP
    >>> sim.eta_star  # doctest: +SKIP
    """

    def __init__(self, scene: DSMCScene) -> None:
        if not isinstance(scene, DSMCScene):
            raise TypeError("DSMCSimulation needs a DSMCScene")
        self.scene = scene
        self.replicas: list[DSMCReplica] = []
        self._started = time.time()
        self._cpu0 = cpu_seconds()
        self._wall0 = time.perf_counter()
        self.wall_s = 0.0
        self.cpu_s = 0.0

    def run(self, progress: bool | None = False) -> "DSMCSimulation":
        """Run every replica in turn (a bar on stderr: ``True`` always, ``None`` only when stderr
        is a terminal, ``False`` never; :mod:`hybridshear.progress`)."""
        bar = None
        if wanted(progress):
            bar = progress_bar(True, total=100 * self.scene.n_replicas, unit="%", desc="dsmc",
                               leave=False)
        for r in range(self.scene.n_replicas):
            rep = DSMCReplica(self.scene, r)
            done = [0]

            def cb(frac, done=done, base=100 * r):
                pct = int(100 * frac)
                if bar is not None and pct > done[0]:
                    bar.update(pct - done[0])
                    done[0] = pct
            rep.run(cb)
            if bar is not None and done[0] < 100:
                bar.update(100 - done[0])
            self.replicas.append(rep)
        if bar is not None:
            bar.close()
        self.wall_s = time.perf_counter() - self._wall0
        self.cpu_s = cpu_seconds() - self._cpu0
        return self

    # --- combined estimates ----------------------------------------------------------------
    def estimate(self, name: str) -> tuple[float, float]:
        """Window mean of a time-series column and its standard error.

        With ≥ 2 replicas: mean of the replica means and their standard error; with one replica:
        its block-average error (``n_blocks`` blocks).
        """
        if not self.replicas:
            raise RuntimeError("run() first")
        if len(self.replicas) == 1:
            return self.replicas[0].window_mean(name)
        vals = np.array([r.window_mean(name)[0] for r in self.replicas])
        return float(vals.mean()), float(stats.standard_error(vals))

    def estimate_of(self, series) -> tuple[float, float]:
        """Like :meth:`estimate` for a quantity derived row by row: ``series(time_series)`` gives
        its value in every row (the window is applied here)."""
        if not self.replicas:
            raise RuntimeError("run() first")
        xs = [np.asarray(series(r.time_series))[r.window] for r in self.replicas]
        if len(xs) == 1:
            return block_error(xs[0], self.scene.n_blocks)
        vals = np.array([x.mean() for x in xs])
        return float(vals.mean()), float(stats.standard_error(vals))

    # row-by-row shared observables of a steady run, in γ̇ = d = m = 1 units
    def _row_T(self, ts: dict[str, np.ndarray]) -> np.ndarray:
        """T = θ a² in every row."""
        return ts["theta"] * self.scene.shear_rate ** 2

    def _row_stress(self, ts: dict[str, np.ndarray], pre: tuple[str, ...], i: int,
                    j: int) -> np.ndarray:
        """P_ij (the parts named by the column prefixes ``pre``) = n T (P/nT) in every row."""
        q = _PAIRS[_PAIR_INDEX.index((min(i, j), max(i, j)))]
        return self.scene.number_density * self._row_T(ts) * sum(ts[p + q] for p in pre)

    def _row_shear_stress(self, ts: dict[str, np.ndarray]) -> np.ndarray:
        """−P_xy in every row."""
        return -self._row_stress(ts, ("Pk_", "Pc_"), 0, 1)

    def block_series(self) -> dict[str, list[float]]:
        """Per-block T and shear stress of a steady run's production window: the ``n_blocks``
        consecutive block means of each replica (the blocks of :func:`stats.block_error`),
        averaged over the replicas block by block; empty for the other kinds of run."""
        if self.scene.kind != "steady" or not self.replicas:
            return {}
        out: dict[str, list[float]] = {}
        for key, row in (("T", self._row_T), ("shear_stress", self._row_shear_stress)):
            per = []
            for r in self.replicas:
                x = np.asarray(row(r.time_series))[r.window]
                if x.size < self.scene.n_blocks:
                    return {}
                per.append(stats.block_means(x, self.scene.n_blocks))
            out[key] = [float(v) for v in np.mean(per, axis=0)]
        return out

    def _steady_errors(self) -> dict[str, Any]:
        """Standard errors of the shared observables of a steady run, in γ̇ = d = m = 1 units,
        each from its own row-by-row series (T = θ a², P = n T (P/nT), ν from ν/ν_M)."""
        s = self.scene
        n, chi = s.number_density, float(chi_cs(s.phi))
        temp, part = self._row_T, self._row_stress

        def rate(ts):
            return ts["nu_over_nuM"] * 4.0 * math.sqrt(math.pi) * n * chi * np.sqrt(temp(ts))

        err: dict[str, Any] = {"T": self.estimate_of(temp)[1]}
        err["pressure"] = self.estimate_of(
            lambda ts: sum(part(ts, ("Pk_", "Pc_"), i, i) for i in range(3)) / 3.0)[1]
        err["shear_stress"] = self.estimate_of(self._row_shear_stress)[1]
        err["stress"] = {
            name: [[self.estimate_of(lambda ts, i=i, j=j: part(ts, pre, i, j))[1]
                    for j in range(3)] for i in range(3)]
            for name, pre in (("total", ("Pk_", "Pc_")), ("kinetic", ("Pk_",)),
                              ("collisional", ("Pc_",)))}
        err["collision_rate"] = self.estimate_of(rate)[1]
        err["nu"] = self.estimate_of(lambda ts: 0.5 * n * rate(ts))[1]
        err["nu_star"] = self.estimate_of(
            lambda ts: 0.5 * n * rate(ts) / (s.phi ** 2 * np.sqrt(temp(ts))))[1]
        err["dissipation"] = self.estimate_of(
            lambda ts: 1.5 * n * temp(ts) * ts["zeta_star"] * nu0(n, temp(ts)))[1]
        return err

    @property
    def eta_star(self) -> dict[str, tuple[float, float]]:
        """Long-time η* and its kinetic and collisional parts, each (value, standard error)."""
        return {"total": self.estimate("eta_star"),
                "kinetic": self.estimate("eta_star_kinetic"),
                "collisional": self.estimate("eta_star_collisional")}

    @property
    def cumulant(self) -> tuple[float, float]:
        return self.estimate("cumulant")

    @property
    def theta(self) -> tuple[float, float]:
        """Steady undriven USF θ = T/(m σ² a²)."""
        return self.estimate("theta")

    @property
    def tau_xy(self) -> tuple[float, float]:
        """Steady undriven USF τ_xy = −φ P_xy/(m n σ² a²)."""
        return self.estimate("tau_xy")

    @property
    def marginal(self) -> dict[str, np.ndarray]:
        """Marginal distribution and R_x^even/odd, summed over the replicas."""
        ms = [r.marginal for r in self.replicas]
        w = np.array([m["samples"] for m in ms], float)
        out = {}
        for k in ("phi_x", "even", "odd", "R_even", "R_odd"):
            out[k] = np.average(np.array([m[k] for m in ms]), axis=0,
                                weights=w if w.sum() > 0 else None)  # no samples: plain mean
        out["xi"], out["mb"] = ms[0]["xi"], ms[0]["mb"]
        return out

    def result(self) -> Result:
        """The result (schema ``hybridshear.result/1``); steady runs fill the shared observables
        (T, pressure, shear_stress, stress and its parts, collision_rate, nu, dissipation) with
        errors."""
        s = self.scene
        keys = ["eta_star", "eta_star_kinetic", "eta_star_collisional", "a_star", "lambda_l0",
                "cumulant", "zeta_star", "nu_over_nuM", "theta", "tau_xy"]
        obs: dict[str, Any] = {}
        err: dict[str, Any] = {}
        if s.kind != "steady":
            # θ and τ_xy are the steady undriven USF's: in a transient T (so θ) grows without
            # bound, and the window mean of a growing θ is no steady value (kept in the series)
            keys = keys[:-2]
        for k in keys:
            v, e = self.estimate(k)
            obs[k], err[k] = v, e
        comps = {}
        for part, pre in (("kinetic", "Pk_"), ("collisional", "Pc_")):
            m = np.zeros((3, 3))
            for q, (i, j) in zip(_PAIRS, _PAIR_INDEX):
                m[i, j] = m[j, i] = self.estimate(pre + q)[0]
            comps[part] = m
        comps["total"] = comps["kinetic"] + comps["collisional"]
        obs["stress_over_nT"] = {k: v.tolist() for k, v in comps.items()}
        obs["nu_convention"] = NU_CONVENTION
        obs["kind"] = s.kind
        obs["chi"] = float(chi_cs(s.phi))
        if s.kind == "steady":
            # units γ̇ = d = m = 1: T = θ a², stress = (P/nT) n T
            th = obs["theta"] * s.shear_rate ** 2
            obs["T"] = th
            obs["stress"] = {k: (v * s.number_density * th).tolist() for k, v in comps.items()}
            nu_c = obs["nu_over_nuM"] * 4.0 * math.sqrt(math.pi) * s.number_density * obs[
                "chi"] * math.sqrt(th)
            obs["collision_rate"] = nu_c
            obs["nu"] = 0.5 * s.number_density * nu_c
            obs["nu_star"] = obs["nu"] / (s.phi ** 2 * math.sqrt(th))
            # the shared observables (hybridshear.io.observables) from the tensor, errors from
            # the rows: shear_stress = −P_xy = −stress.total[0][1] > 0
            tot = obs["stress"]["total"]
            obs["pressure"] = pressure_of(tot)
            obs["shear_stress"] = shear_stress_of(tot)
            # energy lost to inelasticity per volume and time, (3/2) n T ζ with ζ = ζ* ν0
            obs["dissipation"] = 1.5 * s.number_density * th * obs["zeta_star"] * float(
                nu0(s.number_density, th))
            err.update(self._steady_errors())
        mg = self.marginal
        obs["marginal"] = {k: np.asarray(v).tolist() for k, v in mg.items()}
        rep0 = self.replicas[0].time_series
        step = max(1, len(rep0["collisions"]) // 200)
        obs["time_series"] = {k: v[::step].tolist() for k, v in rep0.items()}
        coll = sum(r._n_coll_total for r in self.replicas)
        steps = sum(r.steps for r in self.replicas)
        cost = {"wall_s": self.wall_s, "cpu_s": self.cpu_s, "collisions": coll,
                "collisions_per_s": coll / max(self.wall_s, 1e-12), "steps": steps,
                "ns_per_particle_step": 1e9 * sum(r.wall_s for r in self.replicas)
                / max(steps * s.n_particles, 1)}
        diag = {"replicas": len(self.replicas),
                "collisions_per_particle": [r.collisions_per_particle for r in self.replicas],
                "window_rows": [int(r.window.sum()) for r in self.replicas],
                "bgk_redraws": sum(r._bgk_redraws for r in self.replicas),
                "majorant_raised": sum(r._overmax for r in self.replicas),
                "max_mean_velocity_removed": max(r._mom_max for r in self.replicas),
                "error_method": "replicas" if len(self.replicas) > 1 else
                f"{s.n_blocks} blocks of the window"}
        blocks = self.block_series()
        if blocks:  # per-block series for the steady-state and decorrelation checks
            diag["blocks"] = blocks
        scene = s.to_dict()
        return finish(make_result("dsmc", scene, obs, err, diag, cost, started=self._started))
