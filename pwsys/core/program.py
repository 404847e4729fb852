"""Numeric expressions as data: a small tree that pickles and evaluates with numpy.

A model's expressions that are not rows or quadratic forms (a smoothed
friction law in a non-linear mode, an output such as ``abs(v)``) travel with
the numeric model to sweep workers, so they cannot be closures. A
:class:`Program` holds the expression as nested tuples of whitelisted
operations and variable indices; on first use it builds a closure over numpy
(kept per process, never pickled). Nothing is evaluated as code.

Node forms: ``("c", value)``, ``("v", index)``, and ``(op, *children)`` with
``op`` one of :data:`OPS` (arithmetic, comparisons, logic, ``min``/``max``) or
:data:`FUNCTIONS` (numpy functions of their arguments).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Tree = tuple[Any, ...]

FUNCTIONS: dict[str, Callable[..., Any]] = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos,
    "atan": np.arctan, "atan2": np.arctan2, "sinh": np.sinh, "cosh": np.cosh,
    "tanh": np.tanh, "exp": np.exp, "log": np.log, "abs": np.abs, "sign": np.sign,
    "sqrt": np.sqrt, "not": np.logical_not,
}
_FOLDS: dict[str, Callable[[Any, Any], Any]] = {
    "min": np.minimum, "max": np.maximum, "and": np.logical_and, "or": np.logical_or,
}
_RELATIONS: dict[str, Callable[[Any, Any], Any]] = {
    "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
}
OPS = frozenset({"c", "v", "add", "mul", "pow"}) | frozenset(_FOLDS) | frozenset(_RELATIONS)


class Program:
    """A numeric expression ``f(env)`` of variables ``env[i]`` (picklable).

    ``env`` is indexable: a 1-D vector or a list of numbers, or an array whose first axis
    runs over the variables (then ``f`` is vectorised over the remaining axes).
    """

    __slots__ = ("tree", "_fn", "_vars")

    def __init__(self, tree: Tree):
        _check(tree)
        self.tree = tree
        self._fn: Callable[[Any], Any] | None = None
        self._vars: frozenset[int] | None = None

    def __call__(self, env: Any) -> Any:
        fn = self._fn
        if fn is None:
            fn = self._fn = _build(self.tree)
        return fn(env)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Program, (self.tree,))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Program) and other.tree == self.tree

    def __hash__(self) -> int:
        return hash(self.tree)

    def __repr__(self) -> str:
        return f"Program({self.tree!r})"

    def folded(self, env: Any, keep: frozenset[int]) -> Program:
        """This expression with every subexpression that reads no variable in ``keep``
        replaced by its value at ``env`` (a list of numbers). The rest keeps its
        operations in their order, so for any ``env`` that agrees with this one outside
        ``keep`` the value is the same to the bit, with fewer operations."""
        return Program(_fold_tree(self.tree, env, keep)[0])

    @property
    def variables(self) -> frozenset[int]:
        """Indices of the variables the expression reads."""
        if self._vars is None:
            out: set[int] = set()
            stack = [self.tree]
            while stack:
                node = stack.pop()
                if node[0] == "v":
                    out.add(node[1])
                elif node[0] != "c":
                    stack.extend(node[1:])
            self._vars = frozenset(out)
        return self._vars


def _fold_tree(node: Tree, env: Any, keep: frozenset[int]) -> tuple[Tree, bool]:
    """``node`` folded (see :meth:`Program.folded`) and whether it reads ``keep``."""
    op = node[0]
    if op == "c":
        return node, False
    if op == "v":
        return node, node[1] in keep
    parts = [_fold_tree(a, env, keep) for a in node[1:]]
    if any(reads for _, reads in parts):
        return (op, *(a for a, _ in parts)), True
    value = _build(node)(env)  # the node's own operations, as a run would do them
    return ("c", bool(value) if isinstance(value, bool | np.bool_) else float(value)), False


def _check(tree: Tree) -> None:
    stack = [tree]
    while stack:
        node = stack.pop()
        if not isinstance(node, tuple) or not node:
            raise ValueError(f"not a program node: {node!r}")
        op = node[0]
        if op == "c":
            if len(node) != 2 or not isinstance(node[1], float | int | bool):
                raise ValueError(f"bad constant node {node!r}")
        elif op == "v":
            if len(node) != 2 or not isinstance(node[1], int):
                raise ValueError(f"bad variable node {node!r}")
        elif op in OPS or op in FUNCTIONS:
            stack.extend(node[1:])
        else:
            raise ValueError(f"unknown operation '{op}'")


def _build(node: Tree) -> Callable[[Any], Any]:  # noqa: C901 - one case per node kind
    op = node[0]
    if op == "c":
        # (an integer as a float: the same value in every operation, and no integer power
        # of integers, which numpy refuses for negative exponents, when ``v`` holds floats)
        c = node[1] if isinstance(node[1], bool) else float(node[1])
        return lambda v: c
    if op == "v":
        i = node[1]
        return lambda v: v[i]
    args = [_build(a) for a in node[1:]]
    if op in ("add", "mul"):
        add = op == "add"
        if len(args) == 2:
            a, b = args
            return (lambda v: a(v) + b(v)) if add else (lambda v: a(v) * b(v))
        if len(args) == 3:
            a, b, d = args
            return (lambda v: a(v) + b(v) + d(v)) if add else (lambda v: a(v) * b(v) * d(v))
        return (lambda v: _fold(args, v, _plus)) if add else (lambda v: _fold(args, v, _times))
    if op == "pow":
        b, x = args
        return lambda v: np.power(b(v), x(v))
    if op in _FOLDS:
        fold = _FOLDS[op]
        return lambda v: _fold(args, v, fold)
    if op in _RELATIONS:
        rel = _RELATIONS[op]
        a, b = args
        return lambda v: rel(a(v), b(v))
    fn = FUNCTIONS[op]
    if len(args) == 1:
        (a,) = args
        return lambda v: fn(a(v))
    return lambda v: fn(*(a(v) for a in args))


def _plus(a: Any, b: Any) -> Any:
    return a + b


def _times(a: Any, b: Any) -> Any:
    return a * b


def _fold(args: list[Callable[[Any], Any]], v: Any, op: Callable[[Any, Any], Any]) -> Any:
    acc = args[0](v)
    for a in args[1:]:
        acc = op(acc, a(v))
    return acc


class Bound:
    """``[z, p]`` indexed as one vector without concatenating them (``p``: parameters)."""

    __slots__ = ("z", "p", "N")

    def __init__(self, z: Any, p: np.ndarray, N: int):
        self.z, self.p, self.N = z, p, N

    def __getitem__(self, i: int) -> Any:
        return self.z[i] if i < self.N else self.p[i - self.N]
