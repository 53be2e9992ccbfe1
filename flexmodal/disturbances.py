r"""Boundary disturbances p1(t) (hub torque, N m) and p2(t) (tip force, N) (docs/simulation.md §5).

Presets (both guesses; the paper does not give its disturbances):

* ``"constant"``: :math:`p_1 = +0.5` N m, :math:`p_2 = -0.5` N, matched to Table 2's sign pattern.
* ``"sinusoidal"``: :math:`d(t) = 0.1 + 0.1\sin\pi t + 0.1\sin 2\pi t + 0.1\sin 3\pi t`,
  :math:`p_1 = d(t)`, :math:`p_2 = -d(t)` (the He-school default, with Table 2's opposite signs).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from flexmodal.params import check_finite

__all__ = ["PRESETS", "Constant", "Disturbance", "FromCallable", "Sinusoidal", "as_disturbance"]


class Disturbance:
    """Callable t -> (p1, p2)."""

    def __call__(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict:
        return {"kind": type(self).__name__}

    def symbolic(self, t):
        """(p1, p2) as a casadi expression of the symbol t, or None if there is none (the
        adaptive integrator then runs its numpy path, docs/simulation.md §3).
        """
        return None


@dataclass(frozen=True)
class Constant(Disturbance):
    p1: float = 0.0
    p2: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "p1", check_finite("p1", self.p1))
        object.__setattr__(self, "p2", check_finite("p2", self.p2))

    def __call__(self, t):
        return np.array([self.p1, self.p2])

    def symbolic(self, t):
        return ca.vertcat(self.p1 + 0.0 * t, self.p2 + 0.0 * t)

    def describe(self):
        return {"kind": "constant", "p1": self.p1, "p2": self.p2}


@dataclass(frozen=True)
class Sinusoidal(Disturbance):
    r""":math:`d(t) = a_0 + a\,(\sin\pi t + \sin 2\pi t + \sin 3\pi t)`, :math:`(p_1, p_2) = (s_1 d, s_2 d)`."""

    a0: float = 0.1
    a: float = 0.1
    signs: tuple = (1.0, -1.0)

    def __call__(self, t):
        d = self.a0 + self.a * (math.sin(math.pi * t) + math.sin(2 * math.pi * t) + math.sin(3 * math.pi * t))
        return np.array([self.signs[0] * d, self.signs[1] * d])

    def symbolic(self, t):
        d = self.a0 + self.a * (ca.sin(math.pi * t) + ca.sin(2 * math.pi * t) + ca.sin(3 * math.pi * t))
        return ca.vertcat(self.signs[0] * d, self.signs[1] * d)

    def describe(self):
        return {"kind": "sinusoidal", "a0": self.a0, "a": self.a, "signs": list(self.signs)}


@dataclass(frozen=True)
class FromCallable(Disturbance):
    func: Callable

    def __call__(self, t):
        v = np.asarray(self.func(t), dtype=float).reshape(-1)
        if v.shape != (2,) or not np.all(np.isfinite(v)):
            raise ValueError(f"disturbance({t!r}) must return two finite numbers (p1, p2), got {v!r}")
        return v

    def describe(self):
        return {"kind": "callable", "repr": repr(self.func)}


PRESETS = {
    "none": Constant(0.0, 0.0),
    "constant": Constant(0.5, -0.5),
    "sinusoidal": Sinusoidal(),
}


def as_disturbance(spec) -> Disturbance:
    """None, a preset name, a pair of constants, a Disturbance or a callable t -> (p1, p2)."""
    if spec is None:
        return PRESETS["none"]
    if isinstance(spec, Disturbance):
        return spec
    if isinstance(spec, str):
        if spec not in PRESETS:
            raise ValueError(f"unknown disturbance preset {spec!r}; presets are {sorted(PRESETS)}")
        return PRESETS[spec]
    if callable(spec):
        return FromCallable(spec)
    try:
        p1, p2 = spec
    except (TypeError, ValueError):
        raise ValueError(f"disturbance must be None, a preset name, (p1, p2) or a callable, got {spec!r}") from None
    return Constant(p1, p2)
