r"""Building blocks of a mechanical model's named signals (docs/model.md §5): the input matrix
B with columns (tau, F, p1, p2) and the measurement rows theta, theta_t, yL, yL_t, lL, lL_t,
lxxx_L, lxxx_L_t, lxx_0 from the rows of theta, y(L), the tip shear and the hub curvature. The
full models (pde/) and the Ritz reductions (reductions/) all assemble their outputs here.
"""

from __future__ import annotations

import numpy as np

from flexmodal.params import Manipulator
from flexmodal.system import INPUTS, Output

__all__ = ["input_matrix", "mechanical_outputs", "payload_balance_outputs"]


def mechanical_outputs(
    n: int,
    theta: np.ndarray,
    yL: np.ndarray,
    lxxx: np.ndarray | None,
    lxx0: np.ndarray,
    L: float,
    shear_balance: dict | None = None,
    kelvin_voigt: float = 0.0,
) -> dict:
    r"""The standard measurement set from the rows of theta, y(L), the shear and the hub curvature.

    ``lxxx`` is a configuration row (lxxx_L = lxxx @ q, lxxx_L_t = lxxx @ qdot). Alternatively
    ``shear_balance = {"ca": ..., "du": ...}`` defines the shear from the payload's force balance
    (it then depends on the acceleration and the input, and has no rate measurement).

    ``kelvin_voigt`` c [s] makes ``lxxx_L`` and ``lxx_0`` the force on the payload and the moment
    on the hub over EI (docs/model.md §5.5): a configuration row r becomes :math:`r(q + c\dot q)`
    and its rate :math:`r(\dot q + c\ddot q)` (an acceleration row). The force balance already is
    that force, so ``shear_balance`` is kept as given.
    """
    z = np.zeros(n)
    c = float(kelvin_voigt)

    def stress(row):  # r q + c r qdot: the elastic part plus the Kelvin-Voigt stress rate
        return Output(row, z) if c == 0.0 else Output(row, c * row)

    lL = L * theta + yL
    out = {
        "theta": Output(theta, z),
        "theta_t": Output(z, theta),
        "yL": Output(yL, z),
        "yL_t": Output(z, yL),
        "lL": Output(lL, z),
        "lL_t": Output(z, lL),
    }
    if shear_balance is None:
        if lxxx is None:
            raise ValueError("mechanical_outputs needs the shear row lxxx or a shear_balance")
        out["lxxx_L"] = stress(lxxx)
        out["lxxx_L_t"] = Output(z, lxxx) if c == 0.0 else Output(z, lxxx, c * lxxx)
    else:
        out["lxxx_L"] = Output(z, z, shear_balance["ca"], shear_balance["du"])
    out["lxx_0"] = stress(lxx0)
    return out


def payload_balance_outputs(
    n: int, theta: np.ndarray, yL: np.ndarray, lxx0: np.ndarray, p: Manipulator, lL: np.ndarray
) -> dict:
    r""":func:`mechanical_outputs` with the tip shear of the payload's force balance
    :math:`EI\,l_{xxx}(L) = m\,\ddot l(L) - F - p_2` (docs/model.md (D5), (E3)); under Kelvin-Voigt
    damping this is :math:`EI(l_{xxx} + c\,l_{xxxt})(L)` by itself, and ``lxx_0`` gets its
    stress rate (:func:`mechanical_outputs`).
    """
    du = np.zeros(len(INPUTS))
    du[INPUTS.index("F")] = du[INPUTS.index("p2")] = -1.0 / p.EI
    balance = {"ca": p.m * lL / p.EI, "du": du}
    return mechanical_outputs(n, theta, yL, None, lxx0, p.L, shear_balance=balance, kelvin_voigt=p.kelvin_voigt)


def input_matrix(n: int, theta: np.ndarray, lL: np.ndarray) -> np.ndarray:
    """B with columns (tau, F, p1, p2): a hub torque works on theta, a tip force on l(L)."""
    B = np.zeros((n, len(INPUTS)))
    B[:, 0] = B[:, 2] = theta
    B[:, 1] = B[:, 3] = lL
    return B
