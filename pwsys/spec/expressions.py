"""Safe expressions: text -> Python ``ast`` (whitelisted) -> sympy.

Nothing from a model file is ever evaluated as code. The text is parsed with
:func:`ast.parse`, every node is checked against a whitelist, and the tree is
translated into sympy objects by hand. Size, depth and exponent limits keep
hostile input (``10**10**10``, 10 000 nested brackets) bounded in time and
memory.

:func:`numeric` turns a sympy expression back into a plain Python closure over
numpy, again by walking the tree, so evaluation never goes through ``eval``.
"""

from __future__ import annotations

import ast
import difflib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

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
    _BINOPS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)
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
        if isinstance(node, ast.BinOp) and isinstance(node.op, self._BINOPS):
            left = self._arith(node.left, depth + 1)
            right = self._arith(node.right, depth + 1)
            if isinstance(node.op, ast.Add):
                return left + right
            if isinstance(node.op, ast.Sub):
                return left - right
            if isinstance(node.op, ast.Mult):
                return left * right
            if isinstance(node.op, ast.Div):
                if right == 0 or right.is_zero:
                    raise self.fail(node, "division by zero")
                return left / right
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

_NUMPY_FUNCS: dict[Any, Callable[..., Any]] = {
    sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan, sp.asin: np.arcsin,
    sp.acos: np.arccos, sp.atan: np.arctan, sp.atan2: np.arctan2, sp.sinh: np.sinh,
    sp.cosh: np.cosh, sp.tanh: np.tanh, sp.exp: np.exp, sp.log: np.log,
    sp.Abs: np.abs, sp.sign: np.sign,
}


def numeric(expr: Any, order: dict[sp.Symbol, int]) -> Callable[[Any], Any]:
    """Compile a sympy expression into a closure ``f(values)``.

    ``values`` is indexed by ``order[symbol]``; it may be a 1-D vector, or an
    array whose first axis runs over the symbols (then ``f`` is vectorised
    over the remaining axes). Booleans and comparisons are supported.
    """
    return _Numeric(order).compile(expr)


class _Numeric:
    def __init__(self, order: dict[sp.Symbol, int]):
        self.order = order

    def compile(self, e: Any) -> Callable[[Any], Any]:  # noqa: C901 - one case per node type
        if e is sp.true or e is True:
            return lambda v: True
        if e is sp.false or e is False:
            return lambda v: False
        if e.is_Number or e.is_NumberSymbol:
            c = float(e)
            return lambda v: c
        if e.is_Symbol:
            if e not in self.order:
                raise KeyError(f"symbol {e} has no value")
            i = self.order[e]
            return lambda v: v[i]
        if e.is_Add or e.is_Mul:
            return self._sum_or_product(e)
        args = [self.compile(a) for a in e.args]
        if e.is_Pow:
            b, x = args
            if e.exp == sp.Rational(1, 2):
                return lambda v: np.sqrt(b(v))
            return lambda v: np.power(b(v), x(v))
        if isinstance(e, (sp.Min, sp.Max)):
            op = np.minimum if isinstance(e, sp.Min) else np.maximum
            return lambda v: _fold(args, v, op)
        if isinstance(e, sp.And):
            return lambda v: _fold(args, v, np.logical_and)
        if isinstance(e, sp.Or):
            return lambda v: _fold(args, v, np.logical_or)
        if isinstance(e, sp.Not):
            (a,) = args
            return lambda v: np.logical_not(a(v))
        rel = {sp.StrictLessThan: np.less, sp.LessThan: np.less_equal,
               sp.StrictGreaterThan: np.greater, sp.GreaterThan: np.greater_equal}
        for cls, op in rel.items():
            if isinstance(e, cls):
                a, b = args
                return lambda v, op=op: op(a(v), b(v))
        fn = _NUMPY_FUNCS.get(e.func)
        if fn is None:
            raise ExpressionError(f"cannot evaluate '{e}' numerically")
        return lambda v: fn(*(a(v) for a in args))

    def _sum_or_product(self, e: Any) -> Callable[[Any], Any]:
        """A sum or product, folded left to right as ``np.add`` / ``np.multiply`` would.

        Python's ``+`` and ``*`` on numpy scalars and arrays are those ufuncs,
        without their per-call overhead (about 1 us on a scalar, the bulk of an
        instantiation or an output evaluation). A numeric first factor
        (sympy puts it first) and plain symbols are read without a call.
        """
        add = e.is_Add
        args = list(e.args)
        c = None
        if args[0].is_Number or args[0].is_NumberSymbol:
            c = float(args.pop(0))
        if len(args) == 1 and args[0].is_Symbol and args[0] in self.order:
            i = self.order[args[0]]
            if c is None:
                return lambda v: v[i]
            return (lambda v: c + v[i]) if add else (lambda v: c * v[i])
        fns = [self.compile(a) for a in args]
        if c is not None:
            fns.insert(0, lambda v: c)
        if len(fns) == 2:
            a, b = fns
            return (lambda v: a(v) + b(v)) if add else (lambda v: a(v) * b(v))
        if len(fns) == 3:
            a, b, d = fns
            return (lambda v: a(v) + b(v) + d(v)) if add else (lambda v: a(v) * b(v) * d(v))
        return (lambda v: _sum(fns, v)) if add else (lambda v: _product(fns, v))


def _sum(args: list[Callable[[Any], Any]], v: Any) -> Any:
    acc = args[0](v)
    for a in args[1:]:
        acc = acc + a(v)
    return acc


def _product(args: list[Callable[[Any], Any]], v: Any) -> Any:
    acc = args[0](v)
    for a in args[1:]:
        acc = acc * a(v)
    return acc


def _fold(args: list[Callable[[Any], Any]], v: Any, op: Callable[[Any, Any], Any]) -> Any:
    acc = args[0](v)
    for a in args[1:]:
        acc = op(acc, a(v))
    return acc
