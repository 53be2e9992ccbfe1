"""Linear laws: boundary PD (docs/controllers.md eq. (C1)) and hub-only PD (eq. (C0))."""

from __future__ import annotations

from dataclasses import dataclass

from flexmodal.controllers.base import Controller, boolean, positive
from flexmodal.params import Manipulator

__all__ = ["BoundaryPD", "JointPD"]


@dataclass(frozen=True)
class JointPD(Controller):
    r"""Hub-only PD, the rigid-body baseline (docs/controllers.md eq. (C0)).

    .. math::  \tau = -k_p e - k_d e_t, \qquad F = 0, \qquad e = \theta - \theta_d
    """

    kp: float = 60.0
    kd: float = 30.0
    law = "joint-pd"

    def __post_init__(self):
        object.__setattr__(self, "kp", positive("kp", self.kp))
        object.__setattr__(self, "kd", positive("kd", self.kd))

    def gains(self, p: Manipulator) -> dict:
        return {("tau", "theta"): -self.kp, ("tau", "theta_t"): -self.kd}


@dataclass(frozen=True)
class BoundaryPD(JointPD):
    r"""Boundary PD control (paper eq. (15) without compensator; docs/controllers.md eq. (C1)).

    .. math::

        \tau = -k_p e - k_d e_t, \qquad
        F = -k\,u_\alpha + m\,l_{xxxt}(L), \qquad
        u_\alpha = l_t(L) - l_{xxx}(L)

    With ``tip_rate_term=False`` the :math:`m\,l_{xxxt}(L)` term is dropped. Along the PDE the
    closed loop satisfies :math:`\tfrac{d}{dt}(W_1 + W_2) = -k_d e_t^2 - k u_\alpha^2 -
    EI\,l_{xxx}^2(L)` (docs/lyapunov.md).

    Parameters
    ----------
    kp, kd, k : float
        Hub stiffness [N m/rad], hub damping [N m s/rad], tip gain [N s/m]; > 0.
    tip_rate_term : bool
        Include :math:`m\,l_{xxxt}(L)` (m is the payload mass of the model's parameters).
    """

    k: float = 20.0
    tip_rate_term: bool = True
    law = "boundary-pd"

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "k", positive("k", self.k))
        object.__setattr__(self, "tip_rate_term", boolean("tip_rate_term", self.tip_rate_term))

    def gains(self, p: Manipulator) -> dict:
        g = super().gains(p)
        g[("F", "lL_t")] = -self.k
        g[("F", "lxxx_L")] = self.k
        if self.tip_rate_term:
            g[("F", "lxxx_L_t")] = p.m
        return g
