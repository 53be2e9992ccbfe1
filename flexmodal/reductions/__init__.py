"""Reductions of the link to a few coordinates (docs/reductions.md).

``ritz``: quadrature, Ritz matrices and the deflection bases they are built on;
``assumed``: assumed modes (Lagrange / Rayleigh–Ritz, §1); ``modal``: Galerkin projection on modes (§2);
``balancing``: balanced truncation and its LQG variant, one reductor family (§3).
"""

from flexmodal.reductions.assumed import assumed_modes
from flexmodal.reductions.balancing import BalancedTruncation, balanced
from flexmodal.reductions.modal import galerkin

__all__ = ["BalancedTruncation", "assumed_modes", "balanced", "galerkin"]
