"""The paper reproduction (docs/reproduction.md): Figures 3–7 and Table 2 of Pei et al. (2021) on
full and reduced models, side by side with the paper.

``run``: the runs and tables; ``scenario``: what they run (a :class:`Scenario`); ``figures``: the
figures; ``report``: report.md, rendered from the scenario and the runs.
"""

from flexmodal.reproduce.runs import (
    CONTROLLERS,
    DEFAULT_REFERENCE,
    PAPER_TABLE2,
    PAPER_TABLE3,
    ModelRun,
    RunJob,
    Scenario,
    faster_check,
    run,
    scenario,
    table2_rows,
)

__all__ = [
    "CONTROLLERS",
    "DEFAULT_REFERENCE",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "ModelRun",
    "RunJob",
    "Scenario",
    "faster_check",
    "run",
    "scenario",
    "table2_rows",
]
