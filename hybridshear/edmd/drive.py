"""The driven uniform shear flow of the USF lecture by event-driven MD: the anti-drag run and its η*.

:class:`DrivenRun` runs a :class:`~hybridshear.edmd.simulation.Simulation` whose scene has
``drive = "antidrag"`` (:class:`~hybridshear.edmd.scene.EDMDScene`, whose docstring gives the
protocol) and turns its time series into the long-time shear viscosity.

Reduced units are those of :mod:`hybridshear.theory` and of the DSMC
(:mod:`hybridshear.dsmc.simulation`): ν0 = (16/5)√π n d² √T (no χ), a* = γ̇/ν0,
η* = −ν0 P_xy/(γ̇ n T) = η/η0 with its kinetic and collisional parts from P^k and P^c, and the
clock λ/l0 = γ̇/(2π n d² χ √T) = (8/(5√π χ)) a*.  Each row of the time series is one stretch of
about half a collision per particle (whole drive intervals); P, T and the collision counts of a row
are exact time integrals over it (:mod:`hybridshear.edmd.observables`).
"""
from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

from hybridshear.edmd import layout as L
from hybridshear.edmd import operations as ops
from hybridshear.edmd.observables import block_values, energy_budget
from hybridshear.edmd.stretches import StretchRun
from hybridshear.stats import block_error
from hybridshear.theory import NU_CONVENTION

#: columns of the time series (one row per stretch of ~``ROW_COLLISIONS`` collisions per particle)
SERIES_COLUMNS = ("collisions", "time", "T", "T_over_T0", "lambda_l0", "a_star",
                  "Pk_xx", "Pk_yy", "Pk_zz", "Pk_xy", "Pc_xx", "Pc_yy", "Pc_zz", "Pc_xy",
                  "eta_star_kinetic", "eta_star_collisional", "eta_star", "zeta_star",
                  "nu_over_nuM")
#: collisions per particle in one time-series row (the DSMC's chunk is about the same)
ROW_COLLISIONS = 0.5


def block_mean(x: np.ndarray, n_blocks: int) -> tuple[float, float]:
    """Mean and standard error of a series from ``n_blocks`` consecutive block means (as the DSMC's
    :func:`hybridshear.dsmc.simulation.block_error`)."""
    return block_error(x, n_blocks)


class AntiDrag(ops.Updater):
    """The anti-drag drive as an updater: every ``drive_interval`` collisions per particle
    (counted from the start of the driven phase) the peculiar velocities are rescaled to give
    back the energy dissipated since the last rescaling; every ``per_row`` rescalings the
    stretch is closed into a time-series row of the :class:`DrivenRun`, which may then stop."""

    def __init__(self, run: "DrivenRun", start: int) -> None:
        super().__init__(ops.Periodic(collisions=run.scene.drive_interval, start=start))
        self.run = run
        self.count = 0
        self.lost0 = 0.0
        self.row_end = start

    def attach(self, sim) -> None:
        super().attach(sim)
        self.lost0 = sim.dissipated

    def act(self, sim) -> None:
        run = self.run
        lost = sim.dissipated - self.lost0
        run.drv[0] += 1.0
        run.drv[1] += sim.rescale_velocities(gain=lost)
        run.drv[2] += lost
        self.count += 1
        if self.count % run.per_row == 0:
            run.close_row()
            self.row_end = sim.collisions
            run.check_end()
        self.lost0 = sim.dissipated

    def finish(self, sim, completed: bool) -> None:
        if sim.status != "ok" and sim.collisions > self.row_end:
            self.run.close_row()  # the stretch up to the failure


class DrivenRun(StretchRun):
    """The anti-drag transient of one simulation (melt, reset to λ/l0 = lambda_start, drive).

    Runs on the public surface of :class:`~hybridshear.edmd.simulation.Simulation` (its run
    loop, :meth:`~hybridshear.edmd.simulation.Simulation.rescale_velocities`,
    :meth:`~hybridshear.edmd.simulation.Simulation.take_stretch`); the drive itself is the
    :class:`AntiDrag` updater.

    Attributes
    ----------
    rows : list of ndarray
        The time series, columns :data:`SERIES_COLUMNS`.
    drv : ndarray
        [rescalings, energy injected, energy lost to inelasticity] of the driven phase.
    fed : float
        Energy fed in by the shear over the driven phase, −γ̇ (Σ∫c_x c_y dt + Σ r_y J_x).
    energy_start : float
        Peculiar kinetic energy at the start of the driven phase (after the reset).
    """

    SERIES_COLUMNS = SERIES_COLUMNS

    def __init__(self, sim) -> None:
        super().__init__(sim)
        sc = self.scene
        self.interval = max(1, int(round(sc.drive_interval * self.n / 2)))
        self.per_row = max(1, int(round(ROW_COLLISIONS / sc.drive_interval)))
        self.drv = np.zeros(3)
        self.fed = 0.0
        self.energy_start = math.nan
        self.t0 = math.nan
        self.coll_start = 0
        self.melt_T = math.nan
        self.window_acc = np.zeros(L.N_ACC)

    # ---------------------------------------------------------------------------- clock --
    def lambda_of(self, temperature: float) -> float:
        """λ/l0 = γ̇/(2π n χ √T)."""
        return self.scene.shear_rate / (2.0 * math.pi * self.nd * self.chi * math.sqrt(temperature))

    # ------------------------------------------------------------------------------ run --
    def melt_and_reset(self, extra: Iterable[ops.Operation] = ()) -> None:
        """The undriven melting phase (``equilibrate`` collisions per particle), then the peculiar
        velocities scaled to λ/l0 = ``lambda_start``; measurement starts."""
        sim = self.sim
        sim.execute([ops.Stop(ops.At(sim.plan.equilibrate), reason="melted"), *extra])
        if sim.status != "ok":
            return
        t_now = 2.0 * sim.kinetic_energy() / (3.0 * self.n)
        self.melt_T = t_now
        sqrt_t0 = self.scene.shear_rate / (2.0 * math.pi * self.nd * self.chi
                                           * self.scene.lambda_start)
        sim.rescale_velocities(sqrt_t0 / math.sqrt(t_now))
        sim.start_measuring()
        self.energy_start = sim.kinetic_energy()
        self.t0 = 2.0 * self.energy_start / (3.0 * self.n)
        self.coll_start = sim.collisions

    def close_row(self) -> np.ndarray:
        """Close the stretch since the last row into a time-series row (and the window sums)."""
        sim = self.sim
        acc, _ = sim.take_stretch()
        row = self.row_of(acc, sim.time)
        fed, _ = energy_budget(acc, self.scene.shear_rate)
        self.fed += fed
        if row[4] <= self.scene.lambda_window:
            self.window_acc += acc
        self.rows.append(row)
        return row

    def check_end(self) -> None:
        """Stop at λ/l0 ≤ ``lambda_end``; fail after ``produce`` collisions per particle."""
        sim, sc = self.sim, self.scene
        lam = self.rows[-1][4]
        if lam <= sc.lambda_end:
            sim.request_stop(self)
        elif sim.collisions - self.coll_start >= int(round(sc.produce * self.n / 2)):
            sim.fail(f"lambda/l0 = {lam:.4g} had not reached lambda_end = {sc.lambda_end:.4g} "
                     f"after produce = {sc.produce:g} collisions per particle")
            sim.request_stop(self)

    def row_of(self, acc: np.ndarray, now: float) -> np.ndarray:
        """One time-series row from the accumulators of a stretch."""
        sc = self.scene
        v = block_values(acc, n=self.n, volume=self.sim.volume, phi=sc.phi, gamma=sc.shear_rate,
                         inertia=sc.inertia, rough=False)
        tt = float(v["T"])
        nt = self.nd * tt
        pk = 0.5 * (v["stress_kinetic"] + v["stress_kinetic"].T) / nt
        pc = 0.5 * (v["stress_collisional"] + v["stress_collisional"].T) / nt
        nu0 = self.nu0(tt)
        ast = sc.shear_rate / nu0
        ek = -pk[0, 1] / ast
        ec = -pc[0, 1] / ast
        zeta = float(v["dissipation"]) / (1.5 * nt * nu0)
        nu_m = 4.0 * math.sqrt(math.pi) * self.nd * self.chi * math.sqrt(tt)
        coll = 2.0 * (self.sim.collisions - self.coll_start) / self.n
        return np.array([coll, now, tt, tt / self.t0, self.lambda_of(tt), ast,
                         pk[0, 0], pk[1, 1], pk[2, 2], pk[0, 1], pc[0, 0], pc[1, 1], pc[2, 2],
                         pc[0, 1], ek, ec, ek + ec, zeta, float(v["collision_rate"]) / nu_m])

    def progress_fraction(self, sim) -> int:
        """Percent of the λ/l0 clock done (log scale)."""
        sc = self.scene
        if not self.rows:
            return 0
        lam = self.rows[-1][4]
        span = math.log(sc.lambda_start / sc.lambda_end)
        return int(100 * min(1.0, math.log(sc.lambda_start / max(lam, 1e-300)) / span))

    def run(self, progress: bool | None = None,
            operations: Iterable[ops.Operation] = ()) -> dict[str, Any]:
        """Melt, reset and drive until λ/l0 ≤ ``lambda_end``; return the result document."""
        sim = self.sim
        extra = list(operations)
        self.melt_and_reset([ops.Progress(progress, desc="edmd melt"), *extra])
        if sim.status == "ok":
            bar = ops.Progress(progress, total=100, value=self.progress_fraction,
                               desc="edmd antidrag", unit="%")
            sim.execute([AntiDrag(self, self.coll_start), bar, *extra])
        return self.result()

    # -------------------------------------------------------------------------- results --
    @property
    def window(self) -> np.ndarray:
        """The rows averaged for the long-time values: λ/l0 ≤ ``lambda_window``."""
        return self.time_series["lambda_l0"] <= self.scene.lambda_window

    def window_order(self) -> tuple[float, float]:
        """Bond order Q6 and q6 over all collisions of the window (Kumaran 2009, eqs 3.2–3.4)."""
        if self.window_acc[L.A_NCOLL] <= 0:
            return math.nan, math.nan
        sc = self.scene
        v = block_values(self.window_acc, n=self.n, volume=self.sim.volume, phi=sc.phi,
                         gamma=sc.shear_rate, inertia=sc.inertia, rough=False)
        return float(v["Q6"]), float(v["q6"])

    @property
    def eta_star(self) -> dict[str, tuple[float, float]]:
        """Long-time η* and its kinetic and collisional parts, each (value, standard error)."""
        return {"total": self.estimate("eta_star"),
                "kinetic": self.estimate("eta_star_kinetic"),
                "collisional": self.estimate("eta_star_collisional")}

    def result(self) -> dict[str, Any]:
        """The result document of the driven run."""
        sim = self.sim
        sc = self.scene
        obs: dict[str, Any] = {}
        err: dict[str, Any] = {}
        nwin = self.window_rows()
        if nwin >= 2:
            obs, err = self.estimates(("eta_star", "eta_star_kinetic", "eta_star_collisional",
                                       "a_star", "lambda_l0", "zeta_star", "nu_over_nuM"))
            comps = {}
            for part, pre in (("kinetic", "Pk_"), ("collisional", "Pc_")):
                m = np.zeros((3, 3))
                for q, (i, j) in zip(("xx", "yy", "zz", "xy"), ((0, 0), (1, 1), (2, 2), (0, 1))):
                    m[i, j] = m[j, i] = self.estimate(pre + q)[0]
                comps[part] = m
            comps["total"] = comps["kinetic"] + comps["collisional"]
            obs["stress_over_nT"] = {k: v.tolist() for k, v in comps.items()}
            obs["Q6"], obs["q6"] = self.window_order()
            obs.update({"nu_convention": NU_CONVENTION, "kind": "transient", "chi": self.chi,
                        "time_series": self.thinned_series()})
        status, reason = sim.status, sim.reason
        if status == "ok" and nwin < 2:
            status, reason = "failed", "fewer than two time-series rows in the lambda/l0 window"
        diag = {
            "drive": sc.drive, "drive_interval": sc.drive_interval,
            "drive_interval_collisions": self.interval, "rescalings": int(self.drv[0]),
            "energy_injected": float(self.drv[1]), "energy_lost": float(self.drv[2]),
            "energy_fed_by_shear": self.fed, "energy_start": self.energy_start,
            "T_melt": self.melt_T, "T_start": self.t0, "window_rows": nwin,
            "rows": len(self.rows), "error_method": f"{sc.n_blocks} blocks of the window",
            "driven_collisions_per_particle": 2.0 * (sim.collisions - self.coll_start) / self.n,
        }
        return self.document(obs, err, diag, status=status, reason=reason)
