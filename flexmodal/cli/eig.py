"""``flexmodal eig``: open-loop eigenvalues, frequency convergence and Bode plots of several models.

Writes into ``--out``: ``eigenvalues.png``, ``convergence.png``, ``bode_<input>_<output>.png``,
``frequencies.json``, ``frequencies.md`` and ``convergence.json``, each whole or not at all; prints
the frequency table (or, with ``--json``, the table and the list of files as JSON).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flexmodal.analysis.modal import bode_compare, convergence_plot, convergence_study, eigen_plot, frequency_table
from flexmodal.cli.common import add_params, params_from, spec_list
from flexmodal.io import atomic_savefig, check_out_dir, write_json, write_text
from flexmodal.params import check_count
from flexmodal.specs import build_model, parse_spec
from flexmodal.system import INPUTS

__all__ = ["CONVERGENCE_SIZES", "add_arguments", "run"]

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
    parser.add_argument(
        "--models",
        default=DEFAULT_MODELS,
        help=f"comma-separated model specs (default {DEFAULT_MODELS}); see flexmodal.specs.build_model",
    )
    parser.add_argument("--out", default="results/eig", help="output directory (default results/eig)")
    parser.add_argument("--n", type=int, default=6, help="number of nonzero frequencies (default 6)")
    parser.add_argument(
        "--bode",
        default="tau:theta,tau:lL",
        help="comma-separated input:output channels for Bode plots (default tau:theta,tau:lL); the input one "
        "of tau, F, p1, p2, the output a measurement of every model",
    )
    parser.add_argument(
        "--no-convergence",
        action="store_true",
        help="skip the convergence sweep (needed when no model family can be refined, e.g. --models pde)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_params(parser)


def _channels(text: str) -> list[tuple[str, str]]:
    items = [s.strip() for s in text.split(",")]
    if not all(items):
        raise ValueError(f"--bode {text!r} has an empty entry: give channels such as tau:theta,tau:lL")
    out = []
    for item in items:
        if item.count(":") != 1:
            raise ValueError(f"--bode channel {item!r} must look like 'tau:theta'")
        u, y = (s.strip() for s in item.split(":"))
        if (u, y) in out:
            raise ValueError(f"--bode names the channel {u}:{y} more than once")
        out.append((u, y))
    return out


def _check_channels(channels, models: dict) -> None:
    """Every channel's input among tau, F, p1, p2 and its output measured by every model."""
    for u, y in channels:
        if u not in INPUTS:
            raise ValueError(f"--bode {u}:{y}: unknown input {u!r}; the inputs are {', '.join(INPUTS)}")
        for m in models.values():
            if y not in m.output_names:
                raise ValueError(
                    f"--bode {u}:{y}: model {m.name!r} has no measurement {y!r}; it measures "
                    f"{', '.join(m.output_names)}"
                )


def convergence_families(specs: list[str]) -> dict:
    """One convergence family per distinct model kind (and option) among ``specs``."""
    fams = {}
    for spec in specs:
        parsed = parse_spec(spec)
        fams.setdefault(parsed.family, CONVERGENCE_SIZES.get(parsed.kind, []))
    return {k: v for k, v in fams.items() if v}


def _save(fig, path: Path) -> str:
    return atomic_savefig(fig, path, dpi=120)


def run(args) -> int:
    """Build the models, write the figures and tables, print the frequency table."""
    check_out_dir(args.out)
    p = params_from(args)
    n = check_count("n", args.n, 1)
    specs = spec_list("--models", args.models)
    channels = _channels(args.bode)  # every option checked before the first model is built
    families = {} if args.no_convergence else convergence_families(specs)
    if not args.no_convergence and not families:
        raise ValueError(
            f"--models {args.models}: no model family to refine for the convergence figure "
            f"({', '.join(CONVERGENCE_SIZES)}); add --no-convergence"
        )
    built = [build_model(s, p) for s in specs]
    models = {m.name: m for m in built}
    if len(models) < len(built):
        names = [m.name for m in built]
        raise ValueError(f"--models: {sorted({nm for nm in names if names.count(nm) > 1})} name the same model twice")
    _check_channels(channels, models)  # before anything is written
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = frequency_table(models, n)
    write_text(out / "frequencies.json", table.to_json())
    write_text(out / "frequencies.md", table.to_markdown() + "\n")
    files = [str(out / "frequencies.json"), str(out / "frequencies.md")]
    files.append(_save(eigen_plot(models, n_error=n, max_freq=2.0 * table.exact[-1]), out / "eigenvalues.png"))
    for u, y in channels:
        files.append(_save(bode_compare(models, u, y), out / f"bode_{u}_{y}.png"))
    if families:
        study = convergence_study(p, families, n=min(3, n))
        write_json(out / "convergence.json", study.to_dict(), indent=2)
        files += [str(out / "convergence.json"), _save(convergence_plot(study), out / "convergence.png")]
    if args.json:
        print(json.dumps({"frequencies": table.to_dict(), "files": files}, indent=2))
    else:
        print(f"natural frequencies [rad/s], hub free, EI={p.EI:g} rho={p.rho:g} L={p.L:g} Im={p.Im:g} m={p.m:g}")
        print(table)
        print("wrote " + ", ".join(files))
    return 0
