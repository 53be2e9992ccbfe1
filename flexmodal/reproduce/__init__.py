"""The paper reproduction (docs/reproduction.md): Figures 3–7 and Table 2 of Pei et al. (2021) on
full and reduced models, side by side with the paper.

``run``: the runs and tables; ``figures``: the figures; ``report``: report.md.
"""

from flexmodal.reproduce.runs import CONTROLLERS, PAPER_TABLE2, PAPER_TABLE3, faster_check, run, scenario, table2_rows

__all__ = ["PAPER_TABLE2", "PAPER_TABLE3", "CONTROLLERS", "scenario", "run", "table2_rows", "faster_check"]
