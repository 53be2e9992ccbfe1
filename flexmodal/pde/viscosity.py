r"""Numerical viscosity on the top of a grid's spectrum (docs/model.md §5.4).

A full discretization of the boundary-controlled PDE keeps the physical closed-loop poles but adds
grid modes near its highest frequency that the boundary law damps less and less as the grid is
refined (docs/spillover.md §6). The filter damps only those modes. With the grid's modes
:math:`K\phi_k = \omega_k^2 M\phi_k`, :math:`\phi_k^T M\phi_j = \delta_{kj}`,

.. math::

    D = M\Phi\,\mathrm{diag}(2\sigma_k)\,\Phi^T M,\qquad
    \sigma_k = \sigma\,\mathrm{clip}\Big(\frac{\omega_k - \omega_c}{\omega_{\max} - \omega_c}, 0, 1\Big),
    \qquad \omega_c = \tfrac12\omega_{\max},

so each open-loop mode in the top octave gets the modal damping ratio :math:`\sigma_k/\omega_k`
(the rate rising linearly from 0 at :math:`\omega_c` to σ at :math:`\omega_{\max}`) and every mode
below :math:`\omega_c` none: :math:`D\phi_k = 0` exactly. D is symmetric positive semi-definite, so
it only removes energy. ``"auto"`` is σ = :data:`AUTO_RATE`, the order of the PDE's own
high-frequency damping under the paper's BoundaryPD (28.6 1/s, docs/model.md §6.4).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from flexmodal.params import check_positive

__all__ = ["AUTO_RATE", "CUTOFF", "damping", "modal_viscosity", "viscosity_rate"]

#: sigma [1/s] of ``viscosity="auto"``
AUTO_RATE = 30.0
#: the filter acts above CUTOFF * omega_max
CUTOFF = 0.5


def viscosity_rate(viscosity) -> float:
    """Sigma [1/s] from a ``viscosity`` argument: 0 (none), ``"auto"`` or a rate >= 0."""
    if isinstance(viscosity, str):
        if viscosity != "auto":
            raise ValueError(f"viscosity must be 0, 'auto' or a rate >= 0 [1/s], got {viscosity!r}")
        return AUTO_RATE
    return check_positive("viscosity", viscosity, allow_zero=True)


def modal_viscosity(M, K, rate: float, cutoff: float = CUTOFF) -> sp.csr_matrix:
    """The damping matrix D of the module docstring (dense eigh of (K, M): O(n³), n up to ~10³)."""
    rate = check_positive("rate", rate, allow_zero=True)
    cutoff = check_positive("cutoff", cutoff)
    if cutoff >= 1.0:
        raise ValueError(f"cutoff must be < 1 (a fraction of omega_max), got {cutoff!r}")
    Md = M.toarray() if sp.issparse(M) else np.asarray(M)
    Kd = K.toarray() if sp.issparse(K) else np.asarray(K)
    w2, V = sla.eigh(Kd, Md)
    w = np.sqrt(np.maximum(w2, 0.0))
    wc = cutoff * w[-1]
    sig = rate * np.clip((w - wc) / (w[-1] - wc), 0.0, 1.0)
    keep = sig > 0
    MV = Md @ V[:, keep]
    D = (MV * (2.0 * sig[keep])) @ MV.T
    return sp.csr_matrix(0.5 * (D + D.T))


def damping(M, K, rate: float) -> tuple:
    """(D, name suffix, description suffix) of a full model with viscosity ``rate`` [1/s]
    (D = 0 and empty suffixes for rate 0).
    """
    if rate <= 0:
        return sp.csr_matrix(M.shape), "", ""
    return modal_viscosity(M, K, rate), "/visc", f", top-octave viscosity {rate:g} 1/s"
