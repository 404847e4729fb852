"""Symbolic expansion that costs what the model's structure costs, not what its numbers do.

``sympy.expand`` of ``(k + 1)**32768`` or of a chain of definitions that each
square the previous one takes minutes. pwsys only needs the expansion in the
states and inputs (rows of a matrix, a quadratic form), so the parts of an
expression free of them are shielded -- replaced by placeholders while
expanding, put back afterwards, never expanded -- and the polynomial degree in
the states is bounded from the expression tree before anything is expanded.
"""

from __future__ import annotations

import math
from typing import Any

import sympy as sp

MAX_DEGREE = 8  # an expression of higher degree in the states is not expanded


def degree(e: Any, variables: set[sp.Symbol], _memo: dict | None = None) -> float:
    """An upper bound of the polynomial degree of ``e`` in ``variables`` (``inf`` if it is
    not a polynomial in them), from the expression tree: no expansion."""
    memo = {} if _memo is None else _memo
    got = memo.get(e)
    if got is not None:
        return got
    if not (e.free_symbols & variables):
        out = 0.0
    elif e in variables:
        out = 1.0
    elif isinstance(e, sp.Add):
        out = max(degree(a, variables, memo) for a in e.args)
    elif isinstance(e, sp.Mul):
        out = sum(degree(a, variables, memo) for a in e.args)
    elif isinstance(e, sp.Pow) and e.exp.is_Integer and e.exp >= 0:
        out = degree(e.base, variables, memo) * int(e.exp)
    else:
        out = math.inf
    memo[e] = out
    return out


def expand_in(e: Any, variables: set[sp.Symbol], max_degree: float = MAX_DEGREE) -> Any:
    """``e`` expanded in ``variables`` only: every sub-expression free of them is kept
    whole (a coefficient, evaluated numerically later).

    Raises
    ------
    ValueError
        If the degree in ``variables`` may exceed ``max_degree``.
    """
    d = degree(e, variables)
    if d > max_degree:
        raise ValueError(f"degree {'unbounded' if math.isinf(d) else int(d)} in the states")
    shields: dict[sp.Symbol, Any] = {}
    return sp.expand(_shield(e, variables, shields)).xreplace(shields)


def _shield(e: Any, variables: set[sp.Symbol], shields: dict[sp.Symbol, Any]) -> Any:
    if not (e.free_symbols & variables):
        if e.is_Atom:
            return e
        d = sp.Dummy("c")
        shields[d] = e
        return d
    if e.is_Atom:
        return e
    return e.func(*[_shield(a, variables, shields) for a in e.args])
