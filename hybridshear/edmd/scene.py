"""The event-driven scenes: :class:`Scene` (a plain sheared or equilibrium run) and
:class:`EDMDScene` (plus the anti-drag drive of the USF lecture), method ``edmd``.

:class:`Scene` is the :class:`~hybridshear.scene.BaseScene` with the EDMD checks: φ ≥
``PHI_MIN_EDMD`` and the FCC start N = 4k³; it is also importable as ``hybridshear.scene.Scene``.
``drive = "none"`` (the default) is the plain sheared (or equilibrium) run of :class:`Scene`, and an
:class:`EDMDScene` with every drive field at its default has exactly the ``to_dict()`` (hence the
sweep-store hash), the TOML and the result document of the :class:`Scene` with the same values: the
drive fields are written only when they differ from their defaults.

``drive = "antidrag"`` is the driven uniform shear flow of the USF lecture (docs/references.md):
the energy lost to inelastic collisions is given back by rescaling every peculiar velocity
V = v − γ̇ y x̂ (y in the primary box) by one common factor every ``drive_interval`` collisions per
particle (the discrete form of the anti-drag force F = (ζ/2) m V), so viscous heating makes T grow
without bound and the reduced shear rate a* = γ̇/ν0 (ν0 = (16/5)√π n d² √T, no χ) decreases.  The
run is the transient of
:class:`hybridshear.dsmc.scene.DSMCScene`, on the same λ/l0 clock (λ/l0 = γ̇/(2π n d² χ √T)):

1. ``equilibrate`` collisions per particle of the undriven sheared run (melts the FCC start);
2. the peculiar velocities are scaled to λ/l0 = ``lambda_start``;
3. driven run; rows of half a collision per particle record P/(nT), a* and η*; the rows with
   λ/l0 ≤ ``lambda_window`` are averaged; the run stops at λ/l0 ≤ ``lambda_end``, or fails after
   ``produce`` collisions per particle without getting there.

Zero ``lambda_*`` fields take :func:`hybridshear.theory.enskog.default_window` (a* ≤ 0.08 and
σ a/√T ≤ 0.16 in the window), so the EDMD and DSMC windows are the same.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

from hybridshear.errors import SceneError
from hybridshear.scene import PHI_MIN_EDMD, PHI_RCP, BaseScene, _param, check_fcc, lambda_param
from hybridshear.theory.enskog import default_window

DRIVES = ("none", "antidrag")
#: the fields :class:`EDMDScene` adds to :class:`Scene` (written only when not at their default)
DRIVE_FIELDS = ("drive", "drive_interval", "lambda_start", "lambda_window", "lambda_end")
#: default blocks of a plain run's standard errors (hybridshear.scene.BaseScene's)
N_BLOCKS_PLAIN = 20
#: default blocks of a driven run's window.  Its rows are fixed by the λ/l0 clock (~150-175
#: at φ 0.1, α 0.9, N 108), so 20 blocks are ~8 rows, at the decorrelation check's 5 g: 4 of 24
#: good runs warned.  At 10 (~16 rows per block, median 2.8× the 5 g needed) 0 of the same 24
#: (the same runs' windows re-blocked: the block count changes no trajectory).
N_BLOCKS_DRIVEN = 10


@dataclass(frozen=True)
class Scene(BaseScene):
    """The scene of a plain event-driven run (sheared, or equilibrium at ``shear_rate = 0``).

    The fields are those of :class:`~hybridshear.scene.BaseScene`; EDMD needs φ ≥ ``PHI_MIN_EDMD``
    (the cell crossings per collision grow as φ^(−2/3)) and N = 4k³ ≥ 32 (FCC start).
    """

    method: ClassVar[str] = "edmd"

    def _check(self) -> None:
        if self.phi < PHI_MIN_EDMD:
            raise SceneError(f"phi={self.phi!r} is invalid: allowed a number with {PHI_MIN_EDMD} "
                             f"<= phi < {PHI_RCP} for event-driven runs (cost per collision grows "
                             "as phi^(-2/3); the dilute limit is method dsmc or theory)")
        check_fcc(self.n_particles)


@dataclass(frozen=True)
class EDMDScene(Scene):
    """Scene of an event-driven run, optionally driven by the anti-drag force (module docstring).

    Parameters
    ----------
    drive : {"none", "antidrag"}
        ``antidrag``: restore the energy lost to inelasticity by a global rescaling of the
        peculiar velocities every ``drive_interval`` collisions per particle (smooth spheres,
        γ̇ > 0); ``none``: the plain run of :class:`Scene`.
    drive_interval : float
        Collisions per particle between two rescalings, 0 < Δ ≤ 10.
    lambda_start, lambda_window, lambda_end : float
        The λ/l0 clock of the driven run: start, beginning of the averaging window, stop; 0 takes
        :func:`hybridshear.theory.enskog.default_window` (φ-dependent).
    """

    n_blocks: int = _param(0, kind=int, lo=0, hi=10000,
                           help=f"blocks for standard errors (0 = {N_BLOCKS_PLAIN}, or "
                                f"{N_BLOCKS_DRIVEN} for a driven run)")
    drive: str = _param("none", kind=str, choices=DRIVES, help="energy input")
    drive_interval: float = _param(0.1, kind=float, lo=0.0, hi=10.0, lo_open=True,
                                   help="antidrag: collisions per particle between rescalings")
    lambda_start: float = lambda_param("lambda_start", "antidrag")
    lambda_window: float = lambda_param("lambda_window", "antidrag")
    lambda_end: float = lambda_param("lambda_end", "antidrag")

    def _check(self) -> None:
        super()._check()
        if self.n_blocks == 0:
            object.__setattr__(self, "n_blocks", N_BLOCKS_DRIVEN if self.driven else N_BLOCKS_PLAIN)
        if self.n_blocks < 2:
            raise SceneError(f"n_blocks={self.n_blocks!r} is invalid: allowed an integer with "
                             "2 <= n_blocks <= 10000 (or 0 for the default)")
        if not self.driven:
            defaults = {f.name: f.default for f in dataclasses.fields(self)}
            for k in DRIVE_FIELDS[1:]:
                if getattr(self, k) != defaults[k]:
                    raise SceneError(f"{k}={getattr(self, k)!r} is invalid with drive=none: "
                                     "allowed only with drive=antidrag")
            return
        if self.shear_rate <= 0.0:
            raise SceneError(f"drive={self.drive!r} is invalid with shear_rate={self.shear_rate!r}: "
                             "allowed drive=none, or shear_rate > 0 (driven uniform shear flow)")
        if self.rough:
            raise SceneError(f"drive={self.drive!r} is invalid with e_t={self.e_t!r}: the anti-drag "
                             "drive is for smooth spheres, allowed e_t = -1 (or drive=none)")
        for k, v in default_window(self.phi).items():
            if getattr(self, k) == 0.0:
                object.__setattr__(self, k, v)
        if not (self.lambda_end < self.lambda_window <= self.lambda_start):
            raise SceneError(
                f"lambda_window={self.lambda_window!r} is invalid: allowed lambda_end "
                f"({self.lambda_end!r}) < lambda_window <= lambda_start ({self.lambda_start!r})")

    @property
    def driven(self) -> bool:
        """True with the anti-drag drive."""
        return self.drive != "none"

    def _written(self) -> list[str]:
        """Field names written out: the drive fields only when they differ from the default."""
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        return [k for k in self.field_names()
                if k not in DRIVE_FIELDS or getattr(self, k) != defaults[k]]

    def to_dict(self) -> dict[str, Any]:
        """All inputs as a plain dict; the drive fields only when not at their defaults, so an
        undriven scene has the dict (and the sweep-store hash) of the plain :class:`Scene`."""
        d = {k: getattr(self, k) for k in self._written()}
        d["method"] = self.method
        return d

    def to_toml(self) -> str:
        """The scene as TOML text (round-trips through :meth:`from_toml`)."""
        lines = []
        for k in self._written():
            v = getattr(self, k)
            lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}")
        return "\n".join(lines) + "\n"
