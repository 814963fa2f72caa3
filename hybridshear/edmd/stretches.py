"""The shared part of the EDMD protocols that measure stretch by stretch (drive, cooling).

A protocol of this kind (:class:`~hybridshear.edmd.drive.DrivenRun`,
:class:`~hybridshear.edmd.cooling.CoolingRun`) closes the run into rows, one per stretch of the
run between two of its updates, with the columns of its ``SERIES_COLUMNS``; its long-time values
are the means of a column over a window of rows (:attr:`StretchRun.window`, the protocol's own)
with block-average standard errors.  :class:`StretchRun` holds what both do alike: the reduced
units (ν0 without χ, as :mod:`hybridshear.theory`), the time series, the window estimate and the
assembly of the result document.
"""
from __future__ import annotations

import math
from typing import Any, Iterable

import numpy as np

from hybridshear.checks import finish
from hybridshear.edmd.observables import series_columns
from hybridshear.io.result import make_result
from hybridshear.stats import block_error
from hybridshear.theory import chi_cs

#: rows kept in the result document's time series (every k-th row, k = rows // this)
SERIES_ROWS_KEPT = 200


class StretchRun:
    """Base of a stretch-by-stretch protocol on one simulation.

    Subclasses set ``SERIES_COLUMNS`` and define :attr:`window`.

    Attributes
    ----------
    rows : list of ndarray
        The time series, one row per stretch, columns ``SERIES_COLUMNS``.
    """

    SERIES_COLUMNS: tuple[str, ...] = ()

    def __init__(self, sim) -> None:
        self.sim = sim
        sc = sim.scene
        self.scene = sc
        self.n = sc.n_particles
        self.nd = sc.n_particles / sim.volume
        self.chi = float(chi_cs(sc.phi))
        self.rows: list[np.ndarray] = []

    def nu0(self, temperature: float) -> float:
        """ν0 = (16/5)√π n √T (no χ)."""
        return 3.2 * math.sqrt(math.pi) * self.nd * math.sqrt(temperature)

    @property
    def time_series(self) -> dict[str, np.ndarray]:
        """The recorded rows, one array per ``SERIES_COLUMNS`` name."""
        return series_columns(self.rows, self.SERIES_COLUMNS)

    @property
    def window(self) -> np.ndarray:
        """Boolean mask of the rows the long-time values average (the protocol's own)."""
        raise NotImplementedError

    def window_rows(self) -> int:
        """Rows in the window (0 before the first row)."""
        return int(self.window.sum()) if self.rows else 0

    def estimate(self, name: str) -> tuple[float, float]:
        """Window mean of a time-series column and its block-average standard error."""
        return block_error(self.time_series[name][self.window], self.scene.n_blocks)

    def estimates(self, names: Iterable[str]) -> tuple[dict[str, Any], dict[str, Any]]:
        """(observables, errors) of :meth:`estimate` for each name."""
        obs: dict[str, Any] = {}
        err: dict[str, Any] = {}
        for k in names:
            obs[k], err[k] = self.estimate(k)
        return obs, err

    def thinned_series(self) -> dict[str, list]:
        """The time series for the result document: every k-th row, about
        :data:`SERIES_ROWS_KEPT` of them."""
        ts = self.time_series
        step = max(1, len(ts["collisions"]) // SERIES_ROWS_KEPT)
        return {k: v[::step].tolist() for k, v in ts.items()}

    def document(self, obs: dict[str, Any], err: dict[str, Any], diagnostics: dict[str, Any], *,
                 status: str, reason: str | None,
                 may_be_nan: Iterable[str] = ()) -> dict[str, Any]:
        """The judged result document: ``status`` becomes failed for a non-finite scalar
        observable (except ``may_be_nan``); the simulation's diagnostics are extended by
        ``diagnostics``; the cost is the simulation's."""
        sim, sc = self.sim, self.scene
        skip = set(may_be_nan)
        bad = sorted(k for k, x in obs.items() if isinstance(x, float) and not math.isfinite(x)
                     and k not in skip)
        if status == "ok" and bad:
            status, reason = "failed", f"non-finite observables: {', '.join(bad)}"
        diag = dict(sim.diagnostics)
        diag.update(diagnostics)
        coll = sim.collisions
        cost = {"wall_s": sim.wall, "cpu_s": sim.cpu, "events": sim.events,
                "collisions": coll, "collisions_per_s": coll / sim.wall if sim.wall > 0 else None,
                "collisions_per_particle": 2.0 * coll / self.n}
        return finish(make_result("edmd", sc.to_dict(), obs, err, diag, cost, status=status,
                                  reason=reason, started=sim.started))
