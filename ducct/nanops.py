"""NaN-propagating scalar min / max for numba-compiled loops (planner passes, simulator).

``tmin`` / ``tmax`` have torch.minimum / np.minimum semantics: NaN in either argument
gives NaN (Python's min / max would drop it), so a compiled pass reproduces the array ops
on non-finite input too. A leaf module (numba only), so the simulator can use it without
importing the planner.
"""

from numba import njit


@njit(inline="always")
def tmin(a, b):  # pragma: no cover - compiled
    return a if (a < b or a != a) else b


@njit(inline="always")
def tmax(a, b):  # pragma: no cover - compiled
    return a if (a > b or a != a) else b
