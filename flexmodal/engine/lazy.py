"""A signal table whose expensive entries are computed on first use (docs/simulation.md §4)."""

from __future__ import annotations

__all__ = ["LazySignals"]


class LazySignals(dict):
    """A dict of signals in which some values are callables evaluated on first access.

    Iteration order and names are those of a plain dict; ``r["energy"]``, ``items()``,
    ``values()`` and ``get`` return computed arrays (then cached), so a Result built on it
    behaves exactly like one built on a dict, and a run pays for the kinetic-plus-potential
    energy (a quadratic form over every stored time) only when it is read.
    """

    def __init__(self, values=(), lazy=None):
        super().__init__(values)
        self._lazy = dict(lazy or {})
        for k in self._lazy:
            super().__setitem__(k, None)

    def __getitem__(self, key):
        if key in self._lazy:
            super().__setitem__(key, self._lazy.pop(key)())
        return super().__getitem__(key)

    def __setitem__(self, key, value):
        self._lazy.pop(key, None)
        super().__setitem__(key, value)

    def get(self, key, default=None):
        return self[key] if key in self else default

    def _materialize(self):
        for k in list(self._lazy):
            self[k]

    def items(self):
        self._materialize()
        return super().items()

    def values(self):
        self._materialize()
        return super().values()

    def copy(self):
        self._materialize()
        return dict(self)

    def __reduce__(self):
        self._materialize()
        return (dict, (dict(self),))

    def __repr__(self):
        return "LazySignals(" + ", ".join(f"{k!r}{' (lazy)' if k in self._lazy else ''}" for k in self) + ")"
