"""flexmodal: distributed (PDE) and modal (ODE) models of a flexible link, compared side by side.

The full models (:func:`fd_model`, :func:`fem_model`), the exact modes (:func:`exact_frequencies`,
:func:`exact_modes`) and every reduction share one system type with named inputs
(``tau, F, p1, p2``) and measurements (``theta, theta_t, yL, yL_t, lL, lL_t, lxxx_L, lxxx_L_t,
lxx_0``). See docs/index.md.

The package layout follows the architecture (docs/architecture.md): ``pde/`` (exact modes, FD,
FE), ``reductions/`` (assumed modes, Galerkin, balancing), ``engine/`` (closed loop, integrators,
:func:`simulate`, results), ``analysis/``, ``lyapunov/``, ``spillover/``, ``reproduce/`` and
``cli/``.
"""

from flexmodal import controllers, disturbances, presets, reference
from flexmodal._version import __version__
from flexmodal.engine import ClosedLoop, Result, SimulationDiverged, load_result, simulate
from flexmodal.iosys import to_iosystem
from flexmodal.loop import Loop
from flexmodal.params import PAPER, Manipulator
from flexmodal.pde import ExactModes, PDEModel, exact_frequencies, exact_modes, fd_model, fem_model, pde_model
from flexmodal.pymor_bridge import from_pymor, pymor_reduce
from flexmodal.reductions import assumed_modes, balanced, galerkin
from flexmodal.specs import build_model
from flexmodal.system import INPUTS, MEASUREMENTS, FirstOrderSystem, SecondOrderSystem

__all__ = [
    "INPUTS",
    "MEASUREMENTS",
    "PAPER",
    "ClosedLoop",
    "ExactModes",
    "FirstOrderSystem",
    "Loop",
    "Manipulator",
    "PDEModel",
    "Result",
    "SecondOrderSystem",
    "SimulationDiverged",
    "__version__",
    "assumed_modes",
    "balanced",
    "build_model",
    "controllers",
    "disturbances",
    "exact_frequencies",
    "exact_modes",
    "fd_model",
    "fem_model",
    "from_pymor",
    "galerkin",
    "load_result",
    "pde_model",
    "presets",
    "pymor_reduce",
    "reference",
    "simulate",
    "to_iosystem",
]
