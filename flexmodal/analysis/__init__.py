"""Analyses that run on any flexmodal model: eigenstructure, zeros, frequency responses, convergence,
closed-loop eigenvalues.

See docs/reductions.md §4.
"""

from flexmodal.analysis.linearize import closed_loop_matrix, closed_loop_poles, max_real, slowest_decay
from flexmodal.analysis.modal import (
    ConvergenceStudy,
    FrequencyTable,
    bode_compare,
    convergence_plot,
    convergence_study,
    eigen_plot,
    exact_tip_zeros,
    frequency_response,
    frequency_table,
    model_size,
    poles_zeros,
    transmission_zeros,
)

__all__ = [
    "ConvergenceStudy",
    "FrequencyTable",
    "bode_compare",
    "closed_loop_matrix",
    "closed_loop_poles",
    "convergence_plot",
    "convergence_study",
    "eigen_plot",
    "exact_tip_zeros",
    "frequency_response",
    "frequency_table",
    "max_real",
    "model_size",
    "poles_zeros",
    "slowest_decay",
    "transmission_zeros",
]
