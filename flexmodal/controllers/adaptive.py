"""Reconstruction of ref. [5] (Zhang & Liu 2013): adaptive boundary control estimating the
payload mass (a reconstruction; docs/controllers.md eq. (C5)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmodal.controllers.backend import NUMPY
from flexmodal.controllers.base import positive, reference_rates
from flexmodal.controllers.boundary import JointPD
from flexmodal.params import Manipulator

__all__ = ["AdaptiveBoundary"]


@dataclass(frozen=True)
class AdaptiveBoundary(JointPD):
    r"""Adaptive boundary control with a payload-mass estimate (a reconstruction).

    .. math::

        \tau = -k_p e - k_d e_t, \qquad F = -k u_\alpha + \hat m\, l_{xxxt}(L), \qquad
        \dot{\hat m} = -\gamma\, u_\alpha\, l_{xxxt}(L)

    with projection :math:`\hat m \in [m_{min}, m_{max}]` (applied by the integrator after each
    step: a projected discretization, which keeps Newton's iteration smooth). With :math:`\tilde m = m - \hat m`,
    :math:`\tfrac12 m u_\alpha^2 + \tilde m^2/(2\gamma)` has derivative
    :math:`-k u_\alpha^2 + EI\,l_{xxx}u_\alpha + p_2 u_\alpha` (the :math:`\tilde m` terms cancel).
    Disturbances are not compensated.

    Parameters
    ----------
    kp, kd, k : float
    gamma : float
        Adaptation gain (guess: 200, the paper's lambda).
    m_hat0 : float
        Initial estimate [kg] (guess; must lie in the projection bounds).
    m_bounds : (float, float)
        Projection bounds [kg], 0 < m_min < m_max.
    """

    kp: float = 60.0
    kd: float = 30.0
    k: float = 20.0
    gamma: float = 200.0
    m_hat0: float = 0.1
    m_bounds: tuple = (0.01, 1.0)

    nonlinear_tip_rate = True
    law = "adaptive-boundary"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "k", positive("k", self.k))
        object.__setattr__(self, "gamma", positive("gamma", self.gamma))
        lo, hi = (positive("m_bounds[0]", self.m_bounds[0]), positive("m_bounds[1]", self.m_bounds[1]))
        if not lo < hi:
            raise ValueError(f"m_bounds must satisfy m_min < m_max, got {self.m_bounds!r}")
        if not lo <= positive("m_hat0", self.m_hat0) <= hi:
            raise ValueError(f"m_hat0 = {self.m_hat0!r} must lie in m_bounds {self.m_bounds!r}")
        object.__setattr__(self, "m_bounds", (lo, hi))
        object.__setattr__(self, "state_names", ("m_hat",))

    def gains(self, p: Manipulator) -> dict:
        g = super().gains(p)
        g[("F", "lL_t")] = -self.k
        g[("F", "lxxx_L")] = self.k
        return g

    def nl_reads(self) -> tuple:
        return ("lL_t", "lxxx_L", "lxxx_L_t")

    def initial_state(self, p, theta_d):
        return np.array([self.m_hat0])

    def nl_output(self, xi, y, theta_d, p, xp=NUMPY):
        return 0.0, 0.0, xi[0]

    def nl_state_derivative(self, xi, y, theta_d, p, xp=NUMPY):
        u_alpha = y["lL_t"] - p.L * reference_rates(y)[0] - y["lxxx_L"]
        return xp.stack([-self.gamma * u_alpha * y["lxxx_L_t"]])

    def state_bounds(self, p):
        """Projection box of m_hat, applied by the integrator after every step."""
        return np.array([self.m_bounds[0]]), np.array([self.m_bounds[1]])
