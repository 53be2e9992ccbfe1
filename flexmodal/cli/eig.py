"""``flexmodal eig``: open-loop eigenvalues, frequency convergence and Bode plots of several models.

Writes into ``--out``: ``eigenvalues.png``, ``convergence.png``, ``bode_<input>_<output>.png``,
``frequencies.json``, ``frequencies.md`` and ``convergence.json``, each whole or not at all; prints
the frequency table (or, with ``--json``, the table and the list of files as JSON).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flexmodal.specs import build_model, parse_spec
from flexmodal.cli.common import add_params, params_from
from flexmodal.io import atomic_savefig, check_out_dir, write_json, write_text
from flexmodal.analysis.modal import bode_compare, convergence_plot, convergence_study, eigen_plot, frequency_table

__all__ = ["add_arguments", "run", "CONVERGENCE_SIZES"]

#: Sizes swept for the convergence figure, per model kind.
CONVERGENCE_SIZES = {
    "fd": [5, 10, 20, 40, 80, 160],
    "fem": [1, 2, 4, 8, 16, 32],
    "amm": [1, 2, 3, 4, 6, 8, 12],
    "galerkin": [1, 2, 4, 8],
    "balanced": [2, 4, 8, 12, 16, 24],
}

DEFAULT_MODELS = "fd:100,fem:40,amm:4,galerkin:6"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``eig`` options to ``parser``."""
    parser.add_argument("--models", default=DEFAULT_MODELS,
                        help=f"comma-separated model specs (default {DEFAULT_MODELS}); "
                             "see flexmodal.specs.build_model")
    parser.add_argument("--out", default="results/eig", help="output directory (default results/eig)")
    parser.add_argument("--n", type=int, default=6, help="number of nonzero frequencies (default 6)")
    parser.add_argument("--bode", default="tau:theta,tau:lL",
                        help="comma-separated input:output channels for Bode plots (default tau:theta,tau:lL)")
    parser.add_argument("--no-convergence", action="store_true", help="skip the convergence sweep")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_params(parser)


def _specs(text: str) -> list[str]:
    specs = [s.strip() for s in text.split(",") if s.strip()]
    if not specs:
        raise ValueError("--models is empty")
    return specs


def _channels(text: str) -> list[tuple[str, str]]:
    out = []
    for item in (s.strip() for s in text.split(",") if s.strip()):
        if item.count(":") != 1:
            raise ValueError(f"--bode channel {item!r} must look like 'tau:theta'")
        u, y = item.split(":")
        out.append((u, y))
    return out


def convergence_families(specs: list[str]) -> dict:
    """One convergence family per distinct model kind (and option) among ``specs``."""
    fams = {}
    for spec in specs:
        kind, _, opts = parse_spec(spec)
        label = f"{kind}:{{n}}" + (f"/{opts['option']}" if opts else "")
        fams.setdefault(label, CONVERGENCE_SIZES.get(kind, []))
    return {k: v for k, v in fams.items() if v}


def _save(fig, path: Path) -> str:
    return atomic_savefig(fig, path, dpi=120)


def run(args) -> int:
    """Build the models, write the figures and tables, print the frequency table."""
    check_out_dir(args.out)
    p = params_from(args)
    specs = _specs(args.models)
    channels = _channels(args.bode)  # every option checked before the first model is built
    models = {m.name: m for m in (build_model(s, p) for s in specs)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = frequency_table(models, args.n)
    write_text(out / "frequencies.json", table.to_json())
    write_text(out / "frequencies.md", table.to_markdown() + "\n")
    files = [str(out / "frequencies.json"), str(out / "frequencies.md")]
    files.append(_save(eigen_plot(models, n_error=args.n, max_freq=2.0 * table.exact[-1]), out / "eigenvalues.png"))
    for u, y in channels:
        files.append(_save(bode_compare(models, u, y), out / f"bode_{u}_{y}.png"))
    if not args.no_convergence:
        study = convergence_study(p, convergence_families(specs), n=min(3, args.n))
        write_json(out / "convergence.json", study.to_dict(), indent=2)
        files += [str(out / "convergence.json"), _save(convergence_plot(study), out / "convergence.png")]
    if args.json:
        print(json.dumps({"frequencies": table.to_dict(), "files": files}, indent=2))
    else:
        print(f"natural frequencies [rad/s], hub free, EI={p.EI:g} rho={p.rho:g} L={p.L:g} Im={p.Im:g} m={p.m:g}")
        print(table)
        print("wrote " + ", ".join(files))
    return 0
