"""Modules imported on first use (docs/architecture.md, "Start-up").

python-control takes about 0.9 s to import (scipy.signal, matplotlib), more than the rest of
``import flexmodal``, while a simulation, the reproduction and the studies use it only to hand a
model or a law to python-control or to design an observer; matplotlib's pyplot (0.3 s) serves
only ``Result.plot``. The modules that use them bind ``control = deferred("control")`` at their
top, as they would ``import control``: the name is the real module once any attribute is read
(:class:`importlib.util.LazyLoader`), and the import happens then.
"""

from __future__ import annotations

import importlib.util
import sys

__all__ = ["deferred"]


def deferred(name: str):
    """The module ``name``, executed on the first access to one of its attributes.

    An already imported module is returned as it is. Raises ModuleNotFoundError at once (not on
    first use) when the module is not installed.
    """
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    return module
