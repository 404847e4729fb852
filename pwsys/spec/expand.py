"""Symbolic expansion that costs what the model's structure costs, not what its numbers do.

``sympy.expand`` of ``(k + 1)**32768`` or of a chain of definitions that each
square the previous one takes minutes. pwsys only needs the expansion in the
states and inputs (rows of a matrix, a quadratic form), so the parts of an
expression free of them are shielded -- replaced by placeholders while
expanding, put back afterwards, never expanded -- and the polynomial degree in
the states is bounded from the expression tree before anything is expanded.

An expansion is a pure function of the expression and the variables, and a
model asks for the same one many times (a shared flow, guard or output in every
mode; the linearity check, then the split into rows): the last
:data:`CACHED` are kept.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from typing import Any

import sympy as sp

MAX_DEGREE = 8  # an expression of higher degree in the states is not expanded
CACHED = 1024  # expansions kept (small expressions; a model needs a few dozen)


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
    return _expanded(e, frozenset(variables))


@functools.lru_cache(maxsize=CACHED)
def _expanded(e: Any, variables: frozenset[sp.Symbol]) -> Any:
    shields: dict[sp.Symbol, Any] = {}
    shielded = _shield(e, variables, shields)
    return _expand_polynomial(shielded).xreplace(shields)


def _expand_polynomial(e: Any) -> Any:
    """``sympy.expand(e)``, directly from the polynomial's terms where ``e`` is a polynomial
    in its symbols with rational coefficients (what a shielded flow, guard or output is).

    sympy's expanded form of such a polynomial is its canonical sum of monomials,
    which ``Add``/``Mul`` rebuild from the terms; ``sympy.expand`` gets there through
    several passes over the tree, each rebuilding it. Anything else (a float,
    whose sums could round in another order; a function; a negative power) is
    left to ``sympy.expand``.
    """
    terms = _terms(e)
    if terms is None:
        return sp.expand(e)
    return sp.Add(*[sp.Mul(sp.Rational(c.numerator, c.denominator), *[a**k for a, k in mono])
                    for mono, c in terms.items()])


# A polynomial as {monomial: coefficient}, a monomial a frozenset of (atom, power) pairs.
_Terms = dict[frozenset[tuple[Any, int]], Fraction]
_ONE: frozenset[tuple[Any, int]] = frozenset()


def _terms(e: Any) -> _Terms | None:
    """The terms of ``e`` if it is a polynomial with rational coefficients, else None."""
    if e.is_Rational:
        return {_ONE: Fraction(int(e.p), int(e.q))} if e != 0 else {}
    if e.is_Atom:  # a symbol, a placeholder or a constant such as pi; not a float
        return None if e.is_Number else {frozenset({(e, 1)}): Fraction(1)}
    if e.is_Add or e.is_Mul:
        parts = [_terms(a) for a in e.args]
        if any(p is None for p in parts):
            return None
        out = parts[0]
        for p in parts[1:]:
            out = _plus(out, p) if e.is_Add else _times(out, p)
        return out
    if e.is_Pow and e.exp.is_Integer and e.exp >= 0:
        base = _terms(e.base)
        if base is None:
            return None
        out = {_ONE: Fraction(1)}
        for _ in range(int(e.exp)):
            out = _times(out, base)
        return out
    return None


def _plus(a: _Terms, b: _Terms) -> _Terms:
    out = dict(a)
    for mono, c in b.items():
        s = out.get(mono, 0) + c
        if s:
            out[mono] = s
        else:
            out.pop(mono, None)
    return out


def _times(a: _Terms, b: _Terms) -> _Terms:
    out: _Terms = {}
    for ma, ca in a.items():
        for mb, cb in b.items():
            powers = dict(ma)
            for atom, k in mb:
                powers[atom] = powers.get(atom, 0) + k
            mono = frozenset(powers.items())
            s = out.get(mono, 0) + ca * cb
            if s:
                out[mono] = s
            else:
                out.pop(mono, None)
    return out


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
