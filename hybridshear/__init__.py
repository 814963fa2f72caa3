"""hybridshear: sheared granular flows of inelastic hard spheres, three ways that agree.

Event-driven MD (:mod:`hybridshear.edmd`), Enskog DSMC (:mod:`hybridshear.dsmc`), a LAMMPS
soft-sphere driver (:mod:`hybridshear.lammps`) and closed-form kinetic theory
(:mod:`hybridshear.theory`), with one analysis layer (:mod:`hybridshear.analysis`).
Each method is an entry of :mod:`hybridshear.methods` and returns a :class:`Result`
(:mod:`hybridshear.io.result`); the layers are described in ARCHITECTURE.md.
"""
from hybridshear.errors import SceneError

__version__ = "0.1.0"
__all__ = ["Result", "Scene", "SceneError", "__version__"]


def __getattr__(name):
    if name == "Scene":  # on first use: the console script must start light (Ctrl-C, cli.main)
        from hybridshear.scene import Scene
        return Scene
    if name == "Result":
        from hybridshear.io.result import Result
        return Result
    raise AttributeError(f"module 'hybridshear' has no attribute {name!r}")
