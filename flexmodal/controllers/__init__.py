"""Boundary control laws on named measurements (docs/controllers.md).

Named ``flexmodal.controllers`` (not ``control``) so it never shadows python-control.
"""

from flexmodal.controllers.adaptive import AdaptiveBoundary
from flexmodal.controllers.base import Controller, OpenLoop
from flexmodal.controllers.boundary import BoundaryPD, JointPD
from flexmodal.controllers.nn import RBFNN
from flexmodal.controllers.rbf import RBF_CENTRES, BoundaryPDRBF, rbf_features
from flexmodal.controllers.registry import LAWS, build_controller

__all__ = [
    "LAWS",
    "RBFNN",
    "RBF_CENTRES",
    "AdaptiveBoundary",
    "BoundaryPD",
    "BoundaryPDRBF",
    "Controller",
    "JointPD",
    "OpenLoop",
    "build_controller",
    "rbf_features",
]
