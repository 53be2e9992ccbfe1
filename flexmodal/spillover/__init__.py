"""Spillover studies (docs/spillover.md): designs on reduced models closed on full models, the
boundary laws on every model, and the closed-loop decay rate against discretization.

``study``: the computations; ``figures``: their figures; ``report``: the whole study written to a folder.
"""

from flexmodal.spillover.report import run_study
from flexmodal.spillover.analysis import (BOUNDARY_LAWS, STABILITY_TOL, SpilloverStudy, boundary_law_table, decay_table,
                                       clear_model_cache, gain_sweep, residual_couplings, study)

__all__ = ["study", "SpilloverStudy", "residual_couplings", "boundary_law_table", "decay_table",
           "BOUNDARY_LAWS", "STABILITY_TOL", "gain_sweep", "clear_model_cache", "run_study"]
