r"""Field maps: the rows :math:`\Phi_d(x)` with :math:`\partial_x^d y(x) = \Phi_d(x)\,q` that give
every model with shapes its deflection field (docs/simulation.md §4). :class:`FieldMap` is the
base, :class:`PlainField` wraps a function of x, :class:`DerivedField` is built on another map;
the models' own maps (FD nodes, Hermite elements, Ritz shapes, projections) subclass them. The
names are re-exported by :mod:`flexmodal.system`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmodal.params import check_count

__all__ = ["DerivedField", "FieldMap", "PlainField", "as_field_map"]


class FieldMap:
    r"""A model's field map: rows :math:`\Phi_d(x)` with :math:`\partial_x^d y(x) = \Phi_d(x)\,q`.

    Subclasses implement :meth:`evaluate` and set :attr:`max_derivative`; calling the map checks
    ``derivative`` first. ``nodes`` are the positions [m] between which the map is one polynomial
    (the FD nodes, the FE element ends), or None for a smooth map (modal shapes).
    """

    #: Highest x-derivative the map evaluates (0..3).
    max_derivative: int = 3

    @property
    def nodes(self) -> np.ndarray | None:
        return None

    def evaluate(self, x: np.ndarray, derivative: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, x, derivative: int = 0) -> np.ndarray:
        """Rows (len(x), n) of the ``derivative``-th x-derivative of y at the positions ``x`` [m]."""
        d = check_count("derivative", derivative, 0)
        if d > self.max_derivative:
            raise ValueError(
                f"derivative must be <= {self.max_derivative} for the field map "
                f"{type(self).__name__}, got {derivative!r}"
            )
        return self.evaluate(np.atleast_1d(np.asarray(x, dtype=float)), d)


@dataclass(frozen=True)
class PlainField(FieldMap):
    """A callable ``fn(x) -> rows`` of the deflection alone, as a :class:`FieldMap` (no derivatives)."""

    fn: Callable
    max_derivative = 0

    def evaluate(self, x, derivative):
        return np.asarray(self.fn(x), dtype=float)


class DerivedField(FieldMap):
    """A field map built on another one, ``self.fmap``: it has the same derivatives and nodes."""

    fmap: FieldMap

    # a derived map's bound is its base map's, not a class constant
    @property
    def max_derivative(self) -> int:  # type: ignore[override]
        return self.fmap.max_derivative

    @property
    def nodes(self):
        return self.fmap.nodes


def as_field_map(fmap) -> FieldMap | None:
    """``fmap`` itself if it is a :class:`FieldMap` (or None), else :class:`PlainField` (fmap)."""
    if fmap is None or isinstance(fmap, FieldMap):
        return fmap
    if not callable(fmap):
        raise TypeError(f"a field map must be callable, got {type(fmap).__name__}")
    return PlainField(fmap)
