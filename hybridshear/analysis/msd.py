"""Mean square displacements and the self-diffusion tensor of a sheared flow (Kumaran 2009, §3).

Non-affine route (Foss & Brady 1999; Kumaran 2009, eqs 3.9–3.14): subtract the affine displacement
accumulated along the path, ``x^a(t) = x(0) + Σ Δx^a`` with ``Δx^a = γ̇ Δt (y_i + y_f)/2`` per free
flight (eq. 3.9 is this trapezoid), then

    ⟨(x − x^a)²⟩ = 2 D_xx t,  ⟨(x − x^a)(y − y0)⟩ = 2 D_xy t,  ⟨Δy²⟩ = 2 D_yy t,  ⟨Δz²⟩ = 2 D_zz t.

The EDMD engine stores the exact path sum (``nonaffine_displacement``); for other trajectories it
is rebuilt from the frames with the trapezoid rule (exact for straight flights between frames).

Raw route (Dufty 1984; Kumaran 2009, eqs 3.5–3.8): with the mean flow at the start subtracted,
``Δx = x(t) − x(0) − γ̇ y(0) t``, a Brownian particle advected by the shear gives

    ⟨Δx²⟩ = 2 D_xx t + 2 D_xy γ̇ t² + (2/3) D_yy γ̇² t³,   ⟨Δx Δy⟩ = 2 D_xy t + D_yy γ̇ t².

(The transcription of eq. 3.5 prints ``D_xy γ̇ t²``; integrating dX = γ̇ Y dt + dW_x with
⟨W_x W_y⟩ = 2 D_xy t gives the factor 2, as in Foss & Brady 1999, and is what is fitted here.)
It is a cross-check: the t³ term dominates at long times.

Both are averaged over all time origins by FFT; standard errors come from the scatter of the fits
over ``n_blocks`` contiguous time blocks.
"""
from __future__ import annotations

import numpy as np

from hybridshear.analysis.base import (ShearAnalysisBase, block_slices, lag_window, linear_fit,
                                       mean_and_error, result_property)
from hybridshear.analysis.correlate import correlation, displacement_correlation, origin_mean
from hybridshear.analysis.plotting import new_axes, units
from hybridshear.io.trajectory import TrajectoryError

_COMPONENTS = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1)}


def _trapezoid_cumulative(y: np.ndarray, dt: float) -> np.ndarray:
    """∫_0^t y dt' on the frame grid (trapezoid), same shape as ``y`` (first row 0)."""
    out = np.zeros_like(y)
    np.cumsum(0.5 * dt * (y[1:] + y[:-1]), axis=0, out=out[1:])
    return out


class ShearMSD(ShearAnalysisBase):
    """Non-affine MSD tensor, diffusion tensor D (xx, yy, zz, xy) with errors, and the raw MSD.

    Parameters
    ----------
    universe, meta
        From :func:`hybridshear.io.open_trajectory`.
    n_blocks : int
        Time blocks for the standard errors (the fits use lags within one block).
    fit_range : (float, float), optional
        Lag times [tmin, tmax] of the linear fits; default 10 %–50 % of a block.
    raw : bool
        Also compute the raw MSD (Dufty 1984) and fit eqs 3.5–3.6.
    use_stored_nonaffine : bool
        Use the engine's non-affine displacement when the file has it (else rebuild from frames).
    remove_drift : bool
        Subtract the particle-averaged non-affine displacement of each frame.

    Notes
    -----
    ``results`` holds: time, msd{xx,yy,zz,xy}, D{…}, D_err{…}, D_blocks{…}, fit_range,
    raw{xx,xy}, D_raw{xx,xy,yy,xy_cross,yy_cross}, D_raw_err, flow_intercept, source
    """

    needs_unwrap = True

    def __init__(self, universe, meta=None, n_blocks: int = 5,
                 fit_range: tuple[float, float] | None = None, raw: bool = True,
                 use_stored_nonaffine: bool = True, remove_drift: bool = True, **kwargs) -> None:
        super().__init__(universe, meta, **kwargs)
        meta = self.meta  # given, or carried by the universe (universe.shear)
        self.n_blocks = int(n_blocks)
        if fit_range is not None and not (0 <= fit_range[0] < fit_range[1]):
            raise TrajectoryError(f"fit_range={tuple(fit_range)} is invalid: allowed "
                                  "0 <= tmin < tmax")
        self.fit_range = fit_range
        self.raw = bool(raw)
        self.use_stored = bool(use_stored_nonaffine) and meta.has_nonaffine
        self.remove_drift = bool(remove_drift)

    def _setup(self) -> None:
        T, N = self.n_frames, self.n_particles
        self._U = np.empty((T, N, 3))
        self._na = np.empty((T, N, 3)) if self.use_stored else None

    def _accumulate(self, frame, i: int) -> None:
        self._U[i] = frame.unwrapped
        if self._na is not None:
            self._na[i] = frame.nonaffine

    # ----------------------------------------------------------------------------------------
    def _finish(self) -> None:
        dt = self.frame_dt()
        g = self.meta.shear_rate
        T = self.n_frames
        t = np.arange(T) * dt
        X, Y, Z = (np.ascontiguousarray(self._U[:, :, k]) for k in range(3))
        # mean flow u_x = γ̇ y + c: c from the particle-averaged non-affine drift over the run
        c = float(np.mean(X[-1] - X[0] - g * np.trapezoid(Y, dx=dt, axis=0)) / t[-1])
        if self._na is not None:
            na = self._na - self._na[0]
            self.results.source = "engine"
        else:
            na = np.empty_like(self._U)
            na[:, :, 0] = X - X[0] - g * _trapezoid_cumulative(Y, dt) - c * t[:, None]
            na[:, :, 1] = Y - Y[0]
            na[:, :, 2] = Z - Z[0]
            self.results.source = "frames"
        if self.remove_drift:
            na -= na.mean(axis=1, keepdims=True)
        comp = [np.ascontiguousarray(na[:, :, k]) for k in range(3)]
        del na

        def msd_set(sl: slice) -> dict[str, np.ndarray]:
            out = {}
            for key, (a, b) in _COMPONENTS.items():
                out[key] = displacement_correlation(comp[a][sl], None if a == b else comp[b][sl])
            return out

        blocks = block_slices(T, self.n_blocks)
        nb_len = blocks[0].stop - blocks[0].start
        win = lag_window(nb_len, dt, self.fit_range)
        full = msd_set(slice(0, T))
        blk = [msd_set(sl) for sl in blocks]
        tw = t[win]
        r = self.results
        r.time = t
        r.msd = full
        r.fit_range = (float(tw[0]), float(tw[-1]))
        r.D, r.D_err, r.D_blocks = {}, {}, {}
        for key in _COMPONENTS:
            r.D[key] = float(linear_fit(tw, full[key][win])[1] / 2)
            vals = np.array([linear_fit(tw, b[key][win])[1] / 2 for b in blk])
            r.D_blocks[key] = vals
            r.D_err[key] = float(mean_and_error(vals)[1])
        r.flow_intercept = c
        if self.raw:
            Xp = X - c * t[:, None]
            Xp -= Xp.mean(axis=0)
            del X

            def raw_set(sl: slice) -> dict[str, np.ndarray]:
                xs, ys = Xp[sl], Y[sl]
                n, m = xs.shape[1], xs.shape[0]
                tl = np.arange(m) * dt
                y0sq = origin_mean(np.einsum("ti,ti->t", ys, ys), n)
                dx_y0 = correlation(xs, ys) - origin_mean(np.einsum("ti,ti->t", xs, ys), n)
                y0_dy = correlation(ys) - y0sq
                xx = displacement_correlation(xs) - 2 * g * tl * dx_y0 + g * g * tl ** 2 * y0sq
                xy = displacement_correlation(xs, ys) - g * tl * y0_dy
                return {"xx": xx, "xy": xy}

            def raw_fit(d: dict[str, np.ndarray]) -> dict[str, float]:
                cx = linear_fit(tw, d["xx"][win], 3)
                cy = linear_fit(tw, d["xy"][win], 2)
                res = {"xx": cx[1] / 2}
                if g != 0:
                    res.update(xy=cx[2] / (2 * g), yy=1.5 * cx[3] / g ** 2, yy_cross=cy[2] / g)
                res["xy_cross"] = cy[1] / 2
                return res

            rfull = raw_set(slice(0, T))
            r.raw = rfull
            r.D_raw = {k: float(v) for k, v in raw_fit(rfull).items()}
            bvals = [raw_fit(raw_set(sl)) for sl in blocks]
            r.D_raw_err = {k: float(mean_and_error(np.array([b[k] for b in bvals]))[1])
                           for k in r.D_raw}
        self._U = self._na = None

    # results as properties (freud's model) ------------------------------------------------
    D = result_property(
        "D", "Diffusion tensor components D_xx, D_yy, D_zz, D_xy (non-affine route).")
    D_err = result_property("D_err", "Standard errors of :attr:`D` (scatter over time blocks).")
    msd = result_property("msd", "Non-affine MSD components against :attr:`time`.")
    time = result_property("time", "Lag times of :attr:`msd`.")

    def plot(self, ax=None):
        """MSD components against lag time (log–log), the fitted 2 D t lines and, if computed,
        the raw ⟨Δx²⟩ (Dufty 1984); returns the Axes."""
        (a,) = new_axes(ax, 1, figsize=(5.5, 4.2))
        u = units(self.meta.shear_rate)
        t, msd, D = self.time, self.msd, self.D
        h = max(3, len(t) // 2)  # longer lags have few time origins
        names = {"xx": "⟨(Δx − Δx_affine)²⟩ (flow, non-affine)", "yy": "⟨Δy²⟩ (gradient)",
                 "zz": "⟨Δz²⟩ (vorticity)"}
        tw = np.array(self.results.fit_range)
        for k, name in names.items():
            (line,) = a.plot(t[1:h], msd[k][1:h], label=name)
            a.plot(tw, 2 * D[k] * tw, ":", lw=2, color=line.get_color(),
                   label=f"fit 2 D_{k} t, D_{k} = {D[k]:.3g} {u['D']}")
        if "raw" in self.results:
            a.plot(t[1:h], self.results.raw["xx"][1:h], "--", color="0.4",
                   label="raw ⟨Δx²⟩, Δx = x(t)−x(0)−γ̇y(0)t (Dufty 1984)")
        a.set_xscale("log")
        a.set_yscale("log", nonpositive="mask")
        a.set_xlabel(f"lag {u['time']}")
        a.set_ylabel("mean square displacement / d²")
        a.set_title("mean square displacements", fontsize=10)
        a.legend(fontsize=7)
        return a
