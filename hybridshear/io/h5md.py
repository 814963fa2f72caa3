"""H5MD trajectories of sheared (Lees–Edwards) hard-sphere runs, written with h5py.

Layout (H5MD 1.1, https://nongnu.org/h5md/), every time-dependent element a group with ``step``,
``time`` and ``value`` datasets::

    h5md/                       version, author/name, creator/{name,version}
    particles/trajectory/
        box/                    dimension=3, boundary=periodic×3; edges/{step,time,value (T,3)}
        position/               (T,N,3) float64, wrapped into [0, L)
        velocity/               (T,N,3) lab-frame velocities
        image/                  (T,N,3) int32 periodic image counters
        angular_velocity/       (T,N,3)
        nonaffine_displacement/ (T,N,3) displacement minus the affine (shear) part, eq. 3.10
        diameter, species       (N,) time independent
    observables/
        lees_edwards_offset/    (T,) x-shift of the image above (y + Ly), in [0, Lx)
        strain/                 (T,) accumulated strain γ̇ t
    parameters/hybridshear      attrs: shear_rate, n_particles, box, scene (JSON), lees_edwards

Opening with MDAnalysis: the particles group is named ``trajectory`` because MDAnalysis builds its
minimal topology (the atom count) from ``particles/trajectory``, and MDAnalysis picks the H5MD reader
from the suffix ``.h5md`` (``.h5`` is not recognised).  The shortest call that opens a file with no
topology file is ::

    MDAnalysis.Universe("run.h5md", n_atoms=N, convert_units=False)

(N = the scene's ``n_particles``, also ``particles/trajectory/position/value.shape[1]``).  The plain
``Universe("run.h5md")`` cannot work, for two reasons:

* the values are in reduced units (d = m = 1, time in 1/γ̇), which have no H5MD/MDAnalysis unit
  string, so no ``unit`` attributes are written, and with its default ``convert_units=True``
  MDAnalysis refuses a file without units.  Naming reduced lengths "Angstrom" to satisfy it would
  misstate the units to every other H5MD reader.
* ``Universe("run.h5md", convert_units=False)`` alone fails in MDAnalysis 2.11: its minimal
  topology parser forwards every keyword to ``H5MDReader.parse_n_atoms``, which takes none; giving
  ``n_atoms`` skips that call.

Any other suffix works with ``format="H5MD", topology_format="MINIMAL"`` added.  Files of earlier versions name the group
``particles/all``; :func:`particles_group` (and so
:func:`hybridshear.io.trajectory.open_trajectory`, which needs none of this) reads both, and
appending to such a file keeps its group.

Crash safety: every ``flush_every`` frames the file is flushed and the attribute
``particles/trajectory@n_frames`` records the number of complete frames; a run killed after a flush leaves a
file that reads up to that frame.  Re-opening with ``mode="a"`` checks that the run is the same
(N, box, γ̇, scene physics), trims any partly written frame and appends after the last one.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

H5MD_VERSION = (1, 1)
#: scene keys that may differ between a run and its resumption (run lengths only)
RESUMABLE_KEYS = frozenset({"equilibrate", "produce", "n_blocks"})
_VECTOR_ELEMENTS = {  # name → dtype of (T, N, 3) time-dependent per-particle element
    "position": np.float64,
    "velocity": np.float64,
    "image": np.int32,
    "angular_velocity": np.float64,
    "nonaffine_displacement": np.float64,
}
_SCALAR_OBSERVABLES = ("lees_edwards_offset", "strain")
#: the particles group of new files (MDAnalysis' minimal topology reads ``particles/trajectory``)
PARTICLES_GROUP = "trajectory"
#: the group name of files written before the rename; still read and appended to
LEGACY_PARTICLES_GROUP = "all"
#: the suffix MDAnalysis recognises as H5MD
SUFFIX = ".h5md"


def particles_group(f: h5py.File) -> h5py.Group:
    """The particles group of a hybridshear H5MD file: ``particles/trajectory``, or
    ``particles/all`` in files of earlier versions.

    Raises
    ------
    KeyError
        Naming ``particles/trajectory`` when neither group exists.
    """
    for name in (PARTICLES_GROUP, LEGACY_PARTICLES_GROUP):
        key = f"particles/{name}"
        if key in f:
            return f[key]
    raise KeyError(f"particles/{PARTICLES_GROUP}")


def _hybridshear_version() -> str:
    try:
        from hybridshear import __version__
        return str(__version__)
    except ImportError:  # pragma: no cover
        return "unknown"


class H5MDWriter:
    """Append frames of a Lees–Edwards sheared run to an H5MD file.

    Parameters
    ----------
    path : str or Path
        File to write.
    n_particles : int
        Number of particles N.
    box : (float, float, float)
        Box lengths (Lx, Ly, Lz) of the orthogonal Lees–Edwards cell.
    shear_rate : float
        γ̇; flow along x, gradient along y.
    scene : dict, optional
        Every input of the run (``Scene.to_dict()``); stored as JSON.
    diameter : float or array_like, optional
        Particle diameters (scalar or (N,)).
    mode : {"w", "a"}
        ``"w"`` creates (overwrites) the file; ``"a"`` appends to an existing file of the same run
        (creates it when absent).  Any suffix is accepted; MDAnalysis recognises ``.h5md`` without
        a ``format`` argument (see the module docstring for the call that opens the file).
    flush_every : int
        Flush the file to disk every this many frames (1: after every frame).

    Examples
    --------
    >>> with H5MDWriter("run.h5md", 500, (8.0, 8.0, 8.0), 1.0, scene={}) as w:  # doctest: +SKIP
    ...     w.append(0, 0.0, pos, vel, omega, images, 0.0, nonaffine)
    """

    def __init__(self, path: str | Path, n_particles: int, box: tuple[float, float, float],
                 shear_rate: float, scene: dict[str, Any] | None = None,
                 diameter: float | np.ndarray = 1.0, *, mode: str = "w",
                 flush_every: int = 1, frames: int | None = None) -> None:
        self.path = Path(path)
        self._need_frames = frames
        self.n_particles = int(n_particles)
        self.box = np.asarray(box, dtype=np.float64).reshape(3)
        self.shear_rate = float(shear_rate)
        self.scene = dict(scene or {})
        self.flush_every = max(1, int(flush_every))
        if self.n_particles < 1:
            raise ValueError(f"n_particles={n_particles!r} is invalid: allowed an integer >= 1")
        if not np.all(self.box > 0):
            raise ValueError(f"box={tuple(box)!r} is invalid: allowed three lengths > 0")
        diam = np.broadcast_to(np.asarray(diameter, dtype=np.float64), (self.n_particles,))
        self.diameter = np.array(diam)
        if mode not in ("w", "a"):
            raise ValueError(f"mode={mode!r} is invalid: allowed one of w, a")
        if mode == "a" and self.path.exists():
            self._file = self._open_existing()
        else:
            self._file = self._create()
        self._all = particles_group(self._file)
        self._since_flush = 0

    # ------------------------------------------------------------------ file creation / reopening
    def _create(self) -> h5py.File:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        f = h5py.File(self.path, "w")
        h = f.create_group("h5md")
        h.attrs["version"] = np.array(H5MD_VERSION, dtype=np.int32)
        h.create_group("author").attrs["name"] = "hybridshear"
        c = h.create_group("creator")
        c.attrs["name"] = "hybridshear"
        c.attrs["version"] = _hybridshear_version()
        n = self.n_particles
        part = f.create_group(f"particles/{PARTICLES_GROUP}")
        part.attrs["n_frames"] = 0
        box = part.create_group("box")
        box.attrs["dimension"] = 3
        box.attrs["boundary"] = np.array([b"periodic"] * 3)
        self._make_element(box, "edges", (3,), np.float64)
        for name, dt in _VECTOR_ELEMENTS.items():
            self._make_element(part, name, (n, 3), dt)
        part.create_dataset("diameter", data=self.diameter)
        part.create_dataset("species", data=np.zeros(n, dtype=np.int32))
        obs = f.create_group("observables")
        for name in _SCALAR_OBSERVABLES:
            self._make_element(obs, name, (), np.float64)
        par = f.create_group("parameters/hybridshear")
        par.attrs["shear_rate"] = self.shear_rate
        par.attrs["n_particles"] = n
        par.attrs["box"] = self.box
        par.attrs["scene"] = json.dumps(self.scene, sort_keys=True, default=_json_default)
        par.attrs["lees_edwards"] = ("flow x, gradient y: the image at y + Ly is shifted by "
                                     "+lees_edwards_offset along x; u_x = shear_rate * y")
        par.attrs["units"] = "reduced: d = m = 1, time in 1/shear_rate"
        f.flush()
        return f

    def _make_element(self, group: h5py.Group, name: str, shape: tuple, dtype) -> None:
        g = group.create_group(name)
        g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(1024,))
        g.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(1024,))
        chunks = (1, *shape) if shape else (1024,)
        g.create_dataset("value", shape=(0, *shape), maxshape=(None, *shape), dtype=dtype,
                         chunks=chunks)

    def _open_existing(self) -> h5py.File:
        # everything that can refuse the file is read first with the file read-only, so that a
        # refused append leaves it untouched (an r+ open alone rewrites it)
        try:
            with h5py.File(self.path, "r") as f:
                self._check_existing(f)
            f = h5py.File(self.path, "r+")
        except OSError as exc:
            raise ValueError(f"H5MD file {self.path}: cannot be reopened for appending ({exc})") \
                from None
        try:
            part = particles_group(f)
            n_ok = int(part.attrs["n_frames"])
            for g in self._elements(f):
                for ds in ("step", "time", "value"):
                    if g[ds].shape[0] != n_ok:
                        g[ds].resize(n_ok, axis=0)  # drop a partly written frame
            self._last_step = int(part["position/step"][n_ok - 1]) if n_ok else None
            self._last_time = float(part["position/time"][n_ok - 1]) if n_ok else None
        except (KeyError, TypeError) as exc:
            f.close()
            raise ValueError(f"H5MD file {self.path}: not a hybridshear H5MD trajectory "
                             f"(missing {exc})") from None
        f.flush()
        return f

    def _check_existing(self, f: h5py.File) -> None:
        """ValueError unless ``f`` is a trajectory of this scene this writer can append to."""
        try:
            par = f["parameters/hybridshear"].attrs
            part = particles_group(f)
            checks = [("n_particles", int(par["n_particles"]), self.n_particles),
                      ("shear_rate", float(par["shear_rate"]), self.shear_rate)]
            for name, old, new in checks:
                if old != new:
                    raise ValueError(f"H5MD file {self.path}: {name}={new!r} does not match the "
                                     f"file's {name}={old!r}; cannot append")
            if not np.allclose(np.asarray(par["box"]), self.box, rtol=1e-12, atol=0):
                raise ValueError(f"H5MD file {self.path}: box={tuple(np.asarray(self.box).tolist())} does "
                                 f"not match the file's box={tuple(np.asarray(par['box']).tolist())}; cannot append")
            old_scene = json.loads(par["scene"])
            for k in sorted(set(old_scene) | set(self.scene)):
                if k in RESUMABLE_KEYS:
                    continue
                if old_scene.get(k) != json.loads(json.dumps(self.scene.get(k),
                                                             default=_json_default)):
                    raise ValueError(f"H5MD file {self.path}: scene {k}={self.scene.get(k)!r} "
                                     f"does not match the file's {k}={old_scene.get(k)!r}; "
                                     "cannot append")
            n_ok = int(part.attrs["n_frames"])
            for g in self._elements(f):
                for ds in ("step", "time", "value"):
                    if g[ds].shape[0] < n_ok:
                        raise KeyError(f"{g.name}/{ds} shorter than n_frames")
        except (KeyError, TypeError) as exc:
            raise ValueError(f"H5MD file {self.path}: not a hybridshear H5MD trajectory "
                             f"(missing {exc})") from None
        if self._need_frames is not None and n_ok < self._need_frames:
            raise ValueError(f"H5MD file {self.path}: has {n_ok} frames, fewer than the "
                             f"{self._need_frames} the checkpoint expects; cannot resume into it")

    @staticmethod
    def _elements(f: h5py.File) -> list[h5py.Group]:
        part = particles_group(f)
        return ([part["box/edges"]] + [part[n] for n in _VECTOR_ELEMENTS]
                + [f["observables"][n] for n in _SCALAR_OBSERVABLES])

    def truncate(self, n_frames: int) -> None:
        """Drop every frame after the first ``n_frames`` (a resumed run rewrites them)."""
        n_frames = int(n_frames)
        if n_frames > self.n_frames:
            raise ValueError(f"H5MD file {self.path}: has {self.n_frames} frames, fewer than the "
                             f"{n_frames} the checkpoint expects; cannot resume into it")
        for g in self._elements(self._file):
            for ds in ("step", "time", "value"):
                g[ds].resize(n_frames, axis=0)
        self._all.attrs["n_frames"] = n_frames
        part = self._all
        self._last_step = int(part["position/step"][n_frames - 1]) if n_frames else None
        self._last_time = float(part["position/time"][n_frames - 1]) if n_frames else None
        self._file.flush()

    # ------------------------------------------------------------------ writing
    @property
    def n_frames(self) -> int:
        """Number of complete frames in the file."""
        return int(self._all.attrs["n_frames"])

    def append(self, step: int, time: float, positions: np.ndarray, velocities: np.ndarray,
               omega: np.ndarray, images: np.ndarray, le_offset: float,
               nonaffine: np.ndarray) -> None:
        """Append one frame.

        Parameters
        ----------
        step : int
            Event/step counter (non-decreasing; the time must increase).
        time : float
            Simulation time.
        positions : (N, 3) array
            Positions wrapped into [0, L).
        velocities : (N, 3) array
            Lab-frame velocities (including the mean shear flow).
        omega : (N, 3) array
            Angular velocities.
        images : (N, 3) int array
            Periodic image counters.
        le_offset : float
            x-shift of the image above, in [0, Lx).
        nonaffine : (N, 3) array
            Non-affine displacement accumulated since the start of the run (eq. 3.10).
        """
        if self._file is None:
            raise ValueError(f"H5MD file {self.path}: writer is closed")
        n = self.n_particles
        data = {"position": positions, "velocity": velocities, "image": images,
                "angular_velocity": omega, "nonaffine_displacement": nonaffine}
        arrays = {}
        for name, arr in data.items():
            a = np.asarray(arr, dtype=_VECTOR_ELEMENTS[name])
            if a.shape != (n, 3):
                raise ValueError(f"{name} has shape {a.shape}: allowed ({n}, 3)")
            arrays[name] = a
        k = self.n_frames
        t = float(time)
        last = getattr(self, "_last_step", None)
        last_t = getattr(self, "_last_time", None)
        if last is not None and int(step) < last:
            raise ValueError(f"step={step} is invalid: allowed an integer >= {last} "
                             f"(the last step in {self.path})")
        if last_t is not None and not t > last_t:
            raise ValueError(f"time={t!r} is invalid: allowed a time > {last_t!r} "
                             f"(the last time in {self.path})")
        strain = self.shear_rate * t
        values = [(self._all["box/edges"], self.box)]
        values += [(self._all[name], a) for name, a in arrays.items()]
        obs = self._file["observables"]
        values += [(obs["lees_edwards_offset"], float(le_offset)),
                   (obs["strain"], strain)]
        for g, v in values:
            for ds in ("step", "time", "value"):
                g[ds].resize(k + 1, axis=0)
            g["step"][k] = int(step)
            g["time"][k] = t
            g["value"][k] = v
        self._all.attrs["n_frames"] = k + 1
        self._last_step, self._last_time = int(step), t
        self._since_flush += 1
        if self._since_flush >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write everything appended so far to disk."""
        if self._file is not None:
            self._file.flush()
            self._since_flush = 0

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._file is not None:
            self._file.flush()
            self._file.close()
            self._file = None

    def __enter__(self) -> "H5MDWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def is_h5md(path: str | Path) -> bool:
    """True if ``path`` starts with the HDF5 signature."""
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89HDF\r\n\x1a\n"
