"""Self intermediate scattering function of a sheared flow (Kumaran 2009, eqs 3.16–3.17).

``F_s(k, t) = N⁻¹ Σ_i ⟨exp(−i k·(r_i(t) − r_i(0)))⟩`` with Lees–Edwards unwrapped positions, for k
along x (flow), y (gradient) and z (vorticity), k = 2π n / L.  Along y and z the decay is diffusive,
``F_s = F_s(k,0) exp(−D k² t)`` (eq. 3.17), and the fitted D is a cross-check of the MSD.  Along x
the mean shear advects particles: ``|F_s|`` collapses onto one curve against ``k_x γ̇ t``
(Kumaran 2009, fig. 11), given here as ``collapse``.

Along x the displacement over a lag is referred to each time origin's own box: with unwrapped
positions a particle that has crossed the y boundary n times since the first frame sits at
y_u = y + n L_y and is advected at γ̇ y_u, so averaging over later origins would dephase F_s(k_x)
by the spread of y_u (a decay growing with the run length, not a property of the flow).  The term
γ̇ t n(t0) L_y of each origin is removed:
``F_s(k_x, t) = Σ_n e^{i k_x γ̇ t n L_y} ⟨a(t0 + t) (a(t0) [n(t0) = n])*⟩``, a = e^{−i k·r_u}, the
average of a single origin started in the box, as in Kumaran 2009.
"""
from __future__ import annotations

import numpy as np

from hybridshear.analysis.base import (ShearAnalysisBase, block_slices, linear_fit,
                                       mean_and_error, result_property)
from hybridshear.analysis.correlate import correlation
from hybridshear.analysis.plotting import new_axes, units
from hybridshear.io.trajectory import TrajectoryError

_AXIS = {"x": 0, "y": 1, "z": 2}


class SelfISF(ShearAnalysisBase):
    """F_s(k, t) for k along x, y, z; exponential fits along y, z; the k_x γ̇ t collapse.

    Parameters
    ----------
    universe, meta
        From :func:`hybridshear.io.open_trajectory`.
    multiples : sequence of int
        k = 2π n / L_axis for each n (default n = 1).
    directions : str
        Any of "xyz".
    n_blocks : int
        Time blocks for the errors of the fitted D.
    f_min : float
        Fit ln F_s only while F_s > f_min (and within one block).

    Notes
    -----
    ``results`` holds: time, k{name: (kx,ky,kz)}, F{name: complex}, abs_F{name}, D{name}, D_err{name}, D_yy, D_zz
    (and errors, from the n = first multiple), collapse{name: {"kx_gamma_t", "abs_F"}}
    """

    needs_unwrap = True

    def __init__(self, universe, meta=None, multiples=(1,), directions: str = "xyz",
                 n_blocks: int = 5, f_min: float = 0.1, **kwargs) -> None:
        super().__init__(universe, meta, **kwargs)
        meta = self.meta  # given, or carried by the universe (universe.shear)
        bad = set(directions) - set(_AXIS)
        if bad or not directions:
            raise TrajectoryError(f"directions={directions!r} is invalid: allowed letters of xyz")
        self.multiples = tuple(int(n) for n in multiples)
        if any(n < 1 for n in self.multiples):
            raise TrajectoryError(f"multiples={multiples!r} is invalid: allowed integers >= 1")
        self.directions = directions
        self.n_blocks = int(n_blocks)
        self.f_min = float(f_min)
        L = meta.box[0]
        self.kvectors = {}
        for d in directions:
            for n in self.multiples:
                k = np.zeros(3)
                k[_AXIS[d]] = 2 * np.pi * n / L[_AXIS[d]]
                self.kvectors[f"k{d}{n}"] = k

    def _setup(self) -> None:
        self._phase = {name: np.empty((self.n_frames, self.n_particles), dtype=np.complex128)
                       for name in self.kvectors}
        sheared = self.meta.shear_rate != 0 and any(k[0] != 0 for k in self.kvectors.values())
        self._ycell = np.empty((self.n_frames, self.n_particles), dtype=np.int64) if sheared \
            else None

    def _accumulate(self, frame, i: int) -> None:
        r = frame.unwrapped
        for name, k in self.kvectors.items():
            self._phase[name][i] = np.exp(-1j * (r @ k))
        if self._ycell is not None:  # boundary crossings in y since the first frame
            self._ycell[i] = np.floor(r[:, 1] / frame.box[1]).astype(np.int64)

    def _correlate(self, a: np.ndarray, k: np.ndarray, t: np.ndarray) -> np.ndarray:
        """⟨a(t0+t) a*(t0)⟩ over origins, each origin's advection referred to its own box."""
        if self._ycell is None or k[0] == 0:
            return correlation(a)
        ly = float(self.meta.box[0][1])
        cells = self._ycell[: a.shape[0]]
        F = np.zeros(a.shape[0], dtype=np.complex128)
        for n in np.unique(cells):
            F += np.exp(1j * k[0] * self.meta.shear_rate * t * n * ly) * correlation(
                a, np.where(cells == n, a, 0))
        return F

    def _finish(self) -> None:
        dt = self.frame_dt()
        T = self.n_frames
        t = np.arange(T) * dt
        blocks = block_slices(T, self.n_blocks)
        nb_len = blocks[0].stop - blocks[0].start
        res = self.results
        res.time = t
        res.k, res.F, res.abs_F, res.D, res.D_err, res.collapse = {}, {}, {}, {}, {}, {}
        for name, k in self.kvectors.items():
            a = self._phase[name]
            F = self._correlate(a, k, t)
            res.k[name] = k
            res.F[name] = F
            res.abs_F[name] = np.abs(F)
            axis = "xyz"[int(np.argmax(np.abs(k)))]
            k2 = float(k @ k)
            if axis == "x":
                res.collapse[name] = {"kx_gamma_t": k[0] * self.meta.shear_rate * t,
                                      "abs_F": np.abs(F)}
                continue
            above = np.nonzero(F.real[1:nb_len] <= self.f_min)[0]
            m_max = (above[0] if above.size else nb_len - 1)
            win = np.arange(1, max(m_max, 0) + 1)
            if win.size < 3:
                res.D[name], res.D_err[name] = float("nan"), float("nan")
                continue
            res.D[name] = float(-linear_fit(t[win], np.log(F.real[win]))[1] / k2)
            vals = []
            for sl in blocks:
                Fb = correlation(a[sl]).real[win]
                if np.any(Fb <= 0):
                    vals.append(np.nan)
                    continue
                vals.append(-linear_fit(t[win], np.log(Fb))[1] / k2)
            vals = np.array(vals)
            res.D_err[name] = (float(mean_and_error(vals)[1]) if np.all(np.isfinite(vals))
                               else float("nan"))
        n0 = self.multiples[0]
        for d in "yz":
            key = f"k{d}{n0}"
            if key in res.D:
                res[f"D_{d}{d}"] = res.D[key]
                res[f"D_{d}{d}_err"] = res.D_err[key]
        self._phase = self._ycell = None

    # results as properties (freud's model) ------------------------------------------------
    F = result_property(
        "F", "Complex F_s(k, t) per wave vector name (``kx1`` = k along x with n = 1, …).")
    time = result_property("time", "Lag times of :attr:`F`.")

    @staticmethod
    def describe(name: str, k: np.ndarray) -> str:
        """Legend text of a wave vector name: ``kx1`` → ``k ∥ x, k = 2π·1/L_x = 1.26/d``."""
        d, n = name[1], name[2:]
        return f"k ∥ {d}, k = 2π·{n}/L_{d} = {float(np.linalg.norm(k)):.3g}/d"

    def plot(self, ax=None):
        """F_s on linear axes (it changes sign; nothing is clipped): with shear, ``|F_s|`` along the flow
        against k_x γ̇ t (advection) in a first panel; Re F_s along the other directions against
        k² t with the fitted exp(−D k² t).  ``ax``: None or as many Axes as panels."""
        res = self.results
        t = self.time
        h = max(2, len(t) // 2)
        sheared = self.meta.shear_rate != 0
        adv = [n for n, k in res.k.items() if sheared and k[0] != 0]
        dif = [n for n in res.k if n not in adv]
        n_panels = int(bool(adv)) + int(bool(dif))
        axs = new_axes(ax, n_panels, figsize=(5.5 * n_panels, 6.0))
        u = units(self.meta.shear_rate)
        i = 0
        if adv:
            a = axs[i]
            i += 1
            for n in adv:
                a.plot(res.collapse[n]["kx_gamma_t"][:h], res.abs_F[n][:h], label=self.describe(
                    n, res.k[n]))
            a.set_xlabel("k_x γ̇ t  (k_x d × strain)")
            a.set_ylabel("|F_s(k, t)|")
            a.set_title("flow direction: advected by the shear", fontsize=10)
            a.axhline(0.0, color="0.6", lw=0.8, label="0")
            a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
        if dif:
            a = axs[i]
            for n in dif:
                k2 = float(res.k[n] @ res.k[n])
                (line,) = a.plot(t[:h] * k2, self.F[n].real[:h], label=self.describe(n, res.k[n]))
                D = res.D.get(n, float("nan"))
                if np.isfinite(D):
                    a.plot(t[:h] * k2, np.exp(-D * k2 * t[:h]), ":", lw=2,
                           color=line.get_color(), label=f"exp(−D k² t), D = {D:.3g} {u['D']}")
            a.set_xlabel("k² t  (" + ("d⁻² / γ̇" if sheared else "d⁻² × time unit") + ")")
            a.set_ylabel("Re F_s(k, t)")
            a.set_title("gradient / vorticity: diffusive decay", fontsize=10)
            a.axhline(0.0, color="0.6", lw=0.8, label="0")
            a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2)
        return axs
