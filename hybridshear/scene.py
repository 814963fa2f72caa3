"""The method-neutral scene: validation machinery and the fields every method's scene shares.

Units (DESIGN.md): particle diameter d = 1, mass m = 1, and for sheared steady states the shear rate
γ̇ = 1, so temperatures are in (γ̇ d)², stresses in m γ̇²/d and rates in γ̇.  Flow x, gradient y,
vorticity z; u_x = γ̇ y.

A scene is immutable.  Every field carries its allowed range in its metadata, so the same
table drives validation, the command-line flags and the error messages.  An invalid value raises
:class:`SceneError` whose message is one line naming the parameter and its allowed range.

:class:`BaseScene` holds the fields and the in/out methods; each method's package adds its own
scene class (:class:`hybridshear.edmd.scene.Scene` and ``EDMDScene``,
:class:`hybridshear.dsmc.scene.DSMCScene`, :class:`hybridshear.lammps.scene.LammpsScene`,
:class:`hybridshear.theory.scene.TheoryScene`) with its own defaults and cross-field checks.
``hybridshear.scene.Scene`` (the plain event-driven scene) is still importable from here.
The collapse-guard fields (``collapse_guard``, ``tc_time``, ``v0``) are used by EDMD only but stay
in the base: they are in every scene dict, hence in the sweep-store keys of every method.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from hybridshear.errors import SceneError

#: random close packing; the hard upper bound on φ for any scene
PHI_RCP = 0.64
#: smallest φ of an event-driven run: the cell crossings per collision grow as φ^(-2/3)
#: (measured, N = 108, e_n = 0.9: 185 at φ = 1e-3, 840 at 1e-4, 1.7e4 at 1e-6; 0.2 CPU s per
#: collision at 1e-8), while χ − 1 = 2.5 φ is already below any run's noise: the dilute limit is
#: the Boltzmann/Enskog one of ``dsmc`` and ``theory``
PHI_MIN_EDMD = 1e-4
#: smallest moment of inertia: Δω = k × J/(2I) carries the rounding of J's normal part, a
#: relative energy error ~ε/√I per rough collision (measured: 6e-14 at I = 1e-6, 6e-7 at 1e-20;
#: at 1e-100 T_rot is wrong by 1e68, at 1e-300 it overflows)
INERTIA_MIN = 1e-6


def _param(default, *, kind, lo=None, hi=None, lo_open=False, hi_open=False, choices=None, help=""):
    return field(default=default, metadata=dict(kind=kind, lo=lo, hi=hi, lo_open=lo_open,
                                                hi_open=hi_open, choices=choices, help=help))


_LAMBDA_HELP = {"lambda_start": "initial lambda/l0 (0 = default_window(phi))",
                "lambda_window": "average over lambda/l0 below this (0 = auto)",
                "lambda_end": "stop at this lambda/l0 (0 = auto)"}


def lambda_param(name: str, runs: str):
    """One field of the λ/l0 clock of driven runs (``lambda_start``/``_window``/``_end``), shared
    by the DSMC and the driven EDMD scenes; 0 takes :func:`hybridshear.theory.enskog.default_window`.
    ``runs`` says which runs use it (the start of the help text)."""
    return _param(0.0, kind=float, lo=0.0, hi=10.0, help=f"{runs}: {_LAMBDA_HELP[name]}")


def allowed_range(f: dataclasses.Field) -> str:
    """Human-readable allowed range of a scene field, e.g. ``0 < phi < 0.64``."""
    m = f.metadata
    if m.get("choices"):
        return "one of " + ", ".join(map(str, m["choices"]))
    lo, hi = m.get("lo"), m.get("hi")
    kind = "an integer" if m["kind"] is int else "a number"
    if lo is not None and hi is not None:
        return (f"{kind} with {lo} {'<' if m['lo_open'] else '<='} {f.name} "
                f"{'<' if m['hi_open'] else '<='} {hi}")
    if lo is not None:
        return f"{kind} with {f.name} {'>' if m['lo_open'] else '>='} {lo}"
    if hi is not None:
        return f"{kind} with {f.name} {'<' if m['hi_open'] else '<='} {hi}"
    return kind


def coerce(f: dataclasses.Field, value: Any) -> Any:
    """Convert and range-check one value for field ``f``; raise :class:`SceneError` if invalid."""
    m = f.metadata
    kind = m["kind"]
    bad = SceneError(f"{f.name}={value!r} is invalid: allowed {allowed_range(f)}")
    if kind is str:
        if not isinstance(value, str) or (m.get("choices") and value not in m["choices"]):
            raise bad
        return value
    if isinstance(value, bool):
        raise bad
    try:
        if kind is int:
            if isinstance(value, float):
                if not value.is_integer():
                    raise bad
                value = int(value)
            elif isinstance(value, str):
                try:  # exact for integer literals (float() rounds above 2**53)
                    value = int(value)
                except ValueError:
                    fv = float(value)
                    if not math.isfinite(fv) or not fv.is_integer():
                        raise bad from None
                    value = int(fv)
            else:
                value = int(value)
        else:
            value = float(value)
    except (TypeError, ValueError, OverflowError):
        raise bad from None
    if kind is float and not math.isfinite(value):
        raise bad
    lo, hi = m.get("lo"), m.get("hi")
    if lo is not None and (value < lo or (m["lo_open"] and value == lo)):
        raise bad
    if hi is not None and (value > hi or (m["hi_open"] and value == hi)):
        raise bad
    return value


def fcc_sizes_near(n: int) -> tuple[int, int]:
    """The valid FCC particle numbers 4k³ just below and just above ``n`` (k ≥ 2)."""
    k = max(2, int(round((max(n, 1) / 4.0) ** (1.0 / 3.0))))
    cands = sorted({4 * j ** 3 for j in range(max(2, k - 2), k + 3)})
    below = max([c for c in cands if c <= n], default=32)
    above = min([c for c in cands if c >= n], default=cands[-1])
    return below, above


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """Parse a TOML file; a missing or malformed one raises :class:`SceneError` naming it
    (``what`` says which kind of file, e.g. ``"scene file"``)."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SceneError(f"{what} {path}: not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{what} {path}: not valid TOML ({exc})") from None


def check_fcc(n: int) -> None:
    """Raise :class:`SceneError` unless ``n`` = 4k³ ≥ 32 (the FCC start of EDMD and LAMMPS)."""
    k = round((n / 4) ** (1 / 3))
    if 4 * k ** 3 != n:
        lo, hi = fcc_sizes_near(n)
        raise SceneError(f"n_particles={n} is invalid: the FCC start needs N = 4k^3 >= 32 "
                         f"(nearest valid values {lo} and {hi})")


@dataclass(frozen=True)
class BaseScene:
    """A physical state point plus its run lengths (the fields shared by every method).

    Parameters
    ----------
    phi : float
        Packing fraction φ = (π/6) n d³, 0 < φ < 0.64; event-driven runs need φ ≥ 1e-4
        (``PHI_MIN_EDMD``).
    e_n : float
        Normal coefficient of restitution, 0 < e_n ≤ 1 (Kumaran 2009, eq. 2.1).
    e_t : float
        Tangential coefficient of restitution, −1 ≤ e_t ≤ 1; −1 is smooth spheres (eq. 2.2).
    inertia : float
        Moment of inertia in units of m d², 1e-6 ≤ I ≤ 0.25 (0.1 for a uniform sphere; Kumaran 2009:
        0 < I ≤ 0.25, the lower bound is numerical, see ``INERTIA_MIN``).
    n_particles : int
        Number of particles; event-driven runs start from FCC and need N = 4k³ ≥ 32.
    shear_rate : float
        γ̇ ≥ 0.  0 means elastic-equilibrium style runs in a periodic box at T = 1.
    collapse_guard : str
        ``none``, ``tc`` (a collision within ``tc_time`` of either particle's previous one is
        elastic; Luding & McNamara 1998) or ``velocity`` (e_n → 1 below impact speed ``v0``).
    tc_time : float
        The TC model's time window, in 1/γ̇ (or in d √(m/T) when γ̇ = 0).
    v0 : float
        Impact speed below which the velocity-dependent e_n rises towards 1.
    seed : int
        Random seed of the initial velocities.
    equilibrate, produce : float
        Run lengths in collisions per particle (Kumaran 2009: 2×10⁴ each).
    n_blocks : int
        Number of blocks the production run is cut into for standard errors.
    """

    #: the method's registry name (:mod:`hybridshear.methods`); set by each method's subclass
    method: ClassVar[str] = ""

    phi: float = _param(0.5, kind=float, lo=0.0, hi=PHI_RCP, lo_open=True, hi_open=True,
                        help="packing fraction (pi/6) n d^3")
    e_n: float = _param(0.9, kind=float, lo=0.0, hi=1.0, lo_open=True,
                        help="normal coefficient of restitution")
    e_t: float = _param(-1.0, kind=float, lo=-1.0, hi=1.0,
                        help="tangential coefficient of restitution (-1 = smooth)")
    inertia: float = _param(0.1, kind=float, lo=INERTIA_MIN, hi=0.25,
                            help="moment of inertia in m d^2")
    n_particles: int = _param(500, kind=int, lo=32, help="number of particles (4k^3 for FCC)")
    shear_rate: float = _param(1.0, kind=float, lo=0.0, hi=1e6,
                               help="shear rate (0 = equilibrium at T = 1)")
    collapse_guard: str = _param("tc", kind=str, choices=("none", "tc", "velocity"),
                                 help="inelastic-collapse guard")
    tc_time: float = _param(1e-7, kind=float, lo=0.0, hi=1.0, lo_open=True,
                            help="TC-model time window")
    v0: float = _param(1e-3, kind=float, lo=0.0, hi=10.0, lo_open=True,
                       help="impact speed of the velocity-dependent e_n")
    seed: int = _param(1, kind=int, lo=0, hi=2**63 - 1, help="random seed")
    equilibrate: float = _param(2e4, kind=float, lo=0.0, hi=1e9,
                                help="equilibration, collisions per particle")
    produce: float = _param(2e4, kind=float, lo=0.0, hi=1e9, lo_open=True,
                            help="production, collisions per particle")
    n_blocks: int = _param(20, kind=int, lo=2, hi=10000, help="blocks for standard errors")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, coerce(f, getattr(self, f.name)))
        self._check()

    def _check(self) -> None:
        """Checks between fields; each method's scene overrides this."""

    # --- derived quantities -------------------------------------------------------------
    @property
    def number_density(self) -> float:
        """n = 6φ/π (d = 1)."""
        return 6.0 * self.phi / math.pi

    @property
    def rough(self) -> bool:
        """True when the tangential restitution couples rotation (e_t > −1)."""
        return self.e_t > -1.0

    # --- in and out ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """All inputs as a plain dict (written into every result document)."""
        d = dataclasses.asdict(self)
        d["method"] = self.method
        return d

    def replace(self, **changes: Any) -> "BaseScene":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "BaseScene":
        """Build from a dict; unknown keys are an error naming them."""
        d = dict(d)
        d.pop("method", None)
        unknown = sorted(set(d) - set(cls.field_names()))
        if unknown:
            raise SceneError(f"unknown scene parameter {unknown[0]!r}: allowed "
                             + ", ".join(cls.field_names()))
        return cls(**d)

    @classmethod
    def from_toml(cls, path: str | Path) -> "BaseScene":
        """Read a scene from a TOML file (top-level keys, or a ``[scene]`` table)."""
        path = Path(path)
        data = read_toml(path, "scene file")
        if "scene" in data and isinstance(data["scene"], dict):
            data = data["scene"]
        if not data:  # an empty (or truncated to nothing) file: not a scene of all defaults
            raise SceneError(f"scene file {path}: holds no scene keys; allowed a TOML file of "
                             f"scene keys (phi = 0.5, e_n = 0.9, …)")
        try:
            return cls.from_dict(data)
        except SceneError as exc:
            raise SceneError(f"scene file {path}: {exc}") from None

    def to_toml(self) -> str:
        """The scene as TOML text (round-trips through :meth:`from_toml`)."""
        lines = []
        for k, v in dataclasses.asdict(self).items():
            lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}")
        return "\n".join(lines) + "\n"

    @classmethod
    def add_arguments(cls, parser, names: list[str] | None = None) -> None:
        """Add ``--flag`` options for the scene fields (values validated later by the Scene)."""
        for f in dataclasses.fields(cls):
            if names is not None and f.name not in names:
                continue
            flag = "--" + f.name.replace("_", "-")
            parser.add_argument(flag, dest=f.name, default=None, metavar=f.name.upper(),
                                help=f"{f.metadata['help']} ({allowed_range(f)}; "
                                     f"default {f.default})")
        parser.add_argument("--scene", dest="scene_file", default=None, metavar="TOML",
                            help="read the scene from a TOML file (flags override it)")

    @classmethod
    def from_args(cls, ns) -> "BaseScene":
        """Build from an argparse namespace made with :meth:`add_arguments`."""
        base: dict[str, Any] = {}
        if getattr(ns, "scene_file", None):
            base = cls.from_toml(ns.scene_file).to_dict()
            base.pop("method", None)
        for name in cls.field_names():
            v = getattr(ns, name, None)
            if v is not None:
                base[name] = v
        return cls(**base)


def __getattr__(name: str):
    # compatibility: the plain event-driven scene, defined in its method's package
    if name == "Scene":
        from hybridshear.edmd.scene import Scene
        return Scene
    raise AttributeError(f"module 'hybridshear.scene' has no attribute {name!r}")
