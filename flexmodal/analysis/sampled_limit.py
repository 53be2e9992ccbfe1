r"""The PDE's sample-time limit: the converged limit of :func:`~flexmodal.analysis.max_sample_time`
over finite-element refinement (docs/spillover.md §10).

A sampled loop on the PDE has no finite lifting; its largest stable sample time is judged on a
sequence of finite-element models ``fem:N`` (default N = 10, 20, 40, 80), each exact for its own
grid. The sequence either settles (the limit is set by the low, resolved modes: a property of the
beam) or keeps falling with N (the limit is set by the grid's top modes: a property of the grid,
not of the beam, and the PDE's limit is then at most the last value, possibly 0).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from flexmodal.analysis.sampled import max_sample_time
from flexmodal.controllers.base import Controller
from flexmodal.params import Manipulator, check_manipulator
from flexmodal.specs import build_model

__all__ = ["ConvergedSampleTime", "converged_sample_time"]

#: Relative change between the last two grids below which the limit counts as converged.
CONVERGED_RTOL = 0.02


@dataclass(frozen=True)
class ConvergedSampleTime:
    """Result of :func:`converged_sample_time`.

    Attributes
    ----------
    limit : float
        The converged largest stable sample time [s] (the finest grid's value), or the finest
        grid's value as an upper bound when not converged.
    converged : bool
        Whether the last two grids agree to :data:`CONVERGED_RTOL`.
    sizes : tuple of int
        The element counts N of the grids.
    values : tuple of float
        ``max_sample_time`` on each grid [s].
    specs : tuple of str
        The model specs used.
    note : str
        A sentence on the convergence.
    """

    limit: float
    converged: bool
    sizes: tuple
    values: tuple
    specs: tuple
    note: str


def converged_sample_time(
    p: Manipulator,
    law: Controller,
    delay: float = 0.0,
    sizes=(10, 20, 40, 80),
    hold: str = "zoh",
    theta_d=0.5,
    tip_rate: str = "measured",
) -> ConvergedSampleTime:
    """The PDE's largest stable sample time as the limit over ``fem:N``, N in ``sizes``.

    Parameters
    ----------
    p : Manipulator
        The plant (damping included).
    law : Controller
        Any law (linearized at rest at ``theta_d``).
    delay : float
        A loop delay [s] in addition to the sampling (as in ``max_sample_time``).
    sizes : sequence of int
        At least two increasing element counts.
    hold : str
        "zoh" or "foh".
    tip_rate : str
        How a law's tip-shear rate is taken ("measured" or "difference", as in ``max_sample_time``;
        on the force-balance shear of ``fem:N`` only "difference" exists).
    """
    p = check_manipulator(p)
    sizes = tuple(int(n) for n in sizes)
    if len(sizes) < 2 or any(b <= a for a, b in itertools.pairwise(sizes)) or sizes[0] < 2:
        raise ValueError(f"sizes must be at least two increasing element counts >= 2, got {sizes}")
    specs = tuple(f"fem:{n}" for n in sizes)
    values = tuple(float(max_sample_time(build_model(s, p), law, delay, theta_d, hold, tip_rate)) for s in specs)
    last, prev = values[-1], values[-2]
    if (math.isinf(last) and math.isinf(prev)) or all(v == 0.0 for v in values):
        conv = True
    else:
        conv = bool(np.isfinite(last) and last > 0 and abs(last - prev) <= CONVERGED_RTOL * last)
    trend = ", ".join(f"{s}: {v:.4g} s" for s, v in zip(specs, values, strict=True))
    if all(v == 0.0 for v in values):
        note = f"0 on every grid ({trend}): the sampled loop is unstable at the smallest sample time scanned"
    elif conv:
        note = f"converged ({trend}): the limit is set by the resolved modes, a property of the beam"
    elif last < prev:
        note = (
            f"not converged, falling with refinement ({trend}): the limit is set by the grid's top modes, a "
            "property of the grid; the PDE's is at most the finest value"
        )
    else:
        note = f"not converged ({trend})"
    return ConvergedSampleTime(last, conv, sizes, values, specs, note)
