"""Closed-loop eigenvalues of any model with any law, linearized at the rest point
(docs/spillover.md §1)."""

from __future__ import annotations

import numpy as np

from flexmodal.engine.closed_loop import ClosedLoop

__all__ = ["closed_loop_poles", "closed_loop_matrix", "max_real", "slowest_decay"]


def closed_loop_matrix(model, controller, theta_d=0.5) -> np.ndarray:
    """Jacobian of the closed loop at its equilibrium (theta = theta_d, at rest, controller at rest).

    Linear laws are exact (the closed loop is affine); nonlinear and adaptive laws are linearized
    with casadi from the same code that runs in simulation.
    """
    cl = ClosedLoop(model, controller, theta_d)
    if cl.is_linear:
        return cl.affine()[0]
    return cl.jacobian(cl.equilibrium())


def closed_loop_poles(model, controller, theta_d=0.5) -> np.ndarray:
    """Eigenvalues [1/s] of the linearized closed loop, sorted by real part (largest first)."""
    lam = np.linalg.eigvals(closed_loop_matrix(model, controller, theta_d))
    return lam[np.argsort(-lam.real, kind="stable")]


def max_real(poles, ignore_zero=True, tol=1e-9) -> float:
    """Largest real part; with ``ignore_zero`` an exactly marginal pole (a free adaptive estimate)
    is skipped."""
    re = np.real(poles)
    if ignore_zero:
        scale = max(1.0, np.abs(poles).max())
        keep = np.abs(poles) > tol * scale
        re = re[keep]
    return float(re.max())


def slowest_decay(poles) -> float:
    """-max Re(lambda) [1/s]: the closed loop's slowest exponential decay rate."""
    return -max_real(poles)
