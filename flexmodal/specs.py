"""Model specifications as short strings, for the command line and studies: ``fd:100``, ``fem:40``."""

from __future__ import annotations

from flexmodal.params import Manipulator
from flexmodal.pde.fd import fd_model
from flexmodal.pde.fem import fem_model
from flexmodal.pde.transcendental import pde_model
from flexmodal.reductions.assumed import assumed_modes
from flexmodal.reductions.modal import galerkin
from flexmodal.reductions.balancing import balanced

__all__ = ["build_model", "parse_spec"]


def parse_spec(spec: str) -> tuple[str, int, dict]:
    """Split ``"kind:N[/option]"`` into (kind, N, options); ``"pde"`` (the PDE itself) is (pde, 0, {})."""
    if isinstance(spec, str) and spec.strip().lower() == "pde":
        return "pde", 0, {}
    if not isinstance(spec, str) or ":" not in spec:
        raise ValueError(f"model spec must look like 'fd:100', 'fem:40', 'amm:4', 'galerkin:6' or "
                         f"'balanced:12', got {spec!r}")
    kind, rest = spec.split(":", 1)
    size, *opts = rest.split("/")
    try:
        n = int(size)
    except ValueError:
        raise ValueError(f"model spec {spec!r}: size {size!r} is not an integer") from None
    return kind.strip().lower(), n, {"option": opts[0]} if opts else {}


def build_model(spec: str, p: Manipulator):
    """Build a model from a spec string (``pde``, ``fd:N[/flux|/visc]``, ``fem:N[/element|/visc]``, ``amm:N[/basis]``,
    ``galerkin:N``, ``balanced:N``)."""
    kind, n, opts = parse_spec(spec)
    opt = opts.get("option")
    if kind == "pde":
        return pde_model(p)
    if kind == "fd":
        if opt == "visc":
            return fd_model(p, n, viscosity="auto")
        return fd_model(p, n, tip_shear=opt or "node")
    if kind == "fem":
        if opt == "visc":
            return fem_model(p, n, viscosity="auto")
        return fem_model(p, n, tip_shear=opt or "flux")
    if kind == "amm":
        return assumed_modes(p, n, basis=opt or "clamped-free")
    if kind == "galerkin":
        return galerkin(p, n, basis=opt or "exact")
    if kind == "balanced":
        return balanced(fem_model(p, 40), n)
    raise ValueError(f"unknown model kind {kind!r} in {spec!r}; use pde, fd, fem, amm, galerkin or balanced")
