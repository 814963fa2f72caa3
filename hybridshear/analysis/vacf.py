"""Velocity autocorrelation of the peculiar velocities, per component (Kumaran 2009, eq. 3.18).

``ψ_ii(t) = ⟨Δu_i(t) Δu_i(0)⟩ / ⟨Δu_i(0)²⟩`` with ``Δu = u − U(y)``, U the linear mean-velocity
profile fitted to all frames (u_x = a + b y; u_y, u_z minus their means).  Averaged over all
time origins by FFT.  The Green–Kubo integral ``∫ C_ii dt`` is returned as a check of D_ii.

The integral is a trapezoid sum over frames ``Δt`` apart, so it needs frames close enough to
follow the decay of ψ.  At short times a hard-sphere VACF decays nearly exponentially,
``ψ ≈ exp(−t/τ)`` (the Enskog result), and the trapezoid sum of an exponential is
``τ · x coth x`` with ``x = Δt/(2τ)``: biased high by ``x coth x − 1 ≈ x²/3``.  The decay time is
measured from the first lag, ``τ = −Δt / ln ψ(Δt)``, and a component whose bias would exceed
:data:`GK_MAX_BIAS` (5 %: ``Δt > 0.77 τ``, i.e. ``ψ(Δt) < 0.46``) has no Green–Kubo value (None)
and a note saying why.  Frames 1/γ̇ apart in a dense sheared flow give ψ(Δt) ≈ 0.1: the raw
integral was 7.5× the MSD value there.
"""
from __future__ import annotations

import numpy as np

from hybridshear.analysis.base import result_property, ShearAnalysisBase
from hybridshear.analysis.correlate import correlation
from hybridshear.analysis.plotting import new_axes, units
from hybridshear.io.trajectory import TrajectoryError

#: largest trapezoid bias of the Green–Kubo integral (for an exponential ψ) that is still reported
GK_MAX_BIAS = 0.05


def trapezoid_bias(dt_over_tau: float) -> float:
    """Relative excess of the trapezoid sum of ``exp(−t/τ)`` over ``τ`` for a step ``Δt``."""
    x = 0.5 * dt_over_tau
    if x < 1e-6:
        return x * x / 3.0
    if x > 350:
        return x - 1.0  # coth x = 1 to double precision
    return x / np.tanh(x) - 1.0


def decay_resolution(psi: np.ndarray) -> float:
    """``Δt/τ`` from the first lag of a normalised VACF (inf when ψ(Δt) ≤ 0)."""
    if psi.shape[0] < 2:
        return float("inf")
    p1 = float(psi[1])
    return float(-np.log(p1)) if 0.0 < p1 < 1.0 else (0.0 if p1 >= 1.0 else float("inf"))


class VACF(ShearAnalysisBase):
    """Per-component VACF of peculiar velocities.

    Notes
    -----
    ``results`` holds: time, C{xx,yy,zz} (unnormalised), psi{xx,yy,zz}, green_kubo{xx,yy,zz}
    (None where the frames do not resolve the decay), green_kubo_resolution{xx,yy,zz} (Δt/τ),
    profile (a, b)
    """

    def _setup(self) -> None:
        if not self.meta.has_velocities:
            raise TrajectoryError(f"trajectory {self.meta.path}: has no velocities (VACF)")
        self._u = np.empty((self.n_frames, self.n_particles, 3))
        self._y = np.empty((self.n_frames, self.n_particles))

    def _accumulate(self, frame, i: int) -> None:
        self._u[i] = frame.velocities
        self._y[i] = frame.positions[:, 1]

    def _finish(self) -> None:
        dt = self.frame_dt()
        T = self.n_frames
        t = np.arange(T) * dt
        y = self._y
        ux = self._u[:, :, 0]
        ym, um = y.mean(), ux.mean()
        b = float(np.mean((y - ym) * (ux - um)) / np.mean((y - ym) ** 2))
        a = float(um - b * ym)
        res = self.results
        res.time = t
        res.profile = (a, b)
        res.C, res.psi, res.green_kubo, res.green_kubo_resolution = {}, {}, {}, {}
        for k, name in enumerate(("xx", "yy", "zz")):
            du = self._u[:, :, k] - (a + b * y if k == 0 else self._u[:, :, k].mean())
            C = correlation(np.ascontiguousarray(du))
            res.C[name] = C
            res.psi[name] = C / C[0]
            r = decay_resolution(res.psi[name])
            res.green_kubo_resolution[name] = r
            bias = trapezoid_bias(r)
            if bias > GK_MAX_BIAS:
                res.green_kubo[name] = None
                tau = dt / r if r > 0 else float("inf")
                self.meta.notes.append(
                    f"Green-Kubo D_{name} not given: the VACF falls to psi({dt:.3g}) = "
                    f"{res.psi[name][1]:.3g} within one frame interval (decay time "
                    f"{tau:.3g} = {1 / r if r > 0 else 0:.2g} frame intervals); the trapezoid "
                    f"integral would be biased by {'>100' if bias > 1 else f'+{100 * bias:.0f}'} % "
                    f"(limit {100 * GK_MAX_BIAS:.0f} %): write frames at most "
                    f"{0.77 * tau:.3g} apart")
            else:
                res.green_kubo[name] = float(np.trapezoid(C[: T // 2], dx=dt))
        self._u = self._y = None

    # results as properties (freud's model) ------------------------------------------------
    psi = result_property("psi", "Normalised VACF ψ_ii(t), i = x, y, z.")
    time = result_property("time", "Lag times of :attr:`psi`.")

    def plot(self, ax=None):
        """ψ_xx, ψ_yy, ψ_zz against lag time (first quarter of the lags); returns the Axes."""
        (a,) = new_axes(ax, 1, figsize=(5.0, 4.0))
        u = units(self.meta.shear_rate)
        t = self.time
        for k, d in (("xx", "flow"), ("yy", "gradient"), ("zz", "vorticity")):
            a.plot(t, self.psi[k], label=f"ψ_{k} ({d})")
        a.axhline(0.0, color="0.6", lw=0.8, label="0")
        a.set_xlim(0, t[-1] / 4)
        a.set_xlabel(f"lag {u['time']}")
        a.set_ylabel("ψ_ii(t) = ⟨Δu_i(t) Δu_i(0)⟩ / ⟨Δu_i²⟩")
        a.set_title("velocity autocorrelation (peculiar velocities)", fontsize=10)
        a.legend(fontsize=8)
        return a
