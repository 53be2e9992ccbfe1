"""Table 2 audit: which reading of the paper's unknowns reproduces its numbers and claims.

A thin wrapper over :func:`flexmodal.reproduce.audit_report.run_audit` (docs/reproduction.md §5);
the command-line equivalent is ``flexmodal reproduce --audit [--quick] [--t-final T] --out DIR``.
Raises :class:`flexmodal.reproduce.audit_report.AuditFailed` when no reading can be reported (every
evaluation of the search failed, or a confirmation run did).

    python studies/table2_audit.py --out results/audit            # the full search (about 10 min)
    python studies/table2_audit.py --quick --out /tmp/audit       # a small search (under a minute)
"""

from __future__ import annotations

import argparse

from flexmodal.reproduce.audit_report import run_audit


def main(out="results/audit", quick=False, workers=2, settings=None, t_final=None):
    """Run the audit; returns its summary (see run_audit)."""
    return run_audit(out, quick=quick, workers=workers, settings=settings, t_final=t_final)


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/audit")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--t-final", dest="t_final", type=float, default=None, help="run length [s] (default 20; 8 quick)")
    a = ap.parse_args()
    s = main(a.out, a.quick, a.workers, t_final=a.t_final)
    print(
        f"best reading d = {s['best']['distance']:.3f} ({s['best']['reading']}); step reading d = "
        f"{s['step']['distance']:.3f}"
    )
