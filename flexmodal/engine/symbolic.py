"""casadi building blocks of the compiled steps (docs/simulation.md §3, "Step kernel"):
complex vectors as (re, im) pairs of MX, the time inputs (disturbance, moving reference) as
expressions of a symbol t, and the split's forcing as a casadi Function of (readouts, t).

Used by :mod:`flexmodal.engine.kernel` (ETDRK4) and :mod:`flexmodal.engine.trbdf2a_kernel`.
"""

from __future__ import annotations

import casadi as ca

__all__ = [
    "HAS_BUFFER",
    "add",
    "bind_arg",
    "bind_res",
    "cadd",
    "cmul",
    "cscale",
    "csub",
    "forcing_function",
    "interleave",
    "mul",
    "pair",
    "re_rows",
    "sub",
    "time_inputs",
]

#: casadi's zero-copy evaluation (``Function.buffer``); without it (an old casadi) the numpy paths run.
HAS_BUFFER = hasattr(ca.Function, "buffer")


def bind_arg(buf, i: int, a) -> None:
    """Bind the contiguous float64 array ``a`` as input ``i`` of a ``Function.buffer()``.

    casadi's typemap takes the buffer alone and reads its size from it; its type stub asks for a
    size too, and numpy's stubs do not declare the buffer protocol: both are told here, once.
    """
    buf.set_arg(i, memoryview(a))


def bind_res(buf, i: int, a) -> None:
    """Bind the contiguous float64 array ``a`` as output ``i`` of a ``Function.buffer()``."""
    buf.set_res(i, memoryview(a))


def time_inputs(cl, disturbance):
    """(t, d(t), reference triple or None) as casadi expressions of a symbol t, or None when the
    disturbance or a moving reference has no symbolic form (``symbolic(t)``).
    """
    t = ca.SX.sym("t")
    sym = getattr(disturbance, "symbolic", None)
    d = sym(t) if sym is not None else None
    if d is None:
        return None
    ref = None
    if cl.moving:
        rs = getattr(cl.reference, "symbolic", None)
        if rs is None:
            return None
        ref = rs(t)
        K = cl.reference_shift_matrix()
        d = d + ca.mtimes(ca.DM(K), ca.vertcat(ref[0] - cl.theta_d, ref[1]))
    return t, d, ref


def forcing_function(split, disturbance, jacobian=False):
    """The split's forcing (:meth:`flexmodal.engine.split.AffineSplit.forcing_symbolic`) as a
    casadi Function (u, t) -> nu, u = (readouts without offsets, controller states); with
    ``jacobian`` also (u, t) -> d nu / d u. None when the time inputs have no symbolic form.
    """
    if not HAS_BUFFER:
        return None
    parts = time_inputs(split.cl, disturbance)
    if parts is None:
        return None
    t, d, ref = parts
    u = ca.SX.sym("u", len(split.reads) + split.n_xi)
    nu = split.forcing_symbolic(u, d, ref)
    f = ca.Function("nu", [u, t], [nu])
    return (f, ca.Function("jnu", [u, t], [ca.jacobian(nu, u)])) if jacobian else f


def pair(x, n):
    """(re, im) of an interleaved vector of n complex numbers."""
    return x[0 : 2 * n : 2], x[1 : 2 * n : 2]


# elementwise MX operations through MX.binary: the operators' Python dispatch costs ~25 us a node,
# MX.binary ~2 us, and a step's graph has some 150 of them (the ETDRK4 step's build 7 -> 4 ms)
def add(a, b):
    return ca.MX.binary(ca.OP_ADD, a, b)


def sub(a, b):
    return ca.MX.binary(ca.OP_SUB, a, b)


def mul(a, b):
    return ca.MX.binary(ca.OP_MUL, a, b)


def cmul(a, b):
    """Product of two complex vectors given as (re, im)."""
    return sub(mul(a[0], b[0]), mul(a[1], b[1])), add(mul(a[0], b[1]), mul(a[1], b[0]))


def cadd(*xs):
    """Sum of complex vectors given as (re, im)."""
    re, im = xs[0]
    for x in xs[1:]:
        re, im = add(re, x[0]), add(im, x[1])
    return re, im


def csub(a, b):
    """Difference of two complex vectors given as (re, im)."""
    return sub(a[0], b[0]), sub(a[1], b[1])


def cscale(c, z):
    """A real scalar (or vector, elementwise) times a complex vector given as (re, im)."""
    return mul(c, z[0]), mul(c, z[1])


def re_rows(Mr, Mi, z):
    """Re(M z) for a complex matrix given as its real and imaginary parts and z as (re, im)."""
    return sub(ca.mtimes(Mr, z[0]), ca.mtimes(Mi, z[1]))


def interleave(z, n):
    """Interleaved vector from (re, im) of length n."""
    return ca.reshape(ca.horzcat(z[0], z[1]).T, 2 * n, 1)
