"""Array backends for control laws: each law is written once and evaluated with numpy (in
simulation, possibly batched over time as columns) or with casadi symbols (linearization).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["CASADI", "NUMPY", "Backend"]


class Backend:
    """The few operations a control law may use besides + - * /."""

    name = "abstract"


class _Numpy(Backend):
    name = "numpy"
    exp = staticmethod(np.exp)
    tanh = staticmethod(np.tanh)

    @staticmethod
    def stack(items):
        """Stack scalars (or equal-length rows) into a vector (or a matrix of columns)."""
        try:  # scalars, or rows of equal length
            return np.array(items, dtype=float)
        except ValueError:  # scalars mixed with rows (batched evaluation)
            return np.stack(np.broadcast_arrays(*[np.asarray(i, dtype=float) for i in items]))

    @staticmethod
    def sumsq(v):
        v = np.asarray(v)
        return np.sum(v * v, axis=0)

    @staticmethod
    def dot(a, b):
        return np.sum(np.asarray(a) * np.asarray(b), axis=0)

    @staticmethod
    def where(cond, a, b):
        return np.where(cond, a, b)

    maximum = staticmethod(np.maximum)
    logical_and = staticmethod(np.logical_and)

    @staticmethod
    def clip(x, lo, hi):
        return np.clip(x, lo, hi)

    @staticmethod
    def matvec(A, x):
        return A @ x

    @staticmethod
    def rbf(x_list, centres, width):
        """Gaussian features exp(-|x - c_j|^2 / (2 width^2)) for the columns c_j of ``centres``."""
        x = _Numpy.stack(x_list)
        d2 = ((x[:, None] - (centres if x.ndim == 1 else centres[:, :, None])) ** 2).sum(axis=0)
        return np.exp(-d2 / (2.0 * width**2))  # (n_centres,) or (n_centres, n_t)

    @staticmethod
    def vec(items):
        """A vector (or a matrix of rows) from a sequence of scalars (rows) or an array."""
        return np.asarray(items, dtype=float)

    @staticmethod
    def wsum(w, phi):
        """sum_j w_j phi_j for weights w and features phi (vectors, or rows of batched values)."""
        w = np.asarray(w, dtype=float)
        return w @ phi if w.ndim == 1 and np.ndim(phi) == 1 else np.sum(w * phi, axis=0)

    @staticmethod
    def join(parts):
        """Concatenate vectors (or matrices of batched rows) along the first axis."""
        return np.concatenate(parts, axis=0)

    @staticmethod
    def dotrow(c, x):
        """C' x for a constant row c."""
        return c @ x

    @staticmethod
    def concat(parts, like):
        """Concatenate vectors/scalars (or batched rows) into one state vector."""
        if np.ndim(like) == 1:
            return np.concatenate([np.atleast_1d(a) for a in parts])
        return np.concatenate([np.atleast_2d(a) for a in parts])

    @staticmethod
    def column(v, like):
        """A constant vector shaped to broadcast against ``like`` (k,) or (k, n_t)."""
        v = np.asarray(v, dtype=float)
        return v if np.ndim(like) == 1 else v[:, None]


def _casadi_rbf(x_list, centres, width):
    """Gaussian features exp(-|x - c_j|^2 / (2 width^2)) as casadi expressions, built with a few
    matrix operations (one Python-level casadi call costs ~20 us; one per scalar was 90 calls).
    """
    C = ca.DM(np.asarray(centres, dtype=float))
    X = ca.repmat(ca.vertcat(*x_list), 1, C.shape[1])
    phi = ca.exp(ca.sum1((X - C) ** 2) / (-2.0 * width**2))
    return [phi[j] for j in range(C.shape[1])]


_CASADI_TABLE = {
    "exp": ca.exp,
    "tanh": ca.tanh,
    "stack": lambda items: ca.vertcat(*items),
    "sumsq": ca.sumsqr,
    "dot": ca.dot,
    "where": ca.if_else,
    "maximum": ca.fmax,
    "logical_and": ca.logic_and,
    "clip": lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi),
    "matvec": lambda A, x: ca.mtimes(ca.DM(A), x),
    "column": lambda v, like: ca.DM(np.asarray(v, dtype=float)),
    "rbf": _casadi_rbf,
    "dotrow": lambda c, x: ca.mtimes(ca.DM(np.asarray(c, dtype=float)[None, :]), x),
    "concat": lambda parts, like: ca.vertcat(*parts),
    "vec": lambda items: ca.vertcat(*items),
    "wsum": lambda w, phi: sum(w[j] * phi[j] for j in range(len(phi))),
    "join": lambda parts: ca.vertcat(*parts),
}


class _Casadi(Backend):
    name = "casadi"

    def __getattr__(self, item):
        try:
            return _CASADI_TABLE[item]
        except KeyError:
            raise AttributeError(item) from None


NUMPY = _Numpy()
CASADI = _Casadi()
