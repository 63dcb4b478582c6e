"""The indirect method: Pontryagin's minimum principle, shooting, warm start from a direct solve.

:mod:`.pmp` builds the extremal flow from an OptimalControlProblem by AD; :mod:`.shooting`
integrates it with its variational equations (:mod:`.flows`: order-12 Gragg–Bulirsch–Stoer
extrapolation at fixed steps by default, CVODES for comparison) and solves the shooting equations by Newton;
:mod:`.warmstart` turns a direct solution's NLP multipliers into costates; :mod:`.method` ties
them into ``solve_indirect(config) -> Result``. See docs/indirect.md.
"""

from .method import solve_indirect
from .pmp import PMPRefused, PMPSystem, pmp_system

__all__ = ["PMPRefused", "PMPSystem", "pmp_system", "solve_indirect"]
