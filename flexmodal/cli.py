"""The ``flexmodal`` command line: ``flexmodal modes | eig | lyapunov | spillover | reproduce``."""

from __future__ import annotations

import argparse
import json
import sys


from .params import PAPER, Manipulator

__all__ = ["main"]


def _add_params(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("parameters (default: Table 1)")
    for name in ("EI", "rho", "L", "Im", "m"):
        g.add_argument(f"--{name}", type=float, default=getattr(PAPER, name))


def _params(args) -> Manipulator:
    return Manipulator(args.EI, args.rho, args.L, args.Im, args.m)


def _cmd_modes(args) -> int:
    from .exact import exact_frequencies
    from .models import build_model

    p = _params(args)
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


def _cmd_reproduce(args) -> int:
    from .reproduce import run

    t_final = args.t_final if args.t_final is not None else (4.0 if args.quick else 20.0)
    res = run(args.out, grid="coarse" if args.quick else args.grid, disturbance=args.disturbance, t_final=t_final,
              quick=args.quick, workers=args.workers, p=_params(args))
    failed = [s for s in res["summaries"] if "error" in s]
    return 1 if failed and len(failed) == len(res["summaries"]) else 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="flexmodal", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    m = sub.add_parser("modes", help="natural frequencies of models against the exact ones")
    m.add_argument("--n", type=int, default=6, help="number of nonzero frequencies (default 6)")
    m.add_argument("--hub", choices=("free", "clamped"), default="free")
    m.add_argument("--model", default="exact,fd:100,fem:20",
                   help="comma-separated models: exact, fd:N, fem:N (default exact,fd:100,fem:20)")
    m.add_argument("--json", action="store_true", help="print JSON instead of a table")
    _add_params(m)
    m.set_defaults(func=_cmd_modes)

    from . import lyapunov, spillover
    from .analysis import eig_cli

    for name, module, add, run, helptext in (
            ("lyapunov", lyapunov, "add_cli_arguments", "run_cli", "Lyapunov gain conditions eps1-eps5 (printed and corrected)"),
            ("spillover", spillover, "add_cli_arguments", "run_cli",
             "spillover studies, closed-loop eigenvalues, decay against grid size"),
            ("eig", eig_cli, "add_arguments", "run", "open-loop eigenvalues, convergence and Bode figures of several models")):
        sp = sub.add_parser(name, help=helptext)
        getattr(module, add)(sp)
        sp.set_defaults(func=getattr(module, run))

    rp = sub.add_parser("reproduce", help="the paper reproduction: Figs. 3-7 and Table 2, full and reduced models")
    rp.add_argument("--out", default="results", help="output folder (default results)")
    rp.add_argument("--grid", choices=("paper", "coarse"), default="paper",
                    help="full model: paper = FD dx = 0.01 (100 segments), coarse = 20 segments")
    rp.add_argument("--disturbance", choices=("constant", "sinusoidal", "none"), default="constant")
    rp.add_argument("--t-final", type=float, default=None, help="simulated time [s] (default 20; 4 with --quick)")
    rp.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    rp.add_argument("--quick", action="store_true", help="coarse grid and 4 s runs; still writes every file")
    _add_params(rp)
    rp.set_defaults(func=_cmd_reproduce)

    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        print(f"flexmodal {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
