"""The modified constitutive relation error: per-mode fields, indicators, cost and gradient."""

from .problem import CostResult, CREProblem, CREResult
from .settings import CRESettings
from .system import ModeSolution, solve_mode

__all__ = ["CREProblem", "CREResult", "CRESettings", "CostResult", "ModeSolution", "solve_mode"]
