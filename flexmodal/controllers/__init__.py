"""Boundary control laws on named measurements (docs/controllers.md).

Named ``flexmodal.controllers`` (not ``control``) so it never shadows python-control.
"""

from .adaptive import AdaptiveBoundary
from .base import Controller
from .boundary import BoundaryPD, JointPD
from .nn import RBFNN
from .rbf import RBF_CENTRES, BoundaryPDRBF, rbf_features

__all__ = ["Controller", "BoundaryPD", "JointPD", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN",
           "RBF_CENTRES", "rbf_features"]
