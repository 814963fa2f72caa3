"""Open any hybridshear trajectory as an MDAnalysis Universe plus its shear metadata.

Two kinds are read, told apart by their first bytes (not their names):

* H5MD written by :class:`hybridshear.io.h5md.H5MDWriter` (event-driven MD), through MDAnalysis's
  ``H5MDReader`` (reduced units, ``convert_units=False``), whatever the file's suffix and whether the
  particles group is ``trajectory`` or (older files) ``all``; images, angular velocities, the
  non-affine displacement and the Lees–Edwards offset come from the same file.
* LAMMPS ``dump custom … id type x y z ix iy iz vx vy vz omegax omegay omegaz radius`` of a triclinic
  box sheared by ``fix deform … xy erate … remap v flip yes``, through MDAnalysis's ``DumpReader``;
  the tilt ``xy`` of each frame is the Lees–Edwards shift (offset = xy mod Lx).

Lees–Edwards unwrapping (:class:`LEUnwrapper`): the continuous position of a particle is
``X = x + ix Lx + iy s``, ``Y = y + iy Ly``, ``Z = z + iz Lz`` where ``s`` is the x-shift of the image
above (the LE offset, or the LAMMPS tilt).  Because the offset is only known modulo Lx, the remaining
multiple of Lx is fixed frame by frame by continuity with the mean flow,
``X(t+Δt) ≈ X(t) + Δt [γ̇ (Y(t) + Y(t+Δt))/2 + c]`` (c: the mean x velocity at y = 0); this needs
non-affine displacements below Lx/2 between frames.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from hybridshear.errors import InputError, TrajectoryError  # noqa: F401 (re-exported)
from hybridshear.io.h5md import is_h5md, particles_group
from hybridshear.lees_edwards import unwrap_x

_LAMMPS_EXTRA = ("ix", "iy", "iz", "omegax", "omegay", "omegaz", "radius")


@dataclass
class ShearFrame:
    """One frame with everything the analysis needs, in float64.

    ``positions`` are as stored: EDMD wrapped into [0, L); LAMMPS relative to the box origin, in the
    tilted cell (possibly slightly outside it between re-neighbourings).  ``velocities`` are
    lab-frame velocities consistent with those positions.  ``unwrapped`` is filled by
    :class:`LEUnwrapper`.
    """

    index: int
    step: int
    time: float
    box: np.ndarray
    le_offset: float
    shift: float
    positions: np.ndarray
    velocities: np.ndarray | None
    omega: np.ndarray | None
    images: np.ndarray | None
    nonaffine: np.ndarray | None
    unwrapped: np.ndarray | None = None


@dataclass
class ShearMeta:
    """Shear metadata of a trajectory (one entry per frame where it varies).

    Attributes
    ----------
    path, format, method : the file, ``"h5md"`` or ``"lammpsdump"``, ``"edmd"`` or ``"lammps"``.
    n_particles : int
    shear_rate : float
        γ̇ (from the file; for a dump fitted from the tilt unless given).
    steps, times, strain, le_offset : (T,) arrays
        Step counter, time, accumulated strain γ̇ t (or unwrapped tilt / Ly), offset in [0, Lx).
    shift : (T,) array
        The x-shift of the image above used for unwrapping (offset for H5MD, raw tilt for LAMMPS).
    box : (T, 3) array
        Lx, Ly, Lz of the orthogonal (Lees–Edwards) cell.
    diameters : (N,) array
    has_angular_velocity, has_nonaffine, has_images, has_velocities : bool
    scene : dict
        The run's inputs when the file carries them (H5MD), else what is known.
    notes : list of str
        Assumptions made while reading (e.g. a time step inferred from the tilt).
    """

    path: Path
    format: str
    method: str
    n_particles: int
    shear_rate: float
    steps: np.ndarray
    times: np.ndarray
    strain: np.ndarray
    le_offset: np.ndarray
    shift: np.ndarray
    box: np.ndarray
    diameters: np.ndarray
    has_angular_velocity: bool
    has_nonaffine: bool
    has_images: bool
    has_velocities: bool
    scene: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    _extras: Callable[[int, Any], dict[str, np.ndarray | None]] | None = field(
        default=None, repr=False)
    _closers: list[Callable[[], None]] = field(default_factory=list, repr=False)

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    def __repr__(self) -> str:  # the per-frame arrays would print thousands of lines
        t = self.times
        span = f"t {t[0]:.6g}…{t[-1]:.6g}" if t.size else "no frames"
        return (f"ShearMeta({str(self.path)!r}, {self.format}, {self.method}, "
                f"N={self.n_particles}, {self.n_frames} frames, {span}, "
                f"shear_rate={self.shear_rate:.6g})")

    def frame(self, ts) -> ShearFrame:
        """Build the :class:`ShearFrame` of the MDAnalysis timestep ``ts`` (current frame)."""
        k = int(ts.frame)
        extra = self._extras(k, ts) if self._extras else {}
        vel = np.asarray(ts.velocities, dtype=np.float64) if self.has_velocities else None
        pos = np.asarray(ts.positions, dtype=np.float64)
        for name, a in (("positions", pos), ("velocities", vel),
                        ("angular velocities", extra.get("omega")),
                        ("non-affine displacements", extra.get("nonaffine"))):
            if a is not None and not np.all(np.isfinite(a)):
                bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
                raise TrajectoryError(f"trajectory {self.path}: frame {k} has non-finite {name} "
                                      f"(NaN or inf) for {bad.size} of {a.shape[0]} particles "
                                      f"(first: particle index {bad[0]})")
        return ShearFrame(index=k, step=int(self.steps[k]), time=float(self.times[k]),
                          box=self.box[k], le_offset=float(self.le_offset[k]),
                          shift=float(self.shift[k]),
                          positions=pos, velocities=vel,
                          omega=extra.get("omega"), images=extra.get("images"),
                          nonaffine=extra.get("nonaffine"))

    def uniform_dt(self, frames: np.ndarray | None = None, rtol: float = 1e-6) -> float:
        """The constant time between the frames used; raise :class:`TrajectoryError` if not."""
        t = self.times if frames is None else self.times[np.asarray(frames)]
        if t.size < 2:
            raise TrajectoryError(f"trajectory {self.path}: needs at least 2 frames, has {t.size}")
        d = np.diff(t)
        dt = float(np.mean(d))
        if dt <= 0 or np.max(np.abs(d - dt)) > rtol * max(abs(dt), 1e-300) + 1e-12 * abs(t[-1]):
            raise TrajectoryError(f"trajectory {self.path}: frames are not equally spaced in time "
                                  f"(dt from {d.min():.6g} to {d.max():.6g}); time correlations "
                                  "need a constant frame interval")
        return dt

    def close(self) -> None:
        """Close the files behind this trajectory (the Universe's reader included)."""
        for c in self._closers:
            c()
        self._closers.clear()


class LEUnwrapper:
    """Lees–Edwards-aware unwrapping, fed frames in time order (see the module docstring).

    Parameters
    ----------
    shear_rate : float
        γ̇.
    """

    def __init__(self, shear_rate: float) -> None:
        self.shear_rate = float(shear_rate)
        self._prev: tuple | None = None
        self._iyz: np.ndarray | None = None

    def update(self, fr: ShearFrame) -> np.ndarray:
        """Return (and store in ``fr.unwrapped``) the continuous positions of frame ``fr``."""
        Lx, Ly, Lz = (float(v) for v in fr.box)
        p = fr.positions
        if fr.images is not None:
            im = fr.images
            Y = p[:, 1] + im[:, 1] * Ly
            Z = p[:, 2] + im[:, 2] * Lz
            Xc = unwrap_x(p[:, 0], im[:, 0], im[:, 1], Lx, fr.shift)
        else:  # no image counters: count y and z crossings from frame to frame
            if self._prev is None:
                self._iyz = np.zeros((p.shape[0], 2))
            else:
                praw = self._prev[4]
                self._iyz[:, 0] -= np.round((p[:, 1] - praw[:, 1]) / Ly)
                self._iyz[:, 1] -= np.round((p[:, 2] - praw[:, 2]) / Lz)
            Y = p[:, 1] + self._iyz[:, 0] * Ly
            Z = p[:, 2] + self._iyz[:, 1] * Lz
            Xc = unwrap_x(p[:, 0], 0, self._iyz[:, 0], Lx, fr.shift)
        if self._prev is None:
            X = Xc
        else:
            X0, Y0, t0, c0, _ = self._prev
            dt = fr.time - t0
            c1 = self._mean_flow_intercept(fr)
            if c1 is None or c0 is None:  # circular mean of the residual fixes c Δt mod Lx
                r = Xc - X0 - dt * self.shear_rate * 0.5 * (Y0 + Y)
                cdt = Lx / (2 * np.pi) * np.angle(np.mean(np.exp(2j * np.pi * r / Lx)))
            else:
                cdt = 0.5 * (c0 + c1) * dt
            pred = X0 + dt * self.shear_rate * 0.5 * (Y0 + Y) + cdt
            X = Xc + Lx * np.round((pred - Xc) / Lx)
        c = self._mean_flow_intercept(fr)
        self._prev = (X, Y, fr.time, c, p)
        fr.unwrapped = np.column_stack((X, Y, Z))
        return fr.unwrapped

    def _mean_flow_intercept(self, fr: ShearFrame) -> float | None:
        if fr.velocities is None:
            return None
        return float(np.mean(fr.velocities[:, 0] - self.shear_rate * fr.positions[:, 1]))


# ---------------------------------------------------------------------------------------- H5MD
def _open_h5md(path: Path) -> tuple[Any, ShearMeta]:
    import h5py
    import MDAnalysis as mda
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise TrajectoryError(f"trajectory {path}: HDF5 file cannot be opened, truncated or "
                              f"damaged ({exc})") from None
    try:
        try:
            part = particles_group(f)  # particles/trajectory (particles/all before the rename)
            par = f["parameters/hybridshear"].attrs
            pos = part["position/value"]
            n_ok = int(part.attrs["n_frames"])
        except KeyError as exc:
            raise TrajectoryError(f"trajectory {path}: not a hybridshear H5MD file (missing "
                                  f"{exc.args[0] if exc.args else exc})") from None
        lengths = {g: part[g]["value"].shape[0] for g in ("position", "velocity", "image")}
        lengths["lees_edwards_offset"] = f["observables/lees_edwards_offset/value"].shape[0]
        if any(v != n_ok for v in lengths.values()):
            raise TrajectoryError(f"trajectory {path}: frame {n_ok} was only partly written "
                                  f"(datasets have {sorted(set(lengths.values()))} frames); "
                                  "re-open it with H5MDWriter(..., mode='a') to trim it")
        if n_ok == 0:
            raise TrajectoryError(f"trajectory {path}: contains no frames")
        n = int(pos.shape[1])
        if n == 0:
            raise TrajectoryError(f"trajectory {path}: frames hold 0 particles")
        shear_rate = float(par["shear_rate"])
        scene = json.loads(par["scene"]) if "scene" in par else {}
        steps = np.asarray(part["position/step"][:n_ok], dtype=np.int64)
        times = np.asarray(part["position/time"][:n_ok], dtype=np.float64)
        box = np.asarray(part["box/edges/value"][:n_ok], dtype=np.float64)
        offset = np.asarray(f["observables/lees_edwards_offset/value"][:n_ok], dtype=np.float64)
        strain = (np.asarray(f["observables/strain/value"][:n_ok], dtype=np.float64)
                  if "observables/strain" in f else shear_rate * times)
        diam = (np.asarray(part["diameter"][()], dtype=np.float64) * np.ones(n)
                if "diameter" in part else np.ones(n))
        has_omega = "angular_velocity" in part
        has_na = "nonaffine_displacement" in part
    except TrajectoryError:
        f.close()
        raise
    except (KeyError, ValueError, TypeError, OSError, IndexError) as exc:
        f.close()
        raise TrajectoryError(f"trajectory {path}: not a complete hybridshear H5MD file "
                              f"({type(exc).__name__}: {exc})") from None
    try:
        # the MINIMAL topology guesses the format from the extension: build it explicitly
        u = mda.Universe.empty(n, trajectory=False)
        u.add_TopologyAttr("radii", diam / 2)
        u.load_new(str(path), format="H5MD", convert_units=False)
    except Exception as exc:  # MDAnalysis raises many kinds
        f.close()
        raise TrajectoryError(f"trajectory {path}: MDAnalysis cannot read it ({exc})") from None

    def extras(k: int, ts) -> dict[str, np.ndarray | None]:
        return {"images": np.asarray(part["image/value"][k], dtype=np.float64),
                "omega": (np.asarray(part["angular_velocity/value"][k], dtype=np.float64)
                          if has_omega else None),
                "nonaffine": (np.asarray(part["nonaffine_displacement/value"][k],
                                         dtype=np.float64) if has_na else None)}

    meta = ShearMeta(path=path, format="h5md", method="edmd", n_particles=n,
                     shear_rate=shear_rate, steps=steps, times=times, strain=strain,
                     le_offset=offset, shift=offset.copy(), box=box, diameters=diam,
                     has_angular_velocity=has_omega, has_nonaffine=has_na, has_images=True,
                     has_velocities="velocity" in part, scene=scene, _extras=extras,
                     _closers=[u.trajectory.close, f.close])
    return u, meta


# ---------------------------------------------------------------------------------------- LAMMPS
def _scan_dump(path: Path) -> tuple[int, list[int], np.ndarray, np.ndarray, list[str]]:
    """Read the header of every frame: (n_atoms, offsets, steps, bounds (T,3,3), columns)."""
    offsets, steps, bounds = [], [], []
    columns: list[str] = []
    with open(path, "rb") as fh:
        first = fh.readline()
        if not first.startswith(b"ITEM: TIMESTEP"):
            raise TrajectoryError(f"trajectory {path}: neither an H5MD file nor a LAMMPS dump "
                                  "(no HDF5 signature, no 'ITEM: TIMESTEP' header)")
        fh.seek(0)
        n_atoms = None
        while True:
            start = fh.tell()
            line = fh.readline()
            if not line:
                break
            if not line.strip():
                continue
            try:
                if not line.startswith(b"ITEM: TIMESTEP"):
                    raise ValueError("expected 'ITEM: TIMESTEP'")
                step = int(fh.readline())
                if not fh.readline().startswith(b"ITEM: NUMBER OF ATOMS"):
                    raise ValueError("expected 'ITEM: NUMBER OF ATOMS'")
                n = int(fh.readline())
                if n <= 0:
                    raise ValueError(f"it holds {n} atoms")
                if n_atoms is None:
                    n_atoms = n
                elif n != n_atoms:
                    raise ValueError(f"number of atoms changes from {n_atoms} to {n}")
                bl = fh.readline()
                if not bl.startswith(b"ITEM: BOX BOUNDS"):
                    raise ValueError("expected 'ITEM: BOX BOUNDS'")
                tric = b"xy" in bl
                b = []
                for _ in range(3):
                    vals = [float(v) for v in fh.readline().split()]
                    if len(vals) != (3 if tric else 2):
                        raise ValueError("box bounds line has the wrong number of values")
                    b.append(vals + ([0.0] if not tric else []))
                al = fh.readline()
                if not al.startswith(b"ITEM: ATOMS"):
                    raise ValueError("expected 'ITEM: ATOMS'")
                cols = al.decode().split()[2:]
                if not columns:
                    columns = cols
                elif cols != columns:
                    raise ValueError("the atom columns change between frames")
                _skip_atom_lines(fh, n, path, cols.index("id") if "id" in cols else None)
            except ValueError as exc:
                raise TrajectoryError(f"trajectory {path}: frame {len(offsets)} (byte {start}) "
                                      f"is not a readable LAMMPS dump frame: {exc}") from None
            offsets.append(start)
            steps.append(step)
            bounds.append(b)
    if not offsets:
        raise TrajectoryError(f"trajectory {path}: contains no frames")
    return int(n_atoms), offsets, np.asarray(steps, dtype=np.int64), np.asarray(bounds), columns


def _skip_atom_lines(fh, n: int, path: Path, id_col: int | None = None) -> None:
    """Skip the ``n`` atom lines of a frame, checking that they are all there and (if the ``id``
    column is column ``id_col``) that no id occurs twice."""
    readline = fh.readline
    line = b"\n"
    ids: set[bytes] = set()
    for i in range(n):
        line = readline()
        if line[:4] == b"ITEM" or not line:
            raise ValueError(f"the frame is cut short after {i} of {n} atom lines")
        if id_col is not None:
            tok = line.split(None, id_col + 1)
            if len(tok) <= id_col:
                raise ValueError(f"atom line {i} has no id column")
            ids.add(tok[id_col])
    if not line.endswith(b"\n"):
        raise ValueError(f"the last atom line is cut short")
    if id_col is not None and len(ids) != n:
        raise ValueError(f"duplicate atom ids ({n - len(ids)} of {n} lines repeat an id); "
                         "each atom must appear once per frame")


def _open_dump(path: Path, dt: float | None, shear_rate: float | None) -> tuple[Any, ShearMeta]:
    import MDAnalysis as mda
    n, offsets, steps, bounds, columns = _scan_dump(path)
    missing = [c for c in ("id", "x", "y", "z") if c not in columns]
    if missing and not all(c in columns for c in ("xs", "ys", "zs")):
        raise TrajectoryError(f"trajectory {path}: LAMMPS dump lacks columns {missing} "
                              "(need id and x y z or xs ys zs)")
    # triclinic bounds → conventional lengths and tilt (docs.lammps.org/Howto_triclinic.html)
    xlo_b, xhi_b, xy = bounds[:, 0, 0], bounds[:, 0, 1], bounds[:, 0, 2]
    xz, yz = bounds[:, 1, 2], bounds[:, 2, 2]
    xlo = xlo_b - np.minimum.reduce([np.zeros_like(xy), xy, xz, xy + xz])
    xhi = xhi_b - np.maximum.reduce([np.zeros_like(xy), xy, xz, xy + xz])
    ylo = bounds[:, 1, 0] - np.minimum(0.0, yz)
    yhi = bounds[:, 1, 1] - np.maximum(0.0, yz)
    box = np.column_stack((xhi - xlo, yhi - ylo, bounds[:, 2, 1] - bounds[:, 2, 0]))
    if np.any(np.abs(xz) > 0) or np.any(np.abs(yz) > 0):
        raise TrajectoryError(f"trajectory {path}: only xy shear is supported (xz or yz tilt "
                              "is nonzero)")
    Lx, Ly = box[:, 0], box[:, 1]
    # unwrap the tilt over flips (flip changes xy by a multiple of Lx)
    tilt_u = xy.astype(np.float64).copy()
    notes: list[str] = []
    if dt is None:
        side = Path(str(path) + ".json")
        if side.exists():
            try:
                sd = json.loads(side.read_text())
                dt = float(sd["dt"]) if "dt" in sd else None
                shear_rate = shear_rate if shear_rate is not None else sd.get("shear_rate")
            except (OSError, ValueError, TypeError) as exc:
                raise TrajectoryError(f"trajectory {path}: sidecar {side} unreadable ({exc})") \
                    from None
    if dt is not None:
        if not dt > 0:
            raise TrajectoryError(f"dt={dt} is invalid: allowed a number > 0")
        times = steps * float(dt)
        for k in range(1, len(xy)):
            d = xy[k] - xy[k - 1]
            expect = (shear_rate or 0.0) * Ly[k] * (times[k] - times[k - 1])
            d -= Lx[k] * np.round((d - expect) / Lx[k])
            tilt_u[k] = tilt_u[k - 1] + d
        if shear_rate is None:
            if len(times) > 1 and np.ptp(times) > 0:
                shear_rate = float(np.polyfit(times, tilt_u / Ly, 1)[0])
                notes.append("shear rate fitted from the box tilt")
            else:
                shear_rate = 0.0
    else:
        for k in range(1, len(xy)):
            d = xy[k] - xy[k - 1]
            d -= Lx[k] * np.round(d / Lx[k])
            tilt_u[k] = tilt_u[k - 1] + d
        if shear_rate is None:
            shear_rate = 1.0
            notes.append("shear rate assumed 1 (reduced units)")
        if len(steps) > 1 and np.ptp(tilt_u) > 0 and shear_rate > 0:
            dt = float(np.polyfit(steps.astype(np.float64), tilt_u / Ly, 1)[0]) / shear_rate
            times = steps * dt
            notes.append(f"time step dt={dt:.10g} inferred from the box tilt")
        elif len(steps) == 1:
            dt, times = 1.0, steps * 1.0
            notes.append("single frame: time = step")
        else:
            raise TrajectoryError(f"trajectory {path}: time step unknown (the box is not sheared); "
                                  "pass dt")
    strain = tilt_u / Ly
    offset = np.mod(xy, Lx)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u = mda.Universe(str(path), format="LAMMPSDUMP", topology_format="LAMMPSDUMP",
                             dt=float(dt), additional_columns=[c for c in _LAMMPS_EXTRA
                                                               if c in columns])
    except Exception as exc:
        raise TrajectoryError(f"trajectory {path}: MDAnalysis cannot read it ({exc})") from None
    if u.trajectory.n_frames != len(offsets):
        raise TrajectoryError(f"trajectory {path}: MDAnalysis sees {u.trajectory.n_frames} frames, "
                              f"the file holds {len(offsets)} (blank or odd lines?)")
    has_im = all(c in columns for c in ("ix", "iy", "iz"))
    has_om = all(c in columns for c in ("omegax", "omegay", "omegaz"))
    has_v = all(c in columns for c in ("vx", "vy", "vz"))
    if "radius" in columns:
        u.trajectory[0]
        diam = 2.0 * np.asarray(u.trajectory.ts.data["radius"], dtype=np.float64)
    else:
        diam = np.ones(n)
        notes.append("no radius column: diameters 1")

    def extras(k: int, ts) -> dict[str, np.ndarray | None]:
        d = ts.data
        return {"images": (np.column_stack([d["ix"], d["iy"], d["iz"]]) if has_im else None),
                "omega": (np.column_stack([d["omegax"], d["omegay"], d["omegaz"]]).astype(
                    np.float64) if has_om else None),
                "nonaffine": None}

    scene = {"n_particles": n, "shear_rate": shear_rate, "dt": dt,
             "phi": float(np.pi / 6 * np.sum(diam ** 3) / np.prod(box[0]))}
    meta = ShearMeta(path=path, format="lammpsdump", method="lammps", n_particles=n,
                     shear_rate=float(shear_rate), steps=steps, times=np.asarray(times, float),
                     strain=strain, le_offset=offset, shift=xy.astype(np.float64), box=box,
                     diameters=diam, has_angular_velocity=has_om, has_nonaffine=False,
                     has_images=has_im, has_velocities=has_v, scene=scene, notes=notes,
                     _extras=extras, _closers=[u.trajectory.close])
    return u, meta


def open_trajectory(path: str | Path, *, dt: float | None = None,
                    shear_rate: float | None = None) -> tuple[Any, ShearMeta]:
    """Open an EDMD H5MD file or a LAMMPS dump.

    Parameters
    ----------
    path : str or Path
        The trajectory; its kind is detected from its content.
    dt : float, optional
        LAMMPS dumps only: the MD time step (time = step × dt).  Without it, a sidecar
        ``PATH.json`` with ``{"dt": …}`` is used, else dt is inferred from the box tilt assuming
        ``shear_rate`` (default 1, the reduced unit).
    shear_rate : float, optional
        LAMMPS dumps only: γ̇ (else fitted from the tilt).

    Returns
    -------
    universe : MDAnalysis.Universe
        With the shear metadata attached as ``universe.shear`` (so an analysis takes the universe
        alone: ``ShearMSD(universe)``; :func:`load_trajectory` returns just this).
    meta : ShearMeta

    Raises
    ------
    TrajectoryError
        Missing, truncated or foreign files; the message names the file.
    """
    p = Path(path)
    if not p.is_file():
        raise TrajectoryError(f"trajectory {p}: no such file")
    try:
        h5 = is_h5md(p)
    except OSError as exc:
        raise TrajectoryError(f"trajectory {p}: cannot be read ({exc})") from None
    try:
        u, meta = _open_h5md(p) if h5 else _open_dump(p, dt, shear_rate)
    except (OSError, RuntimeError) as exc:  # h5py on a damaged file: RuntimeError, OSError
        raise TrajectoryError(f"trajectory {p}: damaged, cannot be read ({exc})") from None
    try:
        _check_times(meta)
    except TrajectoryError:
        meta.close()
        raise
    u.shear = meta
    return u, meta


def load_trajectory(path: str | Path, *, dt: float | None = None,
                    shear_rate: float | None = None) -> Any:
    """Open a trajectory (:func:`open_trajectory`) as one object: the MDAnalysis Universe with
    its :class:`ShearMeta` attached as ``universe.shear``.

    Examples
    --------
    >>> u = load_trajectory("run.h5md")            # doctest: +SKIP
    >>> ShearMSD(u).run().D                         # doctest: +SKIP
    """
    return open_trajectory(path, dt=dt, shear_rate=shear_rate)[0]


def _check_times(meta: ShearMeta) -> None:
    """Frame times must be finite and never decrease (a repeated time — a frame written twice
    around a restart — is allowed; the analysis uses it once)."""
    t = meta.times
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise TrajectoryError(f"trajectory {meta.path}: frame {k} has a non-finite time")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise TrajectoryError(f"trajectory {meta.path}: frame {k} has time {t[k]:.6g}, before "
                              f"frame {k - 1}'s {t[k - 1]:.6g} ({back.size} such step(s)); "
                              "allowed frames in increasing time")
    if not np.all(np.isfinite(meta.box)) or np.any(meta.box <= 0):
        raise TrajectoryError(f"trajectory {meta.path}: box edges must be finite and > 0")


def write_lammps_dump(path: str | Path, frames: list[dict[str, Any]], *, lo=(0.0, 0.0, 0.0),
                      fmt: str = "%.10g") -> None:
    """Write frames as a LAMMPS ``dump custom`` of a triclinic box (for tests and conversions).

    Each frame is a dict with ``step``, ``box`` (Lx, Ly, Lz), ``xy`` (tilt), ``positions`` (N,3, in the
    tilted cell, relative to ``lo``), ``images`` (N,3 int), ``velocities``, ``omega`` (N,3) and
    ``radius`` (N,).  Columns: ``id type x y z ix iy iz vx vy vz omegax omegay omegaz radius``.
    """
    lo = np.asarray(lo, dtype=np.float64)
    with open(path, "w") as fh:
        for fr in frames:
            Lx, Ly, Lz = (float(v) for v in fr["box"])
            xy = float(fr["xy"])
            n = len(fr["positions"])
            xlo, ylo, zlo = lo
            fh.write(f"ITEM: TIMESTEP\n{int(fr['step'])}\nITEM: NUMBER OF ATOMS\n{n}\n")
            fh.write("ITEM: BOX BOUNDS xy xz yz pp pp pp\n")
            f3 = f"{fmt} {fmt} {fmt}\n"
            fh.write(f3 % (xlo + min(0.0, xy), xlo + Lx + max(0.0, xy), xy))
            fh.write(f3 % (ylo, ylo + Ly, 0.0))
            fh.write(f3 % (zlo, zlo + Lz, 0.0))
            fh.write("ITEM: ATOMS id type x y z ix iy iz vx vy vz omegax omegay omegaz radius\n")
            pos = np.asarray(fr["positions"], dtype=np.float64) + lo
            im = np.asarray(fr["images"], dtype=np.int64)
            vel = np.asarray(fr["velocities"], dtype=np.float64)
            om = np.asarray(fr["omega"], dtype=np.float64)
            rad = np.broadcast_to(np.asarray(fr.get("radius", 0.5), dtype=np.float64), (n,))
            line = (f"%d 1 {fmt} {fmt} {fmt} %d %d %d {fmt} {fmt} {fmt} {fmt} {fmt} {fmt} "
                    f"{fmt}\n")
            for i in range(n):
                fh.write(line % (i + 1, *pos[i], *im[i], *vel[i], *om[i], rad[i]))
