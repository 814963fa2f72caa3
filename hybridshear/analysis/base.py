"""The common frame of every trajectory analysis: MDAnalysis ``AnalysisBase`` fed with
:class:`~hybridshear.io.trajectory.ShearFrame` objects (positions, velocities, images, angular
velocities, Lees–Edwards unwrapped coordinates), so each observable is written once and runs on
EDMD H5MD files and LAMMPS dumps alike.

An analysis subclasses :class:`ShearAnalysisBase` and implements ``_setup()`` (allocate, using
``self.n_frames``), ``_accumulate(frame, i)`` and ``_finish()`` (fill ``self.results``).
:class:`AnalysisCollection` runs several of them in one pass over the trajectory.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from MDAnalysis.analysis.base import AnalysisBase

from hybridshear import stats
from hybridshear.io.trajectory import LEUnwrapper, ShearFrame, ShearMeta, TrajectoryError


def shear_meta(universe, meta: ShearMeta | None = None) -> ShearMeta:
    """The shear metadata of an analysis: ``meta`` if given, else ``universe.shear``."""
    meta = meta if meta is not None else getattr(universe, "shear", None)
    if not isinstance(meta, ShearMeta):
        raise TrajectoryError("an analysis needs the shear metadata: open the trajectory with "
                              "hybridshear.io.trajectory.load_trajectory (or pass meta)")
    return meta


def result_property(name: str, doc: str) -> property:
    """A read-only property holding ``results[name]`` of an analysis (freud's model).

    Parameters
    ----------
    name : str
        The key in ``results``.
    doc : str
        The property's docstring.

    Returns
    -------
    property
        Gives ``self.results[name]``; before :meth:`run` an AttributeError that says so.
    """
    return property(lambda self: self._result(name), doc=doc)


class ShearAnalysisBase(AnalysisBase):
    """Base class: ``Analysis(universe, ...).run(start, stop, step)`` then ``.results``.

    As in freud, ``run()`` returns the analysis itself, the main results are also properties
    (``ShearMSD(u, meta).run().D``) and ``plot(ax=None)`` draws them (on new axes by default) and
    returns the Axes.

    Parameters
    ----------
    universe : MDAnalysis.Universe
        As returned by :func:`hybridshear.io.trajectory.load_trajectory` (or the first item of
        :func:`~hybridshear.io.trajectory.open_trajectory`): it carries ``universe.shear``.
    meta : ShearMeta, optional
        The shear metadata, when the universe does not carry it.
    verbose : bool
        Show a progress bar (stderr).
    """

    #: whether ``frame.unwrapped`` is needed
    needs_unwrap = False

    def __init__(self, universe, meta: ShearMeta | None = None, verbose: bool = False,
                 **kwargs) -> None:
        meta = shear_meta(universe, meta)
        super().__init__(universe.trajectory, verbose=verbose, **kwargs)
        self.universe = universe
        self.meta = meta
        self.n_particles = meta.n_particles

    def __repr__(self) -> str:
        ran = getattr(self, "frames", None) is not None
        return (f"{type(self).__name__}(N={self.n_particles}, {len(self._trajectory)} frames, "
                f"{'run' if ran else 'not run'})")

    # AnalysisBase hooks -------------------------------------------------------------------
    def _prepare(self) -> None:
        self._unwrapper = LEUnwrapper(self.meta.shear_rate) if self.needs_unwrap else None
        self._last_index = None
        self._setup()

    def _single_frame(self) -> None:
        fr = self.meta.frame(self._ts)
        if self._unwrapper is not None:
            self._unwrapper.update(fr)
        self._accumulate(fr, self._frame_index)

    def _conclude(self) -> None:
        self._finish()

    # subclass hooks -----------------------------------------------------------------------
    def _setup(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _accumulate(self, frame: ShearFrame, i: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _finish(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def plot(self, ax=None):  # pragma: no cover - abstract
        """Draw the results on ``ax`` (new axes when None) and return the Axes."""
        raise NotImplementedError(f"{type(self).__name__} has no plot()")

    # helpers ------------------------------------------------------------------------------
    def _result(self, name: str):
        """``self.results[name]``; a clear error before :meth:`run`."""
        try:
            return self.results[name]
        except (KeyError, AttributeError):
            raise AttributeError(f"{type(self).__name__}.{name} is not computed yet: call "
                                 "run() first") from None

    @property
    def frame_times(self) -> np.ndarray:
        """Times of the analysed frames (from the metadata, float64)."""
        return self.meta.times[np.asarray(self.frames, dtype=int)]

    def frame_dt(self) -> float:
        """The constant interval between analysed frames (error if not constant)."""
        return self.meta.uniform_dt(np.asarray(self.frames, dtype=int))


class AnalysisCollection(ShearAnalysisBase):
    """Run several :class:`ShearAnalysisBase` analyses in a single pass over the frames.

    Each child keeps its own ``results``; the collection's ``results`` maps the child class names
    (or the given names) to them.
    """

    def __init__(self, universe, meta: ShearMeta | None, analyses: Sequence[ShearAnalysisBase] |
                 dict[str, ShearAnalysisBase], verbose: bool = False, **kwargs) -> None:
        super().__init__(universe, meta, verbose=verbose, **kwargs)
        if not isinstance(analyses, dict):
            analyses = {type(a).__name__: a for a in analyses}
        self.analyses = dict(analyses)
        self.needs_unwrap = any(a.needs_unwrap for a in self.analyses.values())

    def _setup(self) -> None:
        for a in self.analyses.values():
            a.n_frames, a.frames, a.times = self.n_frames, self.frames, self.times
            a._setup()

    def _accumulate(self, frame: ShearFrame, i: int) -> None:
        for a in self.analyses.values():
            a._accumulate(frame, i)

    def _finish(self) -> None:
        for name, a in self.analyses.items():
            a.frames, a.times = self.frames, self.times
            a._finish()
            self.results[name] = a.results


# -------------------------------------------------------------------------------- statistics
def linear_fit(x: np.ndarray, y: np.ndarray, degree: int = 1) -> np.ndarray:
    """Least-squares polynomial coefficients, lowest power first (c0, c1, …)."""
    x = np.asarray(x, dtype=np.float64)
    A = np.vander(x, degree + 1, increasing=True)
    coef, *_ = np.linalg.lstsq(A, np.asarray(y, dtype=np.float64), rcond=None)
    return coef


def block_slices(n: int, n_blocks: int) -> list[slice]:
    """Split ``range(n)`` into ``n_blocks`` contiguous equal blocks (the remainder is dropped)."""
    if n_blocks < 2:
        raise TrajectoryError(f"n_blocks={n_blocks} is invalid: allowed an integer >= 2")
    size = n // n_blocks
    if size < 1:
        raise TrajectoryError(f"n_blocks={n_blocks} is invalid: allowed at most the number of "
                              f"frames ({n})")
    return [slice(b * size, (b + 1) * size) for b in range(n_blocks)]


def mean_and_error(values: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Mean over blocks and its standard error ``std(ddof=1)/√n_blocks``."""
    return stats.mean_and_error(values, axis=axis)


def lag_window(n_lags: int, dt: float, fit_range: tuple[float, float] | None,
               default: tuple[float, float] = (0.1, 0.5)) -> np.ndarray:
    """Indices of the lags used in a fit: ``fit_range`` (times) or fractions of ``n_lags``."""
    if fit_range is None:
        lo = max(1, int(round(default[0] * n_lags)))
        hi = max(lo + 2, int(round(default[1] * n_lags)))
    else:
        t0, t1 = fit_range
        if not (0 <= t0 < t1):
            raise TrajectoryError(f"fit_range={fit_range} is invalid: allowed 0 <= tmin < tmax")
        lo = max(1, int(np.ceil(t0 / dt - 1e-9)))
        hi = int(np.floor(t1 / dt + 1e-9))
    hi = min(hi, n_lags - 1)
    if hi - lo < 2:
        raise TrajectoryError(f"fit window has {max(0, hi - lo + 1)} lags (need >= 3): lengthen "
                              "the trajectory, use fewer blocks or a wider fit_range")
    return np.arange(lo, hi + 1)


def log_sample(n: int, points: int = 60) -> np.ndarray:
    """About ``points`` log-spaced distinct indices in [0, n) (always including 0 and n−1)."""
    if n <= points:
        return np.arange(n)
    idx = np.unique(np.concatenate(([0], np.geomspace(1, n - 1, points - 1).astype(int))))
    return idx
