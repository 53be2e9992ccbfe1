"""The one name -> law table: ``build_controller("BoundaryPD", kp=60)`` (docs/controllers.md).

Every place that turns a user's word into a law (the reproduction, the Table 2 audit, the
spillover studies, the command line) asks this table, so a law's name means the same law
everywhere. Names are the classes' names; gains are the classes' keyword arguments, checked by
the classes themselves.
"""

from __future__ import annotations

from types import MappingProxyType

from flexmodal.controllers.adaptive import AdaptiveBoundary
from flexmodal.controllers.base import Controller
from flexmodal.controllers.boundary import BoundaryPD, JointPD
from flexmodal.controllers.nn import RBFNN
from flexmodal.controllers.rbf import BoundaryPDRBF

__all__ = ["LAWS", "build_controller"]

#: Law name -> class; the names users type.
LAWS = MappingProxyType({c.__name__: c for c in (JointPD, BoundaryPD, BoundaryPDRBF, AdaptiveBoundary, RBFNN)})


def build_controller(name: str, **gains) -> Controller:
    """The law ``name`` (a key of :data:`LAWS`) with the given gains, the class's defaults elsewhere.

    Parameters
    ----------
    name : str
        ``"JointPD"``, ``"BoundaryPD"``, ``"BoundaryPDRBF"``, ``"AdaptiveBoundary"`` or ``"RBFNN"``.
    **gains
        Keyword arguments of the law's class (``kp``, ``kd``, ``k``, ``tip_rate_term``, ...).

    Raises
    ------
    TypeError
        ``name`` is not a string, or a gain the law does not have.
    ValueError
        An unknown name (the message lists the known ones) or a gain out of range.
    """
    if not isinstance(name, str):
        raise TypeError(f"law name must be a string (one of {', '.join(LAWS)}), got {type(name).__name__}")
    if name not in LAWS:
        raise ValueError(f"unknown law {name!r}; known laws: {', '.join(LAWS)}")
    cls = LAWS[name]
    try:
        return cls(**gains)
    except TypeError as exc:
        fields = [f for f in cls.__dataclass_fields__ if cls.__dataclass_fields__[f].init]
        raise TypeError(
            f"{name} has no gain among {sorted(gains)}; its gains are {', '.join(fields)} ({exc})"
        ) from None
