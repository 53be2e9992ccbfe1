"""Closed-loop eigenvalues of any model with any law, linearized at the rest point
(docs/spillover.md §1).
"""

from __future__ import annotations

import numpy as np

from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.params import check_count

__all__ = ["closed_loop_matrix", "closed_loop_poles", "max_real", "slowest_decay"]


def closed_loop_matrix(model, controller, theta_d=0.5) -> np.ndarray:
    """Jacobian of the closed loop at its equilibrium (theta = theta_d, at rest, controller at rest).

    Linear laws are exact (the closed loop is affine); nonlinear and adaptive laws are linearized
    with casadi from the same code that runs in simulation.
    """
    cl = ClosedLoop(model, controller, theta_d)
    if cl.is_linear:
        return cl.affine()[0]
    return cl.jacobian(cl.equilibrium())


def closed_loop_poles(model, controller, theta_d=0.5, n=None) -> np.ndarray:
    """Eigenvalues [1/s] of the linearized closed loop, sorted by real part (largest first).

    Parameters
    ----------
    n : int, optional
        Keep only the n eigenvalues of smallest modulus. A model with its own
        ``closed_loop_poles(controller, n, theta_d)`` (the PDE model: infinitely many eigenvalues,
        docs/model.md §6.3) answers itself, with n = 20 by default.
    """
    if hasattr(model, "closed_loop_poles"):
        lam = model.closed_loop_poles(controller, n=20 if n is None else n, theta_d=theta_d)
    else:
        lam = np.linalg.eigvals(closed_loop_matrix(model, controller, theta_d))
        if n is not None:
            lam = lam[np.argsort(np.abs(lam), kind="stable")][: check_count("n", n, 1)]
    return lam[np.argsort(-lam.real, kind="stable")]


def max_real(poles, ignore_zero=True, tol=1e-9) -> float:
    """Largest real part; with ``ignore_zero`` an exactly marginal pole (a free adaptive estimate)
    is skipped.
    """
    re = np.real(poles)
    if ignore_zero:
        scale = max(1.0, np.abs(poles).max())
        keep = np.abs(poles) > tol * scale
        re = re[keep]
    return float(re.max())


def slowest_decay(poles) -> float:
    """-max Re(lambda) [1/s]: the closed loop's slowest exponential decay rate."""
    return -max_real(poles)
