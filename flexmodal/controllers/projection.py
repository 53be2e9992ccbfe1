r"""The continuous-time projection of bounded controller states (docs/controllers.md (C5)).

A law with state bounds :math:`\xi \in [\xi_{min}, \xi_{max}]` (the payload estimate of
AdaptiveBoundary) is integrated by flexmodal's own integrators as a projected discretization:
each step is clipped onto the box. Its continuous-time limit, used where a general ODE solver
integrates the law (python-control, :mod:`flexmodal.iosys`), is the projection operator

.. math::

    \dot\xi_i = \begin{cases} 0 & \xi_i \le \xi_{min,i} \text{ and } g_i < 0, \text{ or }
    \xi_i \ge \xi_{max,i} \text{ and } g_i > 0 \\ g_i & \text{otherwise,} \end{cases}

with :math:`g = g(\xi, y)` the law's update.
"""

from __future__ import annotations

import numpy as np

__all__ = ["projected_rate"]


def projected_rate(xi, xi_dot, bounds) -> np.ndarray:
    """The update ``xi_dot`` with its outward components zeroed on the faces of ``bounds``.

    Parameters
    ----------
    xi, xi_dot : array_like
        States and their unprojected derivative, shape (n,).
    bounds : (lower, upper) or None
        The law's ``state_bounds(p)``; None returns ``xi_dot`` unchanged.
    """
    xi_dot = np.array(xi_dot, dtype=float, ndmin=1)
    if bounds is None:
        return xi_dot
    xi = np.asarray(xi, dtype=float)
    lo, hi = bounds
    out = ((xi <= lo) & (xi_dot < 0)) | ((xi >= hi) & (xi_dot > 0))
    xi_dot[out] = 0.0
    return xi_dot
