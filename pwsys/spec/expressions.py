"""Safe expressions: text -> Python ``ast`` (whitelisted) -> sympy.

Nothing from a model file is ever evaluated as code. The text is parsed with
:func:`ast.parse`, every node is checked against a whitelist, and the tree is
translated into sympy objects by hand. Size, depth and exponent limits keep
hostile input (``10**10**10``, 10 000 nested brackets) bounded in time and
memory.

:func:`numeric` turns a sympy expression into a :class:`~pwsys.core.program.Program`,
a tree of whitelisted operations that evaluates with numpy (and pickles), so
evaluation never goes through ``eval``.
"""

from __future__ import annotations

import ast
import difflib
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import sympy as sp

from ..core.program import Program

MAX_TEXT = 4000
MAX_NODES = 2000
MAX_DEPTH = 60
MAX_EXPONENT = 64

FUNCTIONS: dict[str, Any] = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan,
    "asin": sp.asin, "acos": sp.acos, "atan": sp.atan, "atan2": sp.atan2,
    "sinh": sp.sinh, "cosh": sp.cosh, "tanh": sp.tanh,
    "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt,
    "abs": sp.Abs, "sign": sp.sign, "min": sp.Min, "max": sp.Max,
}
CONSTANTS: dict[str, Any] = {"pi": sp.pi}
RESERVED = frozenset(FUNCTIONS) | frozenset(CONSTANTS) | {"t"}

_ARITY = {"atan2": 2, "min": None, "max": None}


class ExpressionError(ValueError):
    """An expression is malformed; ``str(exc)`` says what is wrong."""


@dataclass(frozen=True)
class Expr:
    """A parsed expression and where it came from."""

    text: str
    value: Any  # sympy expression or sympy boolean
    line: int | None


def symbol(name: str) -> sp.Symbol:
    """The sympy symbol used for a model name (all names are real)."""
    return sp.Symbol(name, real=True)


def parse(text: Any, names: Iterable[str], *, boolean: bool = False,
          allow_t: bool = False) -> Any:
    """Parse ``text`` into a sympy expression.

    Parameters
    ----------
    text : str or number
        The expression; YAML numbers are accepted as constants.
    names : iterable of str
        The names the expression may use.
    boolean : bool
        Parse a condition: comparisons joined by ``and``/``or``/``not``.
    allow_t : bool
        Allow the time ``t`` (inputs only).

    Raises
    ------
    ExpressionError
        If the text is not a whitelisted expression over ``names``.
    """
    if isinstance(text, bool):
        raise ExpressionError(f"expected an expression, got the boolean {text!r}")
    if isinstance(text, sp.Basic):  # generated (composed elements), from parsed parts
        unknown = sorted(s.name for s in text.free_symbols
                         if s.name not in set(names) and not (allow_t and s.name == "t"))
        if unknown:
            raise ExpressionError(f"unknown name '{unknown[0]}' in '{_short(str(text))}'")
        return text
    if isinstance(text, (int, float)):
        return _number(text)
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression, got {type(text).__name__}")
    src = text.strip()
    if not src:
        raise ExpressionError("empty expression")
    if len(src) > MAX_TEXT:
        raise ExpressionError(f"expression is longer than {MAX_TEXT} characters")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"invalid expression '{_short(src)}': {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError(f"expression '{_short(src)}' is nested too deeply") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise ExpressionError(f"expression has {count} parts (limit {MAX_NODES})")
    allowed = set(names) | ({"t"} if allow_t else set())
    builder = _Builder(allowed, src)
    try:
        result = builder.build(tree.body, 0, boolean)
    except ExpressionError:
        raise
    except (ArithmeticError, ValueError, TypeError, RecursionError) as exc:
        # sympy's own arithmetic on constants (e.g. -0.0 / -0.0) must not escape.
        raise ExpressionError(f"cannot evaluate '{_short(src)}': "
                              f"{type(exc).__name__} {exc}".rstrip()) from None
    if result.has(sp.I, sp.zoo, sp.oo, -sp.oo, sp.nan):
        raise ExpressionError(f"'{_short(src)}' is not a finite real number "
                              f"(it evaluates to {result})")
    return result


def _short(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def _number(value: int | float) -> Any:
    if isinstance(value, int):
        if abs(value) > 10**30:
            raise ExpressionError("integer constant is too large")
        return sp.Integer(value)
    if not math.isfinite(value):
        raise ExpressionError(f"constant {value} is not finite")
    return sp.Float(value)


class _Builder:
    _CMP = {ast.Lt: sp.Lt, ast.LtE: sp.Le, ast.Gt: sp.Gt, ast.GtE: sp.Ge}

    def __init__(self, allowed: set[str], src: str):
        self.allowed = allowed
        self.src = src

    def fail(self, node: ast.AST, what: str) -> ExpressionError:
        seg = ast.get_source_segment(self.src, node) or self.src
        return ExpressionError(f"{what}: '{_short(seg)}'")

    def build(self, node: ast.AST, depth: int, boolean: bool) -> Any:
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression is nested deeper than {MAX_DEPTH} levels")
        if boolean:
            return self._bool(node, depth)
        return self._arith(node, depth)

    def _bool(self, node: ast.AST, depth: int) -> Any:
        if isinstance(node, ast.BoolOp):
            parts = [self.build(v, depth + 1, True) for v in node.values]
            return sp.And(*parts) if isinstance(node.op, ast.And) else sp.Or(*parts)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return sp.Not(self.build(node.operand, depth + 1, True))
        if isinstance(node, ast.Compare):
            terms = [self._arith(node.left, depth + 1)]
            rels = []
            for op, right in zip(node.ops, node.comparators, strict=True):
                rel = self._CMP.get(type(op))
                if rel is None:
                    raise self.fail(node, "only <, <=, > and >= may compare reals "
                                          "(== and != never hold reliably at an event)")
                terms.append(self._arith(right, depth + 1))
                rels.append(rel(terms[-2], terms[-1], evaluate=False))
            return sp.And(*rels) if len(rels) > 1 else rels[0]
        raise self.fail(node, "a condition must be a comparison such as 'x >= 0', "
                              "optionally joined with and/or/not")

    def _arith(self, node: ast.AST, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression is nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise self.fail(node, "only numeric constants are allowed")
            return _number(node.value)
        if isinstance(node, ast.Name):
            name = node.id
            if name in CONSTANTS:
                return CONSTANTS[name]
            if name in FUNCTIONS:
                raise self.fail(node, f"'{name}' is a function; call it as {name}(...)")
            if name == "t" and "t" not in self.allowed:
                raise self.fail(node, "time 't' may appear only in inputs")
            if name not in self.allowed:
                close = difflib.get_close_matches(name, sorted(self.allowed), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                if name.lower() in ("nan", "inf", "infinity"):
                    hint = " (not a finite number)"
                raise self.fail(node, f"undefined symbol '{name}'{hint}")
            return symbol(name)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            arg = self._arith(node.operand, depth + 1)
            return -arg if isinstance(node.op, ast.USub) else arg
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult,
                                                                ast.Div)):
            return self._chain(node, depth)
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            left = self._arith(node.left, depth + 1)
            right = self._arith(node.right, depth + 1)
            return self._pow(node, left, right)
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise self.fail(node, "unknown function (allowed: "
                                      + ", ".join(sorted(FUNCTIONS)) + ")")
            if node.keywords:
                raise self.fail(node, "keyword arguments are not allowed")
            name = node.func.id
            args = [self._arith(a, depth + 1) for a in node.args]
            arity = _ARITY.get(name, 1)
            if (arity is not None and len(args) != arity) or (arity is None and len(args) < 2):
                raise self.fail(node, f"{name}() takes {arity or 'at least 2'} argument(s)")
            return FUNCTIONS[name](*args)
        if isinstance(node, (ast.Attribute, ast.Subscript)):
            raise self.fail(node, "attribute access and indexing are not allowed")
        if isinstance(node, (ast.Compare, ast.BoolOp)):
            raise self.fail(node, "a comparison is not allowed here")
        raise self.fail(node, f"'{type(node).__name__}' is not allowed in an expression")

    def _chain(self, node: ast.BinOp, depth: int) -> Any:
        """``a + b - c + ...`` or ``a * b / c * ...``: one nesting level however long (the
        syntax tree nests a chain to the left, one level per operator)."""
        additive = isinstance(node.op, (ast.Add, ast.Sub))
        ops = (ast.Add, ast.Sub) if additive else (ast.Mult, ast.Div)
        links = []
        while isinstance(node, ast.BinOp) and isinstance(node.op, ops):
            links.append(node)
            node = node.left
        acc = self._arith(node, depth + 1)
        for link in reversed(links):
            right = self._arith(link.right, depth + 1)
            if isinstance(link.op, ast.Add):
                acc = acc + right
            elif isinstance(link.op, ast.Sub):
                acc = acc - right
            elif isinstance(link.op, ast.Mult):
                acc = acc * right
            else:
                if right == 0 or right.is_zero:
                    raise self.fail(link, "division by zero")
                acc = acc / right
        return acc

    def _pow(self, node: ast.AST, base: Any, expo: Any) -> Any:
        if expo.is_Number:
            if abs(float(expo)) > MAX_EXPONENT:
                raise self.fail(node, f"exponent larger than {MAX_EXPONENT}")
            if base.is_Number:
                try:
                    value = float(base) ** float(expo)
                except (OverflowError, ZeroDivisionError, ValueError):
                    raise self.fail(node, "power is not a finite real number") from None
                if isinstance(value, complex) or not math.isfinite(value):
                    raise self.fail(node, "power is not a finite real number")
                if base.is_Integer and expo.is_Integer and expo >= 0:
                    return sp.Integer(int(base) ** int(expo))
                return sp.Float(value)
        return sp.Pow(base, expo)


# ---------------------------------------------------------------- numerics

_FUNCTION_NAMES: dict[Any, str] = {
    sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos",
    sp.atan: "atan", sp.atan2: "atan2", sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh",
    sp.exp: "exp", sp.log: "log", sp.Abs: "abs", sp.sign: "sign",
}
_RELATION_NAMES = {sp.StrictLessThan: "<", sp.LessThan: "<=", sp.StrictGreaterThan: ">",
                   sp.GreaterThan: ">="}


def numeric(expr: Any, order: dict[sp.Symbol, int]) -> Program:
    """A sympy expression as a :class:`~pwsys.core.program.Program` ``f(values)``.

    ``values`` is indexed by ``order[symbol]``; it may be a 1-D vector, or an
    array whose first axis runs over the symbols (then ``f`` is vectorised
    over the remaining axes). Booleans and comparisons are supported.
    """
    return Program(_tree(expr, order))


def _tree(e: Any, order: dict[sp.Symbol, int]) -> tuple:  # noqa: C901 - one case per node
    if e is sp.true or e is True:
        return ("c", True)
    if e is sp.false or e is False:
        return ("c", False)
    if e.is_Number or e.is_NumberSymbol:
        return ("c", float(e))
    if e.is_Symbol:
        if e not in order:
            raise KeyError(f"symbol {e} has no value")
        return ("v", order[e])
    if e.is_Add or e.is_Mul:
        # Left to right as sympy orders the terms (a numeric coefficient first).
        return ("add" if e.is_Add else "mul", *(_tree(a, order) for a in e.args))
    args = tuple(_tree(a, order) for a in e.args)
    if e.is_Pow:
        if e.exp == sp.Rational(1, 2):
            return ("sqrt", args[0])
        return ("pow", *args)
    if isinstance(e, sp.Min | sp.Max):
        return ("min" if isinstance(e, sp.Min) else "max", *args)
    if isinstance(e, sp.And | sp.Or):
        return ("and" if isinstance(e, sp.And) else "or", *args)
    if isinstance(e, sp.Not):
        return ("not", *args)
    for cls, name in _RELATION_NAMES.items():
        if isinstance(e, cls):
            return (name, *args)
    name = _FUNCTION_NAMES.get(e.func)
    if name is None:
        raise ExpressionError(f"cannot evaluate '{e}' numerically")
    return (name, *args)
