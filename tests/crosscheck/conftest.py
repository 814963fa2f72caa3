"""The cross-check suite runs the comparisons of ``workflows/crosscheck.py`` (imported from there)."""
import importlib.util
import sys
from pathlib import Path

import pytest

_WORKFLOWS = Path(__file__).resolve().parents[2] / "workflows"


def load_workflow(stem: str):
    """``workflows/<stem>.py`` as a module (loaded once per session)."""
    name = f"hybridshear_workflow_{stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, _WORKFLOWS / f"{stem}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


@pytest.fixture(scope="session")
def workflow():
    """The loader of ``workflows/<stem>.py`` modules."""
    return load_workflow


@pytest.fixture(scope="session")
def crosscheck():
    """The ``workflows/crosscheck.py`` module."""
    return load_workflow("crosscheck")
