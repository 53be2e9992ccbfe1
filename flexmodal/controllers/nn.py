"""Reconstruction of ref. [8] (Gao, He, Zhou, Sun 2019): NN backstepping on the collocated outputs
(theta, l(L)) (a reconstruction; docs/controllers.md eq. (C6)).
"""

from __future__ import annotations

from dataclasses import dataclass

from flexmodal.controllers.backend import NUMPY
from flexmodal.controllers.base import Controller, positive, reference_rates
from flexmodal.controllers.rbf import RBF_CENTRES, rbf_features
from flexmodal.params import Manipulator

__all__ = ["RBFNN"]


@dataclass(frozen=True)
class RBFNN(Controller):
    r"""He-style adaptive NN control on :math:`\xi = (\theta, l(L))` (a reconstruction).

    .. math::

        z_1 = \xi - \xi_d,\quad \xi_d = (\theta_d, L\theta_d), \qquad
        z_2 = \dot\xi + K_1 z_1, \qquad
        u = (\tau, F) = -z_1 - K_2 z_2 + \hat W^T S(Z), \\
        \dot{\hat W}_i = -\Gamma\,(S(Z)\, z_{2,i} + \sigma\hat W_i)

    with :math:`S` the five Gaussians of the proposed law on
    :math:`Z = (e, e_t, \theta_d, 0, 0)` ("consistent parameters") and :math:`\Gamma = 200`.
    :math:`K_1, K_2` are not given by the paper: defaults diag(2, 2) and diag(30, 20) (our guess).
    The feedback is collocated (hub angle and tip position), so it is passive; vibration is only
    damped through the tip velocity.
    """

    k1: tuple = (2.0, 2.0)
    k2: tuple = (30.0, 20.0)
    gamma: float = 200.0
    sigma: float = 0.01
    width: float = 0.5
    law = "rbf-nn"

    def __post_init__(self):
        for nm in ("k1", "k2"):
            if isinstance(getattr(self, nm), (str, bytes)) or not hasattr(getattr(self, nm), "__len__"):
                raise ValueError(f"{nm} must be a pair of gains (theta, l(L)), got {getattr(self, nm)!r}")
            v = tuple(positive(f"{nm}[{i}]", x) for i, x in enumerate(getattr(self, nm)))
            if len(v) != 2:
                raise ValueError(f"{nm} must have two entries (theta, l(L)), got {getattr(self, nm)!r}")
            object.__setattr__(self, nm, v)
        object.__setattr__(self, "gamma", positive("gamma", self.gamma))
        object.__setattr__(self, "sigma", positive("sigma", self.sigma, allow_zero=True))
        object.__setattr__(self, "width", positive("width", self.width))
        n = RBF_CENTRES.shape[1]
        object.__setattr__(
            self, "state_names", tuple(f"Wtau_{j}" for j in range(n)) + tuple(f"WF_{j}" for j in range(n))
        )

    def gains(self, p: Manipulator) -> dict:
        # u_i = -z1_i - K2_i (xi_t_i + K1_i z1_i)
        (a1, b1), (a2, b2) = self.k1, self.k2
        return {
            ("tau", "theta"): -(1 + a2 * a1),
            ("tau", "theta_t"): -a2,
            ("F", "lL"): -(1 + b2 * b1),
            ("F", "lL_t"): -b2,
        }

    def nl_reads(self) -> tuple:
        return ("theta", "theta_t", "lL", "lL_t")

    def _features(self, y, theta_d, xp):
        th_t, th_tt = reference_rates(y)
        e = y["theta"] - theta_d
        return rbf_features(
            [e, y["theta_t"] - th_t, theta_d + 0.0 * e, th_t + 0.0 * e, th_tt + 0.0 * e], width=self.width, xp=xp
        )

    def nl_output(self, xi, y, theta_d, p, xp=NUMPY):
        S = self._features(y, theta_d, xp)
        n = len(S)
        return xp.wsum(xi[:n], S), xp.wsum(xi[n : 2 * n], S), 0.0

    def nl_state_derivative(self, xi, y, theta_d, p, xp=NUMPY):
        S = self._features(y, theta_d, xp)
        n = len(S)
        th_t = reference_rates(y)[0]
        z2 = (
            y["theta_t"] - th_t + self.k1[0] * (y["theta"] - theta_d),
            y["lL_t"] - p.L * th_t + self.k1[1] * (y["lL"] - p.L * theta_d),
        )
        g, s = self.gamma, self.sigma
        S_v = xp.vec(S)
        return xp.join(
            [(-g * z2[0]) * S_v - (g * s) * xp.vec(xi[:n]), (-g * z2[1]) * S_v - (g * s) * xp.vec(xi[n : 2 * n])]
        )
