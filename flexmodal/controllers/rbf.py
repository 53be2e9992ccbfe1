r"""The paper's proposed law: boundary PD plus an RBF-network disturbance compensator.

Paper eq. (11)-(15); docs/controllers.md (C2)-(C4).

Network (docs/controllers.md eq. (C2)): input :math:`x_{nn} = (e, e_t, \theta_d, \dot\theta_d,
\ddot\theta_d)`, five Gaussian neurons

.. math::  \varphi_j = \exp\!\big(-\|x_{nn} - c_j\|^2 / (2b^2)\big), \qquad b = 0.5,

outputs :math:`\hat p_i = \hat W_i^T\varphi`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmodal.controllers.backend import NUMPY
from flexmodal.controllers.base import boolean, positive, reference_rates
from flexmodal.controllers.boundary import BoundaryPD
from flexmodal.params import Manipulator

__all__ = ["RBF_CENTRES", "BoundaryPDRBF", "rbf_features"]

#: Centre matrix: row i belongs to input i, column j is the centre of neuron j (docs/controllers.md (C2)).
RBF_CENTRES = np.array(
    [
        [-2.5, -1.5, 0.0, 1.5, 2.5],
        [-2.0, -1.0, 0.0, 1.0, 2.0],
        [-1.5, -0.75, 0.0, 0.75, 1.5],
        [-1.0, -0.5, 0.0, 0.5, 1.0],
        [-0.5, -0.25, 0.0, 0.25, 0.5],
    ]
)


def rbf_features(x_nn, centres=RBF_CENTRES, width=0.5, xp=NUMPY):
    """Gaussian features phi_j(x_nn), j = 1..5 (eq. (C2)); x_nn is a list of 5 scalars/rows."""
    return xp.rbf(x_nn, centres, width)


@dataclass(frozen=True)
class BoundaryPDRBF(BoundaryPD):
    r"""Boundary PD with RBF compensator (paper eq. (15); docs/controllers.md eq. (C3)-(C4)).

    Consistent sign (default, ``paper_sign=False``):

    .. math::

        \tau = -k_p e - k_d e_t - \hat p_1, \qquad
        F = -k u_\alpha + m\,l_{xxxt}(L) - \hat p_2, \\
        \dot{\hat W}_1 = \lambda\,[\varphi\,(e_t + \alpha e) - \sigma\hat W_1], \qquad
        \dot{\hat W}_2 = \lambda\,[\varphi\,u_\alpha - \sigma\hat W_2]

    ``paper_sign=True`` gives the printed law :math:`\tau = \dots + \hat p_1`,
    :math:`F = \dots + \hat p_2` with the update law's sign flipped (the network then estimates
    :math:`-p_i`; docs/controllers.md (C3)-(C4), "The sign").

    Parameters
    ----------
    kp, kd, k : float
        PD gains (Table 1: 60, 30, 20).
    learning_rate : float
        lambda = 200 (a guess: the paper's unexplained lambda of Table 1 read as the learning gain).
    sigma : float
        sigma-modification leakage (not in the paper), >= 0.
    regressor_alpha : float
        The alpha of the cross term in the hub regressor e_t + alpha e (0: e_t only).
    width : float
        Gaussian width b.
    """

    kp: float = 60.0
    kd: float = 30.0
    k: float = 20.0
    learning_rate: float = 200.0
    sigma: float = 0.01
    regressor_alpha: float = 0.0
    width: float = 0.5
    paper_sign: bool = False
    law = "boundary-pd-rbf"

    def __post_init__(self):
        super().__post_init__()

        object.__setattr__(self, "learning_rate", positive("learning_rate", self.learning_rate))
        object.__setattr__(self, "sigma", positive("sigma", self.sigma, allow_zero=True))
        object.__setattr__(self, "regressor_alpha", positive("regressor_alpha", self.regressor_alpha, allow_zero=True))
        object.__setattr__(self, "width", positive("width", self.width))
        object.__setattr__(self, "paper_sign", boolean("paper_sign", self.paper_sign))
        n = RBF_CENTRES.shape[1]
        object.__setattr__(self, "state_names", tuple(f"W1_{j}" for j in range(n)) + tuple(f"W2_{j}" for j in range(n)))

    def nl_reads(self) -> tuple:
        return ("theta", "theta_t", "lL_t", "lxxx_L")

    def _features(self, y, theta_d, xp):
        th_t, th_tt = reference_rates(y)
        e, e_t = y["theta"] - theta_d, y["theta_t"] - th_t
        return (
            e,
            e_t,
            rbf_features([e, e_t, theta_d + 0.0 * e, th_t + 0.0 * e, th_tt + 0.0 * e], width=self.width, xp=xp),
        )

    def estimates(self, xi, y, theta_d, xp=NUMPY, _features=None):
        """(p1_hat, p2_hat) = (W1' phi, W2' phi)."""
        _, _, phi = _features or self._features(y, theta_d, xp)
        n = len(phi)
        return xp.wsum(xi[:n], phi), xp.wsum(xi[n : 2 * n], phi)

    def nl_output(self, xi, y, theta_d, p: Manipulator, xp=NUMPY, _features=None):
        p1, p2 = self.estimates(xi, y, theta_d, xp, _features)
        s = 1.0 if self.paper_sign else -1.0
        return s * p1, s * p2, 0.0

    def nl_all(self, xi, y, theta_d, p: Manipulator, xp=NUMPY):
        feats = self._features(y, theta_d, xp)  # computed once for the output and the weight law
        return (*self.nl_output(xi, y, theta_d, p, xp, feats), self.nl_state_derivative(xi, y, theta_d, p, xp, feats))

    def nl_state_derivative(self, xi, y, theta_d, p: Manipulator, xp=NUMPY, _features=None):
        e, e_t, phi = _features or self._features(y, theta_d, xp)
        u_alpha = y["lL_t"] - p.L * reference_rates(y)[0] - y["lxxx_L"]
        r1 = e_t + self.regressor_alpha * e
        s = -1.0 if self.paper_sign else 1.0
        lam, sig, n = self.learning_rate, self.sigma, len(phi)
        phi_v = xp.vec(phi)
        return xp.join(
            [
                (s * lam * r1) * phi_v - (lam * sig) * xp.vec(xi[:n]),
                (s * lam * u_alpha) * phi_v - (lam * sig) * xp.vec(xi[n : 2 * n]),
            ]
        )
