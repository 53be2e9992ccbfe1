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
) -> dict:
    """The standard measurement set from the rows of theta, y(L), the shear and the hub curvature.

    ``lxxx`` is a configuration row (lxxx_L = lxxx @ q, lxxx_L_t = lxxx @ qdot). Alternatively
    ``shear_balance = {"ca": ..., "du": ...}`` defines the shear from the payload's force balance
    (it then depends on the acceleration and the input, and has no rate measurement).
    """
    z = np.zeros(n)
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
        out["lxxx_L"] = Output(lxxx, z)
        out["lxxx_L_t"] = Output(z, lxxx)
    else:
        out["lxxx_L"] = Output(z, z, shear_balance["ca"], shear_balance["du"])
    out["lxx_0"] = Output(lxx0, z)
    return out


def payload_balance_outputs(
    n: int, theta: np.ndarray, yL: np.ndarray, lxx0: np.ndarray, p: Manipulator, lL: np.ndarray
) -> dict:
    r""":func:`mechanical_outputs` with the tip shear of the payload's force balance
    :math:`EI\,l_{xxx}(L) = m\,\ddot l(L) - F - p_2` (docs/model.md (D5), (E3)).
    """
    du = np.zeros(len(INPUTS))
    du[INPUTS.index("F")] = du[INPUTS.index("p2")] = -1.0 / p.EI
    return mechanical_outputs(n, theta, yL, None, lxx0, p.L, shear_balance={"ca": p.m * lL / p.EI, "du": du})


def input_matrix(n: int, theta: np.ndarray, lL: np.ndarray) -> np.ndarray:
    """B with columns (tau, F, p1, p2): a hub torque works on theta, a tip force on l(L)."""
    B = np.zeros((n, len(INPUTS)))
    B[:, 0] = B[:, 2] = theta
    B[:, 1] = B[:, 3] = lL
    return B
