r"""Convergence of closed-loop eigenvalues against the PDE's (docs/reductions.md §7).

For a law and a family of models (``"fd:{n}"``, ``"fem:{n}"``, ``"galerkin:{n}"``, ...), the n
lowest closed-loop eigenvalues of the PDE (:meth:`flexmodal.pde.transcendental.PDEModel.closed_loop_poles`,
docs/model.md eq. (P3)) are the reference; each is matched to the nearest eigenvalue of the model's
closed loop, and the relative error :math:`|\lambda_N - \lambda_{\rm pde}|/|\lambda_{\rm pde}|` is
tabulated against the model size N. The law's hidden modes (eigenvalues of every closed loop
exactly, :meth:`~flexmodal.controllers.linear.LinearizedLaw.minimal`) are left out of the n.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure

from flexmodal.analysis.linearize import closed_loop_poles
from flexmodal.analysis.orders import observed_order
from flexmodal.controllers.linear import linearize
from flexmodal.params import Manipulator, check_count
from flexmodal.pde.transcendental import pde_model
from flexmodal.specs import build_model

__all__ = ["ClosedLoopConvergence", "closed_loop_convergence", "closed_loop_convergence_plot", "observed_orders"]


def observed_orders(sizes, errors) -> np.ndarray:
    """:func:`~flexmodal.analysis.orders.observed_order` (rows: successive pairs, columns:
    eigenvalues), with an error that is exactly 0 (round-off) raised to the smallest double, so
    that its order is large and finite; callers drop errors below their round-off floor.
    """
    return observed_order(sizes, np.maximum(np.asarray(errors, dtype=float), np.finfo(float).tiny))


@dataclass
class ClosedLoopConvergence:
    """Reference eigenvalues and, per family, sizes and relative errors (levels x eigenvalues)."""

    law: str
    reference: np.ndarray
    families: dict = field(default_factory=dict)  # label -> {"sizes": [...], "errors": (levels, n)}

    def orders(self, label: str) -> np.ndarray:
        f = self.families[label]
        return observed_orders(f["sizes"], f["errors"])

    def to_dict(self) -> dict:
        return {
            "law": self.law,
            "reference": [[z.real, z.imag] for z in self.reference],
            "families": {
                k: {
                    "sizes": list(v["sizes"]),
                    "errors": np.asarray(v["errors"]).tolist(),
                    "orders": self.orders(k).tolist(),
                }
                for k, v in self.families.items()
            },
        }


def _nearest_errors(ref, lam):
    return np.array([np.min(np.abs(lam - z)) / abs(z) for z in ref])


def closed_loop_convergence(
    p: Manipulator, controller, families: dict, n: int = 7, theta_d: float = 0.5, label: str | None = None
) -> ClosedLoopConvergence:
    """Relative errors of the n lowest closed-loop eigenvalues of each family against the PDE's.

    Parameters
    ----------
    families : mapping label -> sizes, the label a spec pattern with ``{n}`` (``"fd:{n}/flux"``)
    """
    n = check_count("n", n, 1)
    _, hidden = linearize(controller, p, theta_d).minimal()
    lam = pde_model(p).closed_loop_poles(controller, n=n + len(hidden), theta_d=theta_d)
    keep = np.array([np.min(np.abs(np.asarray(hidden) - z), initial=np.inf) > 1e-9 * abs(z) for z in lam])
    ref = lam[keep][:n]
    out = ClosedLoopConvergence(label or type(controller).__name__, ref)
    for fam, sizes in families.items():
        errs = [
            _nearest_errors(ref, closed_loop_poles(build_model(fam.format(n=N), p), controller, theta_d)) for N in sizes
        ]
        out.families[fam] = {"sizes": list(sizes), "errors": np.array(errs)}
    return out


def closed_loop_convergence_plot(studies: list, orders: dict | None = None) -> Figure:
    """One panel per law: max (solid) and min (dotted) relative error over the eigenvalues against N.

    ``orders`` maps (law, family) to the observed orders to print in the legend (default: those of
    the last pair of sizes, round-off included).
    """
    fig = Figure(figsize=(5.2 * len(studies), 4.8), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(studies), sharey=True))
    for ax, st in zip(axes, studies, strict=True):
        for k, (fam, f) in enumerate(st.families.items()):
            e = np.asarray(f["errors"])
            o = st.orders(fam)[-1] if orders is None else orders[(st.law, fam)]
            c = f"C{k % 10}"
            rng = f"orders {np.min(o):.2f}…{np.max(o):.2f}" if len(o) else "no order"
            ax.loglog(f["sizes"], e.max(axis=1), "-o", color=c, ms=4, label=f"{fam.replace('{n}', 'N')}: {rng}")
            ax.loglog(f["sizes"], e.min(axis=1), ":", color=c, lw=1)
        ax.set_xlabel("model size N (segments, elements or modes)")
        ax.set_title(st.law)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5)
    axes[0].set_ylabel("|λ_N − λ_pde| / |λ_pde|: max (solid), min (dotted)")
    fig.suptitle(
        f"the {len(studies[0].reference)} lowest closed-loop eigenvalues against the PDE's (Table 1, θd = 0.5)"
    )
    return fig
