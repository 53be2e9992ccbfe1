"""Boundary control laws on named measurements (docs/controllers.md).

Named ``flexmodal.controllers`` (not ``control``) so it never shadows python-control.
"""

from flexmodal.controllers.adaptive import AdaptiveBoundary
from flexmodal.controllers.base import Controller
from flexmodal.controllers.boundary import BoundaryPD, JointPD
from flexmodal.controllers.nn import RBFNN
from flexmodal.controllers.rbf import RBF_CENTRES, BoundaryPDRBF, rbf_features

__all__ = ["Controller", "BoundaryPD", "JointPD", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN",
           "RBF_CENTRES", "rbf_features"]
