"""Spillover studies (docs/spillover.md): designs on reduced models closed on full models, the
boundary laws on every model, and the closed-loop decay rate against discretization.

``study``: the computations; ``figures``: their figures; ``report``: the whole study written to a folder.
"""

from flexmodal.spillover.analysis import (
    BOUNDARY_LAWS,
    STABILITY_TOL,
    SpilloverStudy,
    boundary_law_table,
    clear_model_cache,
    decay_table,
    gain_sweep,
    residual_couplings,
    study,
)
from flexmodal.spillover.report import run_study

__all__ = [
    "BOUNDARY_LAWS",
    "STABILITY_TOL",
    "SpilloverStudy",
    "boundary_law_table",
    "clear_model_cache",
    "decay_table",
    "gain_sweep",
    "residual_couplings",
    "run_study",
    "study",
]
