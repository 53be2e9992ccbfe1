"""flexmodal: distributed (PDE) and modal (ODE) models of a flexible link, compared side by side.

The full models (:func:`fd_model`, :func:`fem_model`), the exact modes (:func:`exact_frequencies`,
:func:`exact_modes`) and every reduction share one system type with named inputs
(``tau, F, p1, p2``) and measurements (``theta, theta_t, yL, yL_t, lL, lL_t, lxxx_L, lxxx_L_t,
lxx_0``). See docs/index.md.

``flexmodal.assumed_modes``, ``flexmodal.galerkin`` and ``flexmodal.balanced`` are the factory
functions (they shadow the submodules of the same names as attributes; import from the submodules
with ``from flexmodal.galerkin import ...``).
"""

from .exact import ExactModes, exact_frequencies, exact_modes
from .fd import fd_model
from .assumed_modes import assumed_modes
from .balanced import balanced
from .galerkin import galerkin
from .fem import fem_model
from .models import build_model
from .params import PAPER, Manipulator
from .system import INPUTS, MEASUREMENTS, FirstOrderSystem, SecondOrderSystem
from . import controllers, disturbances
from .closedloop import ClosedLoop
from .integrate import SimulationDiverged
from .result import Result, load_result
from .simulate import simulate

__version__ = "0.1.0"

__all__ = [
    "Manipulator", "PAPER", "exact_frequencies", "exact_modes", "ExactModes", "fd_model", "fem_model",
    "SecondOrderSystem", "FirstOrderSystem", "INPUTS", "MEASUREMENTS", "build_model", "__version__",
    "assumed_modes", "galerkin", "balanced", "simulate", "Result", "load_result", "ClosedLoop", "SimulationDiverged", "controllers", "disturbances",
]
