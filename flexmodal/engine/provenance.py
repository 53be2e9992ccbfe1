"""Provenance of a run: library versions and the BLAS thread count (docs/architecture.md,
"Reproducibility metadata").
"""

from __future__ import annotations

import ctypes
import functools
import glob
import importlib.metadata
import os
import platform

import casadi
import numpy as np
import scipy

from flexmodal._version import __version__

__all__ = ["blas_info", "versions"]

_BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@functools.cache
def _blas_static():
    """Numpy's BLAS name, version and the loaded OpenBLAS's thread-count getter (found once)."""
    cfg = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "*openblas*"))
    handles = [ctypes.CDLL(lib) for lib in libs]  # the already loaded library: dlopen returns the same handle
    getters = (
        getattr(h, sym, None)
        for h in handles
        for sym in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_", "openblas_get_num_threads")
    )
    return cfg.get("name"), cfg.get("version"), next((g for g in getters if g is not None), None)


def blas_info() -> dict:
    """Numpy's BLAS and its thread count at run time (results differ at 1e-9 between thread
    counts), read from the loaded OpenBLAS when there is one, and the threading variables.
    """
    name, version, getter = _blas_static()
    return {
        "name": name,
        "version": version,
        "threads": None if getter is None else int(getter()),
        "environment": {k: os.environ[k] for k in _BLAS_ENV if k in os.environ},
    }


@functools.cache
def _control_version() -> str:
    return importlib.metadata.version("control")


def versions() -> dict:
    """Versions of flexmodal, its dependencies, Python and the BLAS in use."""
    return {
        "flexmodal": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "control": _control_version(),
        "casadi": casadi.__version__,  # type: ignore[attr-defined]  # set by casadi at import, not in its stubs
        "python": platform.python_version(),
        "blas": blas_info(),
    }
