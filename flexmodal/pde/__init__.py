"""The distributed model itself and its full discretizations (docs/model.md).

``exact``: the characteristic equations (F1)/(F2) and the exact mode shapes;
``fd``: the finite-difference grid (D1)–(D4); ``fem``: cubic Hermite finite elements (E1)–(E3);
``transcendental`` (with ``boundary``, ``roots``): the PDE itself, exact (docs/model.md §6).
"""

from flexmodal.pde.exact import ExactModes, check_hub, exact_eigenvalues, exact_frequencies, exact_modes
from flexmodal.pde.fd import fd_model
from flexmodal.pde.fem import fem_model
from flexmodal.pde.transcendental import PDEModel, pde_model

__all__ = [
    "ExactModes",
    "PDEModel",
    "check_hub",
    "exact_eigenvalues",
    "exact_frequencies",
    "exact_modes",
    "fd_model",
    "fem_model",
    "pde_model",
]
