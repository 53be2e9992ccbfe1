r"""The Lyapunov analysis of the boundary PD law (docs/lyapunov.md).

Pei et al. (2021), Section 3.2 and Appendix A, prove exponential stability of the closed loop
(docs/model.md; boundary law tau = -kp e - kd e_t, M = -k u_alpha + m l_xxxt(L), u_alpha =
l_t(L) - l_xxx(L), docs/controllers.md eq. (C1)) with the functional (paper eq. (16)-(17),
docs/lyapunov.md eq. (L1))

.. math::

    H = W_1 + W_2 + W_\alpha, \qquad
    W_1 = \tfrac12\!\int_0^L\!\rho l_t^2\,dx + \tfrac12 EI\!\int_0^L\! y_{xx}^2\,dx, \qquad
    W_2 = \tfrac12 I_m e_t^2 + \tfrac12 k_p e^2 + \tfrac12 m u_\alpha^2, \\
    W_\alpha = \alpha\rho\!\int_0^L\! x\, l_t\, l_{ex}\,dx + \alpha I_m e\, e_t .

If :math:`\alpha_1 < 1` then :math:`\alpha_2 (W_1+W_2) \le H \le \alpha_3 (W_1+W_2)` with
:math:`\alpha_{2,3} = 1 \mp \alpha_1` (eq. (18)-(21), (L4)), and if every

.. math::

    \varepsilon_1, \dots, \varepsilon_5 > 0, \qquad \eta_2 > \eta_1

holds (eq. (32), (34), (L5)-(L6)) then :math:`\dot H \le -\lambda_0 (W_1+W_2) \le -\lambda H` with

.. math::

    \lambda_0 = \min\!\Big(2\varepsilon_1, 2\varepsilon_2, \frac{2\varepsilon_3}{I_m},
    \frac{2\varepsilon_4}{k_p}, \frac{2\varepsilon_5}{m}\Big), \qquad
    \lambda = \frac{\lambda_0}{\alpha_3} \;[1/s]   \qquad\text{(eq. (33), (L7))}.

Two variants of the coefficients are implemented side by side (docs/lyapunov.md §2):
``"paper"``, exactly as printed (eq. (19), (32), (34)), including the two terms without a
derivation (error E2) and the printed alpha1 entry (E3); ``"corrected"``, weighted Young
inequalities with delta1 [1/m^2] and delta2 [-], E2 dropped, alpha1 recomputed.

Modules:

- :mod:`~flexmodal.lyapunov.algebra` — the coefficient algebra of both variants (docs/lyapunov.md
  §2–§3);
- :mod:`~flexmodal.lyapunov.conditions` — :class:`ConditionReport`, :func:`conditions`,
  :func:`compare_table` (§2–§3);
- :mod:`~flexmodal.lyapunov.alpha` — :func:`feasible_alpha` (§4);
- :mod:`~flexmodal.lyapunov.optimize` — the casadi program :func:`best_decay` (§4, eq. (L8));
- :mod:`~flexmodal.lyapunov.functional` — :func:`functional` and :func:`energy_balance` along a
  run (§9);
- :mod:`~flexmodal.lyapunov.verify` — :func:`verify_decay` and :func:`p_term_drift` (§9);
- :mod:`~flexmodal.lyapunov.region` — the gain-region figure :func:`region_plot` (§8).
"""

from flexmodal.lyapunov.algebra import ALPHA1_MARGIN, CHECKS, FREE, VARIANTS
from flexmodal.lyapunov.alpha import FeasibleAlpha, feasible_alpha
from flexmodal.lyapunov.conditions import ConditionReport, compare_table, conditions
from flexmodal.lyapunov.functional import EnergyBalance, Functional, energy_balance, functional
from flexmodal.lyapunov.optimize import DecayOptimum, best_decay, default_bounds
from flexmodal.lyapunov.region import region_plot
from flexmodal.lyapunov.verify import DECAY_FLOOR, DecayCheck, PTermDrift, p_term_drift, verify_decay

__all__ = [
    "ALPHA1_MARGIN",
    "CHECKS",
    "DECAY_FLOOR",
    "FREE",
    "VARIANTS",
    "ConditionReport",
    "DecayCheck",
    "DecayOptimum",
    "EnergyBalance",
    "FeasibleAlpha",
    "Functional",
    "PTermDrift",
    "best_decay",
    "compare_table",
    "conditions",
    "default_bounds",
    "energy_balance",
    "feasible_alpha",
    "functional",
    "p_term_drift",
    "region_plot",
    "verify_decay",
]
