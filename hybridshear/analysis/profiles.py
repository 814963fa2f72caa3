"""Profiles across the gradient direction and the temperatures of a sheared flow.

Per y-bin (averaged over frames): number density n, mean velocity u_x, granular temperature
``T(y) = ⅓ Σ_i (⟨u_i²⟩ − ⟨u_i⟩²)`` about the bin's own mean, mean spin ω_z.  Globally (DESIGN.md):
the mean-velocity profile fitted as ``u_x = a + γ̇_fit y`` (``shear_rate_fit``), the temperature tensor
``T_ij = ⟨Δu_i Δu_j⟩`` with ``Δu = u − U(y)``, ``3 T = tr T`` (Kumaran 2009, eq. 3.15), the rotational
temperature ``T_rot = I ⟨|ω − ⟨ω⟩|²⟩ / 3`` and ``T_total = (T + T_rot)/2`` (eq. 3.19, with I on
every rotational term).  Standard errors from ``n_blocks`` contiguous blocks of frames.

Particles slightly outside [0, Ly) (LAMMPS between re-neighbourings) are binned at the nearest edge:
their velocity belongs to that side.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hybridshear.analysis.base import (ShearAnalysisBase, block_slices, mean_and_error,
                                       result_property)
from hybridshear.analysis.plotting import new_axes, units
from hybridshear.io.trajectory import TrajectoryError


@dataclass
class Profiles:
    """Profiles across the gradient direction y with their standard errors, ready to plot.

    Built from a result document (:meth:`from_result`, the EDMD in-run profiles) or from a
    :class:`ShearProfiles` analysis of a trajectory (:meth:`ShearProfiles.profiles`).

    Parameters
    ----------
    y : (B,) array
        Bin centres in d.
    values, errors : dict of (B,) arrays
        ``n`` (n d³), ``u_x``, ``T`` and, for rough spheres, ``omega_z``; errors may be missing.
    box : (3,) array
        Lx, Ly, Lz in d.
    shear_rate : float
        The imposed γ̇.
    mean_T : float, optional
        The run's mean temperature (drawn as a reference line).
    flow_intercept : float
        u_x at y = 0 of the imposed profile u_x = γ̇ y + flow_intercept (0 for EDMD).
    label : str
        Legend label of the measured profiles (the method).
    title : str
        Figure title.
    """

    y: np.ndarray
    values: dict[str, np.ndarray]
    errors: dict[str, np.ndarray] = field(default_factory=dict)
    box: np.ndarray = field(default_factory=lambda: np.ones(3))
    shear_rate: float = 1.0
    n_particles: int | None = None
    mean_T: float | None = None
    flow_intercept: float = 0.0
    label: str = "measured"
    title: str = ""

    @classmethod
    def from_result(cls, doc: dict[str, Any]) -> "Profiles":
        """The ``observables.profiles`` of a result document (EDMD runs)."""
        obs = doc["observables"]
        if "profiles" not in obs:
            raise ValueError(f"result document of method {doc.get('method')!r} has no "
                             "observables.profiles")
        pr, pe = obs["profiles"], doc.get("errors", {}).get("profiles", {}) or {}
        sc = doc["scene"]
        smooth = float(sc.get("e_t", -1.0)) <= -1.0  # smooth spheres do not spin: no ω_z panel
        keys = [k for k in ("n", "u_x", "T", "omega_z") if pr.get(k) is not None
                and not (k == "omega_z" and smooth)]
        title = (f"{doc['method'].upper()} φ={sc.get('phi')}, e_n={sc.get('e_n')}, "
                 f"e_t={sc.get('e_t')}, N={sc.get('n_particles')}")
        return cls(y=np.asarray(pr["y"], float),
                   values={k: np.asarray(pr[k], float) for k in keys},
                   errors={k: np.asarray(pe[k], float) for k in keys if pe.get(k) is not None},
                   box=np.asarray(doc["diagnostics"]["box"], float),
                   shear_rate=float(sc.get("shear_rate", 1.0)),
                   n_particles=sc.get("n_particles"), mean_T=obs.get("T"),
                   label=doc["method"].upper(), title=title)

    def plot(self, ax=None):
        """One panel per profile (u_x, n, T, ω_z) against y, y vertical; returns the Axes.

        Parameters
        ----------
        ax : sequence of matplotlib Axes, optional
            One Axes per profile, in that order; default a new figure.
        """
        keys = [k for k in ("u_x", "n", "T", "omega_z") if k in self.values]
        axs = new_axes(ax, len(keys), figsize=(3.0 * len(keys) + 0.6, 3.6), sharey=True)
        u = units(self.shear_rate)
        y, Ly = self.y, float(self.box[1])
        names = {"u_x": f"u_x / ({u['velocity']})", "n": "n d³",
                 "T": f"T / {u['temperature']}", "omega_z": f"ω_z / {u['rate']}"}
        for a, k in zip(axs, keys):
            a.errorbar(self.values[k], y, xerr=self.errors.get(k), fmt="o-", ms=3,
                       label=self.label)
            a.set_xlabel(names[k])
            if k == "u_x" and self.shear_rate:
                yy = np.array([0.0, Ly])
                a.plot(self.shear_rate * yy + self.flow_intercept, yy, "k--", lw=1,
                       label="imposed γ̇ y" + (" + c" if self.flow_intercept else ""))
            if k == "n" and self.n_particles:
                a.axvline(self.n_particles / float(np.prod(self.box)), color="k", ls="--", lw=1,
                          label="mean N/V")
            if k == "T" and self.mean_T is not None:
                a.axvline(self.mean_T, color="k", ls="--", lw=1,
                          label=f"mean T = {self.mean_T:.3g}")
            if k == "omega_z" and self.shear_rate:
                a.axvline(-0.5 * self.shear_rate, color="k", ls="--", lw=1,
                          label="−γ̇/2 (half the vorticity)")
            a.legend(fontsize=7)
        axs[0].set_ylabel("y / d")
        axs[0].set_ylim(0.0, Ly)
        if self.title:
            axs[0].figure.suptitle(self.title, fontsize=10)
        return axs


def _temperatures(S: np.ndarray, W: np.ndarray, O: np.ndarray | None, OO: np.ndarray | None,
                  n: float, inertia: float | None) -> dict[str, float | np.ndarray]:
    """Observables from summed moments: S = Σw, W = Σ w wᵀ for w = (u_x, u_y, u_z, y)."""
    m = S / n
    C = W / n - np.outer(m, m)
    b = C[0, 3] / C[3, 3]
    a = m[0] - b * m[3]
    Tt = C[:3, :3].copy()
    # Δu_x = u_x − a − b y: remove the y-covariance of u_x
    Tt[0, 0] = C[0, 0] - 2 * b * C[0, 3] + b * b * C[3, 3]
    Tt[0, 1] = Tt[1, 0] = C[0, 1] - b * C[1, 3]
    Tt[0, 2] = Tt[2, 0] = C[0, 2] - b * C[2, 3]
    out = {"shear_rate_fit": b, "flow_intercept": a, "temperature_tensor": Tt,
           "T": np.trace(Tt) / 3}
    if O is not None:
        om = O / n
        Co = OO / n - np.outer(om, om)
        I = 0.1 if inertia is None else inertia
        out["T_rot"] = I * np.trace(Co) / 3
        out["T_total"] = 0.5 * (out["T"] + out["T_rot"])
        out["mean_spin"] = om
    return out


class ShearProfiles(ShearAnalysisBase):
    """y-profiles of n, u_x, T, ω_z; shear_rate_fit; temperature tensor; T, T_rot, T_total.

    Parameters
    ----------
    n_bins : int, optional
        Bins across y (default: one per particle diameter, at least 4).
    n_blocks : int
        Blocks of frames for the standard errors.
    inertia : float, optional
        Moment of inertia in m d² (default: the scene's, else 0.1 — a uniform sphere).

    Notes
    -----
    ``results`` holds: y, profile{y, n, u_x, T, omega_z (rough only)}, profile_err{…}, shear_rate_fit, flow_intercept,
    temperature_tensor, T, T_rot, T_total, mean_spin and ``errors`` of the scalars.
    """

    def __init__(self, universe, meta=None, n_bins: int | None = None, n_blocks: int = 10,
                 inertia: float | None = None, **kwargs) -> None:
        super().__init__(universe, meta, **kwargs)
        meta = self.meta  # given, or carried by the universe (universe.shear)
        Ly = float(meta.box[0][1])
        self.n_bins = int(n_bins) if n_bins else max(4, int(round(Ly / np.mean(meta.diameters))))
        if self.n_bins < 1:
            raise TrajectoryError(f"n_bins={n_bins} is invalid: allowed an integer >= 1")
        self.n_blocks = int(n_blocks)
        self.inertia = inertia if inertia is not None else meta.scene.get("inertia")
        e_t = meta.scene.get("e_t")
        #: rough spheres report T_rot and T_total; smooth ones (e_t = −1) do not
        self.rough = None if e_t is None else bool(float(e_t) > -1.0)

    def _setup(self) -> None:
        if not self.meta.has_velocities:
            raise TrajectoryError(f"trajectory {self.meta.path}: has no velocities (profiles)")
        T, nb = self.n_frames, self.n_bins
        self._S = np.zeros((T, 4))
        self._W = np.zeros((T, 4, 4))
        self._has_om = self.meta.has_angular_velocity and self.rough is not False
        self._O = np.zeros((T, 3)) if self._has_om else None
        self._OO = np.zeros((T, 3, 3)) if self._has_om else None
        # per frame and bin: count, Σu (3), Σu² (3), Σω_z
        self._bins = np.zeros((T, nb, 8))
        self._vol = np.zeros(T)

    def _accumulate(self, frame, i: int) -> None:
        u = frame.velocities
        y = frame.positions[:, 1]
        w = np.column_stack((u, y))
        self._S[i] = w.sum(axis=0)
        self._W[i] = w.T @ w
        Lx, Ly, Lz = frame.box
        self._vol[i] = Lx * Lz * Ly / self.n_bins
        idx = np.clip((y / Ly * self.n_bins).astype(np.int64), 0, self.n_bins - 1)
        nb = self.n_bins
        b = self._bins[i]
        b[:, 0] = np.bincount(idx, minlength=nb)
        for k in range(3):
            b[:, 1 + k] = np.bincount(idx, weights=u[:, k], minlength=nb)
            b[:, 4 + k] = np.bincount(idx, weights=u[:, k] ** 2, minlength=nb)
        if self._has_om:
            om = frame.omega
            self._O[i] = om.sum(axis=0)
            self._OO[i] = om.T @ om
            b[:, 7] = np.bincount(idx, weights=om[:, 2], minlength=nb)

    @staticmethod
    def _profile(bins: np.ndarray, vol: np.ndarray) -> dict[str, np.ndarray]:
        s = bins.sum(axis=0)
        cnt = np.maximum(s[:, 0], 1)
        mean = s[:, 1:4] / cnt[:, None]
        var = s[:, 4:7] / cnt[:, None] - mean ** 2
        return {"n": s[:, 0] / np.sum(vol), "u_x": mean[:, 0], "T": var.sum(axis=1) / 3,
                "omega_z": s[:, 7] / cnt}

    def _finish(self) -> None:
        T = self.n_frames
        n_samples = T * self.n_particles
        res = self.results
        Ly = float(self.meta.box[0][1])
        res.y = (np.arange(self.n_bins) + 0.5) * Ly / self.n_bins
        prof = self._profile(self._bins, self._vol)
        scal = _temperatures(self._S.sum(0), self._W.sum(0),
                             None if self._O is None else self._O.sum(0),
                             None if self._OO is None else self._OO.sum(0), n_samples,
                             self.inertia)
        blocks = block_slices(T, self.n_blocks)
        bprof = [self._profile(self._bins[sl], self._vol[sl]) for sl in blocks]
        bscal = [_temperatures(self._S[sl].sum(0), self._W[sl].sum(0),
                               None if self._O is None else self._O[sl].sum(0),
                               None if self._OO is None else self._OO[sl].sum(0),
                               (sl.stop - sl.start) * self.n_particles, self.inertia)
                 for sl in blocks]
        res.profile = {"y": res.y}
        res.profile_err = {}
        for key, v in prof.items():
            res.profile[key] = v
            res.profile_err[key] = mean_and_error(np.array([b[key] for b in bprof]))[1]
        res.errors = {}
        if self.rough is None and "T_rot" in scal and not scal["T_rot"] > 0:
            # unknown roughness and spins that never change: smooth spheres
            for k in ("T_rot", "T_total", "mean_spin"):
                scal.pop(k)
        for key, v in scal.items():
            res[key] = v
            res.errors[key] = mean_and_error(np.array([b[key] for b in bscal]))[1]
        if not self._has_om:
            res.profile.pop("omega_z")
            res.profile_err.pop("omega_z")
        self._bins = self._S = self._W = self._O = self._OO = None

    # results as properties (freud's model) ------------------------------------------------
    T = result_property("T", "Translational temperature T (``results.T``).")
    shear_rate_fit = result_property(
        "shear_rate_fit", "Fitted γ̇ of u_x = a + γ̇_fit y (``results.shear_rate_fit``).")

    @property
    def profiles(self) -> Profiles:
        """The y-profiles as a :class:`Profiles` (what :meth:`plot` draws)."""
        prof, err = self._result("profile"), self._result("profile_err")
        spins = "T_rot" in self.results  # smooth spheres (or spins that never change): no ω_z
        keys = [k for k in ("n", "u_x", "T", "omega_z") if k in prof
                and (k != "omega_z" or spins)]
        m = self.meta
        return Profiles(y=np.asarray(prof["y"]), values={k: prof[k] for k in keys},
                        errors={k: err[k] for k in keys}, box=np.asarray(m.box[0]),
                        shear_rate=m.shear_rate, n_particles=m.n_particles,
                        mean_T=float(self.results.T), flow_intercept=float(
                            self.results.flow_intercept),
                        label=f"{m.method.upper()} trajectory",
                        title=f"{m.path.name}: {self.n_frames} frames")

    def plot(self, ax=None):
        """u_x, n, T (and ω_z) against y, y vertical, with errors; see :meth:`Profiles.plot`."""
        return self.profiles.plot(ax)
