"""The Lyapunov analysis of the boundary PD law (docs/lyapunov.md): the gain conditions ε1–ε5 as
printed and corrected, the feasible α, the casadi decay optimum, the functional along runs and the
certificate check, and the gain-region figure."""

from flexmodal.lyapunov.core import *  # noqa: F401,F403
from flexmodal.lyapunov.core import __all__  # noqa: F401
