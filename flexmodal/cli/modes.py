"""``flexmodal modes``: natural frequencies of models against the exact ones (docs/model.md)."""

from __future__ import annotations

import json

from flexmodal.cli.common import add_params, params_from
from flexmodal.pde.exact import exact_frequencies
from flexmodal.specs import build_model

__all__ = ["add_arguments", "run"]


def add_arguments(m) -> None:
    """Add the ``modes`` options to ``m``."""
    m.add_argument("--n", type=int, default=6, help="number of nonzero frequencies (default 6)")
    m.add_argument("--hub", choices=("free", "clamped"), default="free")
    m.add_argument("--model", default="exact,fd:100,fem:20",
                   help="comma-separated models: exact, pde, any spec of flexmodal.specs (default exact,fd:100,fem:20)")
    m.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_params(m)


def run(args) -> int:
    p = params_from(args)
    exact = exact_frequencies(p, args.n, hub=args.hub)
    table = {"hub": args.hub, "n": args.n, "parameters": p.to_dict(), "exact": exact.tolist(), "models": {}}
    for spec in args.model.split(","):
        spec = spec.strip()
        if spec == "exact":
            continue
        model = build_model(spec, p)
        w = model.natural_frequencies(args.n, hub=args.hub)
        table["models"][model.name] = {"omega": w.tolist(), "rel_error": ((w - exact) / exact).tolist()}
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    names = list(table["models"])
    head = f"{'mode':>4} {'exact [rad/s]':>16}" + "".join(f" {nm + ' [rad/s]':>18} {'rel. err':>10}" for nm in names)
    print(f"natural frequencies, hub {args.hub}, EI={p.EI:g} rho={p.rho:g} L={p.L:g} Im={p.Im:g} m={p.m:g}")
    print(head)
    for k in range(args.n):
        row = f"{k + 1:>4} {exact[k]:>16.8f}"
        for nm in names:
            d = table["models"][nm]
            row += f" {d['omega'][k]:>18.8f} {d['rel_error'][k]:>10.2e}"
        print(row)
    return 0
