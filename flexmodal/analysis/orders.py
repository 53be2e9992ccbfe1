r"""Observed convergence orders (docs/testing.md eq. (T1)).

For sizes :math:`n_1 < n_2 < \dots` and errors :math:`e_i`, the observed order between two sizes is

.. math::  p_i = \frac{\log(e_i / e_{i+1})}{\log(n_{i+1} / n_i)} .

Used by the closed-loop convergence study and by :mod:`flexmodal.testing`.
"""

from __future__ import annotations

import numpy as np

from flexmodal.params import check_count

__all__ = ["check_sizes", "observed_order"]


def check_sizes(sizes) -> np.ndarray:
    """Model sizes as floats: at least two, integral, increasing (ValueError otherwise)."""
    s = np.asarray([check_count(f"sizes[{i}]", n, 1) for i, n in enumerate(sizes)], dtype=float)
    if len(s) < 2 or np.any(np.diff(s) <= 0):
        raise ValueError(f"sizes must be at least two increasing model sizes, got {list(sizes)!r}")
    return s


def observed_order(sizes, errors) -> np.ndarray:
    """Observed orders (T1) between successive sizes.

    Parameters
    ----------
    sizes : sequence of int
        Increasing model sizes (segments, elements, modes).
    errors : array_like, shape (len(sizes),) or (len(sizes), n_modes)
        Positive errors at each size.

    Returns
    -------
    numpy.ndarray, shape (len(sizes) - 1,) or (len(sizes) - 1, n_modes)

    Raises
    ------
    ValueError
        For fewer than two or non-increasing sizes, a length mismatch, or an error that is not
        finite and > 0 (its order is undefined).
    """
    n = check_sizes(sizes)
    e = np.asarray(errors, dtype=float)
    if e.shape[:1] != n.shape:
        raise ValueError(f"errors has {e.shape[0] if e.ndim else 0} rows for {len(n)} sizes")
    if not np.all(np.isfinite(e) & (e > 0)):
        raise ValueError("errors must be finite and > 0 to have an order (an exact result has none)")
    ratio = np.log(n[1:] / n[:-1])
    return np.log(e[:-1] / e[1:]) / (ratio if e.ndim == 1 else ratio[:, None])
