"""``flexmodal modes``: natural frequencies of models against the exact ones (docs/model.md).

The frequencies are the undamped ones (of K and M, and the exact ones of the undamped PDE); for
a damped plant (``--kelvin-voigt``, ``--viscous``, ``--hub-damping``) the table also gives each
model's damping ratios (``damping_ratios``, docs/model.md §5.5), which the PDE model has not.
"""

from __future__ import annotations

import json

from flexmodal.cli.common import add_params, params_from, spec_list
from flexmodal.params import DAMPING, check_count
from flexmodal.pde.exact import exact_frequencies
from flexmodal.specs import build_model
from flexmodal.system import FirstOrderSystem

__all__ = ["add_arguments", "run"]


def add_arguments(m) -> None:
    """Add the ``modes`` options to ``m``."""
    m.add_argument("--n", type=int, default=6, help="number of nonzero frequencies (default 6)")
    m.add_argument(
        "--hub", choices=("free", "clamped"), default="free", help="hub condition (clamped: not on balanced models)"
    )
    m.add_argument(
        "--model",
        default="exact,fd:100,fem:20",
        help="comma-separated models: exact, pde, any spec of flexmodal.specs (default exact,fd:100,fem:20)",
    )
    m.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_params(m)


def run(args) -> int:
    """Print the table (or JSON); 2 for bad input, refused before any frequency is computed."""
    p = params_from(args)
    n = check_count("n", args.n, 1)
    specs = [s for s in spec_list("--model", args.model, extra=("exact",)) if s != "exact"]
    models = [build_model(s, p) for s in specs]
    names = [m.name for m in models]
    dup = sorted({nm for nm in names if names.count(nm) > 1})
    if dup:
        raise ValueError(f"--model: {dup} name the same model twice")
    if args.hub != "free":
        first = [m.name for m in models if isinstance(m, FirstOrderSystem)]
        if first:
            raise ValueError(f"--hub {args.hub}: {first} are first-order models, which have no clamped-hub variant")
    exact = exact_frequencies(p.undamped(), n, hub=args.hub)
    table = {"hub": args.hub, "n": n, "parameters": p.to_dict(), "exact": exact.tolist(), "models": {}}
    for model in models:
        w = model.natural_frequencies(n, hub=args.hub)
        if len(w) < n:
            raise ValueError(f"--n {n}: model {model.name!r} has only {len(w)} nonzero frequencies")
        table["models"][model.name] = {"omega": w.tolist(), "rel_error": ((w - exact) / exact).tolist()}
        if p.damped:
            ratios = getattr(model, "damping_ratios", None)
            zeta = None if ratios is None else ratios(n, hub=args.hub).tolist()
            table["models"][model.name]["zeta"] = zeta
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    names = list(table["models"])
    zcol = f" {'zeta':>10}" if p.damped else ""
    head = f"{'mode':>4} {'exact [rad/s]':>16}" + "".join(
        f" {nm + ' [rad/s]':>18} {'rel. err':>10}{zcol}" for nm in names
    )
    damping = "".join(f" {k}={getattr(p, k):g}" for k in DAMPING if getattr(p, k) != 0.0)
    kind = " (undamped) and damping ratios" if p.damped else ""
    print(
        f"natural frequencies{kind}, hub {args.hub}, EI={p.EI:g} rho={p.rho:g} L={p.L:g} Im={p.Im:g} m={p.m:g}{damping}"
    )
    print(head)
    for k in range(n):
        row = f"{k + 1:>4} {exact[k]:>16.8f}"
        for nm in names:
            d = table["models"][nm]
            row += f" {d['omega'][k]:>18.8f} {d['rel_error'][k]:>10.2e}"
            if p.damped:
                row += f" {'-':>10}" if d["zeta"] is None else f" {d['zeta'][k]:>10.3e}"
        print(row)
    return 0
