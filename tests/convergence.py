"""Shared helper of the convergence tests (rates are test data, scikit-fem style)."""

import numpy as np


def observed_orders(errors):
    """log2 of the ratio of successive errors (rows: refinement levels, each halving the mesh size)."""
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])
