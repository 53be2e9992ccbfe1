"""Table 2 audit: which reading of the paper's unknowns reproduces its numbers and claims.

A thin wrapper over :func:`flexmodal.reproduce.audit_report.run_audit` (docs/reproduction.md §5);
the command-line equivalent is ``flexmodal reproduce --audit [--quick] --out DIR``.

    python studies/table2_audit.py --out results/audit            # the full search (about 10 min)
    python studies/table2_audit.py --quick --out /tmp/audit       # a small search (under a minute)
"""

from __future__ import annotations

import argparse

from flexmodal.reproduce.audit_report import run_audit


def main(out="results/audit", quick=False, workers=2, settings=None):
    """Run the audit; returns its summary (see run_audit)."""
    return run_audit(out, quick=quick, workers=workers, settings=settings)


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/audit")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    s = main(a.out, a.quick, a.workers)
    print(f"best reading d = {s['best']['distance']:.3f} ({s['best']['reading']}); step reading d = "
          f"{s['step']['distance']:.3f}")
