"""The closed-loop engine (docs/simulation.md): any model with any law, integrated, as a Result.

``closed_loop``: the closed loop's right-hand side, Jacobian and linear/nonlinear split;
``integrate``: the integrators; ``run``: :func:`simulate`; ``result``: the Result and its files.
"""

from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.integrate import SimulationDiverged
from flexmodal.engine.result import Result, load_result
from flexmodal.engine.run import simulate

__all__ = ["ClosedLoop", "Result", "SimulationDiverged", "load_result", "simulate"]
