r"""Assertions on the convergence of a model family's natural frequencies (docs/testing.md).

For a family of models of size :math:`n_1 < n_2 < \dots` (``factory(n)``) with relative
frequency errors :math:`e_{i,k} = |\omega_k(n_i) - \omega_k^{ref}| / \omega_k^{ref}`, the
observed order between two sizes is

.. math::  p_{i,k} = \frac{\log(e_{i,k} / e_{i+1,k})}{\log(n_{i+1} / n_i)},   \tag{T1}

which tends to the scheme's order (FD: 2, cubic Hermite FE: 4 in the element count;
docs/model.md §3-§4) in the asymptotic range. A conforming Rayleigh-Ritz model (assumed modes,
consistent FE) has frequencies bounded below by the exact ones and non-increasing under
refinement of nested spaces (docs/reductions.md §1):

.. math::  \omega_k \le \omega_k(n_{i+1}) \le \omega_k(n_i).   \tag{T2}
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmodal.analysis.orders import check_sizes, observed_order
from flexmodal.params import check_array, check_callable, check_count, check_hub, check_interval, check_range
from flexmodal.pde.exact import exact_frequencies

__all__ = ["ModeConvergence", "assert_mode_convergence", "assert_ritz_bounds", "observed_order"]


@dataclass(frozen=True)
class ModeConvergence:
    """Frequencies, errors and orders of a model family (returned by :func:`assert_mode_convergence`).

    Attributes
    ----------
    sizes : tuple of int
    omega : numpy.ndarray, (levels, modes)
        Natural frequencies [rad/s].
    reference : numpy.ndarray, (modes,)
    errors : numpy.ndarray, (levels, modes)
        Relative errors.
    orders : numpy.ndarray, (levels - 1, modes)
        Observed orders (T1); NaN where an error is zero.
    usable : numpy.ndarray of bool, (levels - 1, modes)
        Pairs whose finer error is above the round-off floor (the orders that are checked).
    """

    sizes: tuple
    omega: np.ndarray
    reference: np.ndarray
    errors: np.ndarray
    orders: np.ndarray
    usable: np.ndarray

    def table(self) -> str:
        """Errors per size and mode, with the observed order from the previous size."""
        m = self.errors.shape[1]
        lines = [f"{'n':>6} " + " ".join(f"{'err ' + str(k + 1):>10} {'order':>6}" for k in range(m))]
        for i, n in enumerate(self.sizes):
            cells = []
            for k in range(m):
                o = "" if i == 0 else ("-" if not self.usable[i - 1, k] else f"{self.orders[i - 1, k]:.2f}")
                cells.append(f"{self.errors[i, k]:>10.3e} {o:>6}")
            lines.append((f"{n:>6} " + " ".join(cells)).rstrip())
        return "\n".join(lines)


def _reference(reference, p, modes, hub) -> np.ndarray:
    if isinstance(reference, str):
        return exact_frequencies(p, modes, hub)
    if hasattr(reference, "natural_frequencies"):
        w = np.asarray(reference.natural_frequencies(modes, hub=hub), dtype=float)
        if w.shape != (modes,):
            name = getattr(reference, "name", type(reference).__name__)
            raise ValueError(f"the reference model {name!r} gives {w.size} of the {modes} frequencies")
        return w
    return _frequencies(reference, modes)[:modes]


def _frequencies(reference, modes) -> np.ndarray:
    """Given reference frequencies: at least ``modes`` finite numbers > 0 [rad/s]."""
    if reference is None or isinstance(reference, bool):
        raise ValueError(f"reference must be 'exact', frequencies or a model, got {reference!r}")
    w = check_array("reference", reference).ravel()
    if len(w) < modes or not np.all(w > 0):
        raise ValueError(f"reference frequencies must be {modes} positive numbers, got {reference!r}")
    return w


def _order_bounds(order):
    """``order`` of :func:`assert_mode_convergence`: None, a number > 0, or a pair 0 < lo < hi.

    Returns ``None`` or ``(lo, hi)`` (``hi = inf`` for a single number).
    """
    if order is None:
        return None
    if isinstance(order, (str, bytes)) or np.ndim(order) == 0:
        return check_range("order", order, 0.0, None, lo_open=True), np.inf
    return check_interval("order", order, 0.0, None, lo_open=True)


def _arguments(factory, sizes, reference, modes, hub):
    """The arguments both assertions share, checked before the first model is built."""
    check_callable("factory", factory, "a callable n -> model")
    sizes = tuple(int(n) for n in check_sizes(sizes))
    modes = check_count("modes", modes, 1)
    hub = check_hub(hub)
    if isinstance(reference, str):
        if reference != "exact":
            raise ValueError(f"reference must be 'exact', frequencies or a model, got {reference!r}")
    elif not hasattr(reference, "natural_frequencies"):
        _frequencies(reference, modes)
    return sizes, modes, hub


def _study(factory, sizes, reference, modes, hub, floor) -> ModeConvergence:
    models = []
    for n in sizes:
        m = factory(n)
        if not callable(getattr(m, "natural_frequencies", None)) or not hasattr(m, "p"):
            raise TypeError(
                f"factory({n!r}) must return a flexmodal model (with natural_frequencies and p), got {type(m).__name__}"
            )
        models.append(m)
    omega = np.array([m.natural_frequencies(modes, hub=hub) for m in models])
    ref = _reference(reference, models[0].p, modes, hub)
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.abs(omega - ref) / ref
        n = np.asarray(sizes, dtype=float)
        ratio = np.log(n[1:] / n[:-1])
        orders = np.log(err[:-1] / err[1:]) / ratio[:, None]
    orders[~np.isfinite(orders)] = np.nan
    usable = (err[1:] > floor) & np.isfinite(orders)
    return ModeConvergence(sizes, omega, ref, err, orders, usable)


def _fail(what: str, study: ModeConvergence):
    raise AssertionError(f"{what}\n{study.table()}")


def _finite(study: ModeConvergence) -> ModeConvergence:
    """Fail on frequencies that are not finite (NaN compares false with every bound)."""
    bad = np.argwhere(~np.isfinite(study.omega))
    if bad.size:
        i, k = bad[0]
        _fail(f"mode {k + 1} at n = {study.sizes[i]} is {float(study.omega[i, k])}: not a frequency", study)
    if not np.all(np.isfinite(study.reference) & (study.reference > 0)):
        _fail(f"the reference frequencies {study.reference.tolist()} are not all finite and > 0", study)
    return study


def assert_mode_convergence(
    factory, sizes, reference="exact", modes=5, order=None, rtol=None, hub="free", floor=1e-8
) -> ModeConvergence:
    """Assert that the first ``modes`` natural frequencies of ``factory(n)`` converge.

    Parameters
    ----------
    factory : callable
        ``factory(n)`` returns a flexmodal model (anything with ``natural_frequencies(k, hub)``
        and ``p``).
    sizes : sequence of int
        Increasing sizes.
    reference : "exact", array_like or model
        The exact frequencies of the model's parameters (characteristic equation,
        docs/model.md §2), given frequencies [rad/s], or a (finer) model.
    modes : int
        Number of nonzero frequencies checked.
    order : None, float or (float, float)
        None: the errors must decrease from each size to the next. A number in (0, inf): every
        checked observed order (T1) must be at least ``order``. A pair ``(lo, hi)`` with
        0 < lo < hi, both finite: within ``[lo, hi]``.
    rtol : float, optional
        Largest relative error allowed at the finest size, in (0, 1).
    hub : {"free", "clamped"}
    floor : float
        Round-off floor in [0, 1): a pair of sizes whose finer error is below it is not checked
        (the dense eigensolver leaves about 1e-9 relative on the first FE mode, docs/model.md
        §4). Every mode must have at least one checked pair.

    Returns
    -------
    ModeConvergence

    Raises
    ------
    AssertionError
        With the table of errors and observed orders, naming the failed condition (a frequency
        that is not finite fails too).
    ValueError, TypeError
        For an argument outside its range (checked before the first model is built): NaN or
        infinite tolerances, ``order <= 0``, ``rtol`` outside (0, 1), ``floor`` outside [0, 1),
        sizes that are not increasing integers, a factory that is not callable or does not
        return a model.
    """
    sizes, modes, hub = _arguments(factory, sizes, reference, modes, hub)
    bounds = _order_bounds(order)
    if rtol is not None:
        rtol = check_range("rtol", rtol, 0.0, 1.0, lo_open=True, hi_open=True)
    floor = check_range("floor", floor, 0.0, 1.0, hi_open=True)
    s = _finite(_study(factory, sizes, reference, modes, hub, floor))
    never = np.flatnonzero(~s.usable.any(axis=0))
    if never.size:
        _fail(
            f"modes {[int(k) + 1 for k in never]} are below the round-off floor {floor:g} at every refinement: "
            "choose coarser sizes",
            s,
        )
    if bounds is None:
        if np.any(s.orders[s.usable] <= 0):
            _fail("the errors do not decrease under refinement", s)
    else:
        lo, hi = bounds
        o = s.orders[s.usable]
        if np.any(o < lo) or np.any(o > hi):
            bound = f">= {lo:g}" if hi == np.inf else f"in [{lo:g}, {hi:g}]"
            _fail(f"observed orders must be {bound}", s)
    if rtol is not None and np.any(s.errors[-1] > rtol):
        _fail(f"relative error at n = {s.sizes[-1]} exceeds rtol = {rtol:g}", s)
    return s


def assert_ritz_bounds(factory, sizes, modes=3, hub="free", reference="exact", rtol=1e-9) -> ModeConvergence:
    """Assert the Rayleigh-Ritz bounds (T2): frequencies above the reference, non-increasing in n.

    Holds for conforming models on nested spaces (assumed modes, Galerkin, consistent-mass FE
    under mesh halving), not for finite differences or lumped masses (which converge from
    below). ``rtol`` in [0, 1) is the slack for the eigensolver's round-off. The other arguments
    are those of :func:`assert_mode_convergence`.

    Raises
    ------
    AssertionError
        With the table of errors, naming the size and the mode that break a bound (a frequency
        that is not finite fails too).
    ValueError, TypeError
        For an argument outside its range, checked before the first model is built.
    """
    sizes, modes, hub = _arguments(factory, sizes, reference, modes, hub)
    rtol = check_range("rtol", rtol, 0.0, 1.0, hi_open=True)
    s = _finite(_study(factory, sizes, reference, modes, hub, floor=0.0))
    below = np.argwhere(s.omega < s.reference * (1.0 - rtol))
    if below.size:
        i, k = below[0]
        _fail(
            f"mode {k + 1} at n = {s.sizes[i]} is below the reference ({s.omega[i, k]:.10g} < "
            f"{s.reference[k]:.10g} rad/s): not an upper bound",
            s,
        )
    up = np.argwhere(s.omega[1:] > s.omega[:-1] * (1.0 + rtol))
    if up.size:
        i, k = up[0]
        _fail(f"mode {k + 1} rises from n = {s.sizes[i]} to n = {s.sizes[i + 1]}: not monotone", s)
    return s
