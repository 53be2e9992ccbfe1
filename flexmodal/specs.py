"""Model specifications as short strings, for the command line and studies: ``fd:100``, ``fem:40``.

Grammar (docs/architecture.md, "From a spec string to a Result"): ``pde`` (the PDE itself, no
size), or ``kind:N`` followed by ``/option`` words. Every option is parsed or refused: an unknown
option, one given twice, or two options that set the same thing (``fd:20/node/flux``) raise
``ValueError`` naming the option and the allowed ones. The order of options does not matter.

| kind | builder | options |
|---|---|---|
| ``fd`` | :func:`flexmodal.fd_model` | tip shear ``flux`` (default) or ``node`` (the literature's); ``visc`` |
| ``fem`` | :func:`flexmodal.fem_model` | tip shear ``flux`` (default) or ``element``; ``visc`` |
| ``amm`` | :func:`flexmodal.assumed_modes` | basis ``clamped-free`` (default), ``clamped-mass``, ``polynomial`` |
| ``galerkin`` | :func:`flexmodal.galerkin` | basis ``exact`` (default) or ``pinned-free`` |
| ``balanced`` | :func:`flexmodal.balanced` of ``fem_model(p, 40)`` | none |
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from types import MappingProxyType

from flexmodal.params import Manipulator
from flexmodal.pde.fd import FD_TIP_SHEARS, fd_model
from flexmodal.pde.fem import FEM_TIP_SHEARS, fem_model
from flexmodal.pde.transcendental import pde_model
from flexmodal.reductions.assumed import assumed_modes
from flexmodal.reductions.balancing import balanced
from flexmodal.reductions.modal import GALERKIN_BASES, galerkin
from flexmodal.reductions.ritz import BASES

__all__ = ["SPEC_OPTIONS", "ModelSpec", "build_model", "parse_spec", "spec_family"]


def _choices(keyword: str, values) -> dict:
    return {v: (keyword, v) for v in values}


#: For each kind: option word -> (builder keyword, value). Two words with the same keyword exclude
#: each other.
SPEC_OPTIONS = MappingProxyType(
    {
        "pde": {},
        "fd": {**_choices("tip_shear", FD_TIP_SHEARS), "visc": ("viscosity", "auto")},
        "fem": {**_choices("tip_shear", FEM_TIP_SHEARS), "visc": ("viscosity", "auto")},
        "amm": _choices("basis", BASES),
        "galerkin": _choices("basis", GALERKIN_BASES),
        "balanced": {},
    }
)


def _default(builder, keyword: str) -> str:
    """The default of ``keyword`` in ``builder``'s signature."""
    return inspect.signature(builder).parameters[keyword].default


#: The builders' defaults (read from their signatures): an option word that names one is accepted and
#: left out of the canonical spec.
_DEFAULTS = {
    "fd": _default(fd_model, "tip_shear"),
    "fem": _default(fem_model, "tip_shear"),
    "amm": _default(assumed_modes, "basis"),
    "galerkin": _default(galerkin, "basis"),
}

_EXAMPLES = "'pde', 'fd:100', 'fd:100/node', 'fem:40/element', 'amm:4/clamped-mass', 'galerkin:6' or 'balanced:12'"


@dataclass(frozen=True)
class ModelSpec:
    """A parsed model spec: the kind, the size (0 for ``pde``) and the builder's keywords."""

    kind: str
    size: int
    options: tuple[str, ...]  # the option words, in the table's order, without the defaults
    kwargs: MappingProxyType

    @property
    def family(self) -> str:
        """The spec with ``{n}`` for the size: ``"fd:{n}/node"`` (a convergence family's label)."""
        if self.kind == "pde":
            return "pde"
        return f"{self.kind}:{{n}}" + "".join(f"/{o}" for o in self.options)

    def __str__(self) -> str:
        return self.family.replace("{n}", str(self.size))

    def build(self, p: Manipulator):
        """The model this spec names, for the plant ``p``."""
        kw = dict(self.kwargs)
        if self.kind == "pde":
            return pde_model(p)
        if self.kind == "fd":
            return fd_model(p, self.size, **kw)
        if self.kind == "fem":
            return fem_model(p, self.size, **kw)
        if self.kind == "amm":
            return assumed_modes(p, self.size, **kw)
        if self.kind == "galerkin":
            return galerkin(p, self.size, **kw)
        return balanced(fem_model(p, 40), self.size)


def parse_spec(spec: str) -> ModelSpec:
    """Parse ``"kind:N[/option...]"`` (or ``"pde"``) into a :class:`ModelSpec`, refusing what it cannot use.

    Raises
    ------
    TypeError
        ``spec`` is not a string.
    ValueError
        An unknown kind or option, a size that is not an integer, a size for ``pde``, an option
        given twice or two options that set the same keyword; the message names the allowed ones.
    """
    if not isinstance(spec, str):
        raise TypeError(f"model spec must be a string like {_EXAMPLES}, got {type(spec).__name__}")
    text = spec.strip().lower()
    head, *words = text.split("/")
    kind, sep, size = head.partition(":")
    kind = kind.strip()
    if not sep and kind not in SPEC_OPTIONS:
        raise ValueError(f"model spec must look like {_EXAMPLES}, got {spec!r}")
    if kind not in SPEC_OPTIONS:
        raise ValueError(
            f"model spec {spec!r}: unknown model kind {kind!r}; use {', '.join(SPEC_OPTIONS)} (e.g. {_EXAMPLES})"
        )
    if kind == "pde":
        if sep or words:
            raise ValueError(f"model spec {spec!r}: 'pde' is the PDE itself and takes no size and no options")
        return ModelSpec("pde", 0, (), MappingProxyType({}))
    if not sep or not size.strip():
        raise ValueError(f"model spec {spec!r}: {kind} needs a size, e.g. '{kind}:20'")
    try:
        n = int(size.strip())
    except ValueError:
        raise ValueError(f"model spec {spec!r}: size {size.strip()!r} is not an integer") from None
    table = SPEC_OPTIONS[kind]
    kwargs: dict = {}
    seen: dict = {}
    for raw in words:
        word = raw.strip()
        if word not in table:
            allowed = ", ".join(f"/{o}" for o in table) or "none"
            raise ValueError(f"model spec {spec!r}: unknown option {'/' + word!r} for {kind}; allowed: {allowed}")
        key, value = table[word]
        if key in kwargs:
            why = "is given twice" if seen[key] == word else f"conflicts with /{seen[key]} (both set {key})"
            raise ValueError(f"model spec {spec!r}: option /{word} {why}")
        kwargs[key], seen[key] = value, word
    options = tuple(o for o in table if o in seen.values() and o != _DEFAULTS.get(kind))
    return ModelSpec(kind, n, options, MappingProxyType(kwargs))


def spec_family(spec: str) -> str:
    """The convergence-family label of ``spec``: ``"fd:20/node"`` -> ``"fd:{n}/node"``."""
    return parse_spec(spec).family


def build_model(spec: str, p: Manipulator):
    """Build a model from a spec string (module docstring: ``pde``, ``fd:N[/node|/flux][/visc]``, ...).

    Parameters
    ----------
    spec : str
        The model's spec; every option is parsed or refused (:func:`parse_spec`).
    p : Manipulator
        The plant.
    """
    return parse_spec(spec).build(p)
