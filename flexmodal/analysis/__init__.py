"""Analyses that run on any flexmodal model: eigenstructure, zeros, frequency responses, convergence,
closed-loop eigenvalues, delay margins and sampled-loop poles.

See docs/reductions.md §4 and docs/spillover.md §9-§10 (delay and sampling on the ODE models and the PDE).
"""

from flexmodal.analysis.delay import DelayMargin, delay_margin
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
from flexmodal.analysis.sampled import SampledPoles, max_sample_time, sampled_poles
from flexmodal.analysis.sampled_limit import ConvergedSampleTime, converged_sample_time

__all__ = [
    "ConvergedSampleTime",
    "ConvergenceStudy",
    "DelayMargin",
    "FrequencyTable",
    "SampledPoles",
    "bode_compare",
    "closed_loop_matrix",
    "closed_loop_poles",
    "converged_sample_time",
    "convergence_plot",
    "convergence_study",
    "delay_margin",
    "eigen_plot",
    "exact_tip_zeros",
    "frequency_response",
    "frequency_table",
    "max_real",
    "max_sample_time",
    "model_size",
    "poles_zeros",
    "sampled_poles",
    "slowest_decay",
    "transmission_zeros",
]
