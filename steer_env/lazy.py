"""Modules loaded on first use, so that ``import steer_env`` stays light (numba's import alone
takes about half a second): ``lazy_module(name)`` returns the module at once and executes it
at its first attribute access (``importlib.util.LazyLoader``)."""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType


def lazy_module(name: str) -> ModuleType:
    """The module ``name``, executed on first attribute access (or already loaded)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ImportError(f"no module named {name!r}")
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    parent, _, child = name.rpartition(".")
    if parent:  # as an import would: the package's attribute (``steer_env.physics.kernel``)
        setattr(sys.modules[parent], child, module)
    loader.exec_module(module)
    return module
