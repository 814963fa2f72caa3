"""The homogeneous cooling state (HCS) by event-driven MD, with velocity rescaling.

At γ̇ = 0 inelastic collisions cool the gas without bound (Haff's law): left alone, T falls by
~(1 − α²)/3 per collision per particle and reaches the limits of floating point after a few
thousand collisions per particle.  Hard spheres have no energy scale, so rescaling every velocity
by one factor only changes the unit of time: the scaled velocity distribution of the HCS is
unchanged.  :class:`CoolingRun` rescales all velocities (translational and, for rough spheres,
angular by the same factor) to T = 1 every ``RESCALE_INTERVAL`` collisions per particle, and
measures per stretch between two rescalings:

* the reduced cooling rate ζ* = ζ/ν0, ζ = D/((3/2) n T) the cooling rate of the stretch (D its
  dissipation per volume and time, T its time-averaged temperature), ν0 = (16/5)√π n d² √T
  without χ (the convention of :mod:`hybridshear.theory` and of the DSMC HCS,
  :mod:`hybridshear.dsmc.simulation`, whose ζ* is the same ζ/ν0);
* the cumulant c = a2 = (3/5)⟨V⁴⟩/⟨V²⟩² − 1 of the velocities at the end of the stretch (the
  DSMC's ``cumulant`` and :func:`hybridshear.theory.enskog.sonine_c`);
* the collision frequency per particle over ν0.

The first ``equilibrate`` collisions per particle are dropped; the stretches of the ``produce``
that follow are averaged, with standard errors from ``n_blocks`` consecutive blocks.  At finite
density the EDMD velocities are correlated (ring collisions); the Enskog DSMC and the Sonine
theory are the dilute, molecular-chaos limit.
"""
from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

from hybridshear.edmd import operations as ops
from hybridshear.edmd.observables import block_values
from hybridshear.edmd.stretches import StretchRun
from hybridshear.theory import NU_CONVENTION

#: collisions per particle between two rescalings to T = 1 (T falls by ~(1 − α²)/3 in one:
#: the time average of a stretch differs from its instantaneous values by O(10⁻⁴))
RESCALE_INTERVAL = 1.0
#: columns of the HCS time series (one row per stretch)
SERIES_COLUMNS = ("collisions", "time", "T", "T_end", "zeta_star", "cumulant", "nu_over_nu0",
                  "T_rot_over_T")


def cumulant(velocities: np.ndarray) -> float:
    """a2 = (3/5)⟨V⁴⟩/⟨V²⟩² − 1 of the peculiar velocities V = v − ⟨v⟩ (3D)."""
    c = velocities - velocities.mean(axis=0)
    c2 = np.einsum("ij,ij->i", c, c)
    return float(0.6 * np.mean(c2 * c2) / np.mean(c2) ** 2 - 1.0)


class Rescale(ops.Updater):
    """Every ``RESCALE_INTERVAL`` collisions per particle: record the stretch, rescale to T = 1."""

    def __init__(self, run: "CoolingRun") -> None:
        super().__init__(ops.Periodic(collisions=RESCALE_INTERVAL))
        self.run = run

    def act(self, sim) -> None:
        self.run.stretch()


class CoolingRun(StretchRun):
    """The HCS protocol of one simulation (module docstring).

    Attributes
    ----------
    rows : list of ndarray
        One row per stretch, columns :data:`SERIES_COLUMNS`.
    rescalings : int
        Velocity rescalings done.
    """

    SERIES_COLUMNS = SERIES_COLUMNS

    def __init__(self, sim) -> None:
        super().__init__(sim)
        self.starts: list[int] = []
        self.rescalings = 0
        self._start = 0

    def stretch(self) -> None:
        """Close the stretch since the last rescaling into a row, then rescale to T = 1."""
        sim, sc = self.sim, self.scene
        acc, _ = sim.take_stretch()
        v = block_values(acc, n=self.n, volume=sim.volume, phi=sc.phi, gamma=0.0,
                         inertia=sc.inertia, rough=sc.rough)
        tt = float(v["T"])
        snap = sim.snapshot()
        vel = snap["velocity"] - snap["velocity"].mean(axis=0)
        t_end = float(np.sum(vel * vel)) / (3.0 * self.n)
        nu0 = self.nu0(tt)
        zeta = float(v["dissipation"]) / (1.5 * self.nd * tt * nu0)
        trot = float(v.get("T_rot", math.nan)) / tt if sc.rough else math.nan
        self.rows.append(np.array([2.0 * sim.collisions / self.n, sim.time, tt, t_end, zeta,
                                   cumulant(snap["velocity"]),
                                   float(v["collision_rate"]) / nu0, trot]))
        self.starts.append(self._start)
        sim.rescale_velocities(1.0 / math.sqrt(t_end), omega=sc.rough)
        self.rescalings += 1
        self._start = sim.collisions

    def run(self, progress: bool | None = None,
            operations: Iterable[ops.Operation] = ()) -> dict[str, Any]:
        """Cool for ``equilibrate + produce`` collisions per particle; return the result."""
        sim = self.sim
        sim.start_measuring()
        self._start = sim.collisions
        sim.execute([Rescale(self), ops.Stop(ops.At(sim.plan.total), reason="run length"),
                     ops.Progress(progress, desc="edmd hcs"), *operations])
        return self.result()

    # -------------------------------------------------------------------------- results --
    @property
    def window(self) -> np.ndarray:
        """The production stretches (starting at or after ``equilibrate``)."""
        return np.array(self.starts, dtype=np.int64) >= self.sim.plan.equilibrate

    def result(self) -> dict[str, Any]:
        """The result document of the HCS run."""
        sim, sc = self.sim, self.scene
        obs: dict[str, Any] = {}
        err: dict[str, Any] = {}
        nwin = self.window_rows()
        if nwin >= 2:
            obs, err = self.estimates(["zeta_star", "cumulant", "nu_over_nu0"]
                                      + (["T_rot_over_T"] if sc.rough else []))
            obs.update({"kind": "hcs", "nu_convention": NU_CONVENTION, "chi": self.chi,
                        "time_series": self.thinned_series()})
        status, reason = sim.status, sim.reason
        if status == "ok" and nwin < 2 * sc.n_blocks:
            status, reason = "failed", (f"{nwin} production stretches of {RESCALE_INTERVAL:g} "
                                        f"collisions per particle, fewer than 2 per block "
                                        f"(n_blocks={sc.n_blocks}); allowed produce >= "
                                        f"{2 * sc.n_blocks * RESCALE_INTERVAL:g}")
        diag = {"protocol": "homogeneous cooling with velocity rescaling to T = 1",
                "rescale_interval": RESCALE_INTERVAL, "rescalings": self.rescalings,
                "window_rows": nwin, "rows": len(self.rows),
                "error_method": f"{sc.n_blocks} blocks of the production stretches"}
        return self.document(obs, err, diag, status=status, reason=reason,
                             may_be_nan=("T_rot_over_T",))
