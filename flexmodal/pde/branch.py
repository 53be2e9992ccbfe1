r"""The undamped PDE's high-frequency branch: lim Re s of the closed-loop roots as |s| → ∞
(docs/model.md §6.4).
"""

from __future__ import annotations

import numpy as np

from flexmodal.pde.boundary import closed_loop_block

__all__ = ["branch_damping"]


def branch_damping(p, law) -> float:
    """Lim Re(s) along the high-frequency branch [1/s] of the undamped loop with the LinearizedLaw
    ``law`` (:meth:`flexmodal.pde.transcendental.PDEModel.high_frequency_damping`).
    """
    lams = 1000.0 * 2.0 ** np.arange(4)
    r = np.array([_branch_real_parts(p, law, lam) for lam in lams])  # (4, 2)
    for k in range(1, 4):  # eliminate the 1/lam^k term
        r = (2**k * r[1:] - r[:-1]) / (2**k - 1)
    val = float(np.max(r[0]))
    return 0.0 if abs(val) <= 1e-6 * p.omega0 else val


def _branch_real_parts(p, law, lam: float) -> np.ndarray:
    """2 ω0 λ log|z| for both roots z of A z² + C z + B = 0 at real λ."""
    s = np.array([1j * p.omega0 * lam**2])
    vals = []
    for zt in (1.0, -1.0, 1j):
        kap = lam * np.array([1, 1j, -1, -1j])
        V = np.zeros((1, 2, 4, 4), dtype=complex)
        ends = np.array([[0.0, 1.0, 1.0, 1.0], [1.0, zt, 0.0, 1.0 / zt]], dtype=complex)  # psi at 0, 1
        for e in (0, 1):
            for d in range(4):
                V[0, e, d] = kap**d * ends[e]
        M = closed_loop_block(p, law, V, s)
        scale = np.abs(M[0]).max(axis=1)
        vals.append(np.linalg.det(M[0] / scale[:, None]))
    d1, dm1, di = vals
    C = 0.5 * (d1 + dm1)
    ApB = 0.5 * (d1 - dm1)
    AmB = (di - C) / 1j
    A, B = 0.5 * (ApB + AmB), 0.5 * (ApB - AmB)
    z = np.roots([A, C, B]) if abs(A) > 0 else np.array([0.0])
    if z.size < 2:
        z = np.concatenate([z, z])
    return 2 * p.omega0 * lam * np.log(np.abs(z))
