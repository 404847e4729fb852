"""ModelSpec -> CompiledModel: symbolic once, numeric many times.

sympy runs here, when a model is loaded: expressions are parsed, definitions
and inputs substituted, flows checked for linearity and split into matrix
entries. What is kept is, for every matrix entry, a small numeric program of
the parameters; :meth:`CompiledModel.pack`, the one packer of numeric models,
only evaluates those (for all of a sweep's points at once), so a sweep never
touches sympy.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import hashlib
import json
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import networkx as nx
import numpy as np
import sympy as sp

from ..core.numeric import (
    AFFINE,
    EITHER,
    FALLING,
    GENERAL,
    QUADRATIC,
    RISING,
    NumericModel,
    Structure,
)
from ..core.program import Program
from ..errors import Diagnostic, ModelError, ParameterError, PwsysError
from .expand import CACHED, MAX_DEGREE, degree, expand_in
from .expressions import RESERVED, ExpressionError, numeric, parse, symbol
from .graph import check_graph
from .model_spec import ModelSpec, Src, TransitionSpec

DIRECTIONS = {"rising": RISING, "falling": FALLING, "either": EITHER}
T = symbol("t")
# Stands for an expression that already failed: anything built on it is skipped
# silently, so one mistake gives one message.
POISON = sp.Symbol("_invalid_", real=True)
BRIEF_MODES = 12  # a composed model with more modes is summarised mode by mode, briefly

Entries = list[tuple[int, int, Callable[[Any], Any]]]


class _Errors:
    """Collects diagnostics so one run reports every problem it can.

    A model-level item (shared flow, output, definition) is checked in every
    mode; its problems are reported once, naming the modes only when they
    do not all share the problem.
    """

    def __init__(self, file: str, n_modes: int):
        self.file = file
        self.n_modes = n_modes
        self.entries: dict[tuple[int | None, str], set[str] | None] = {}

    def add(self, line: int | None, message: str, mode: str | None = None) -> None:
        key = (line, message)
        if key not in self.entries:
            self.entries[key] = set() if mode is not None else None
        modes = self.entries[key]
        if mode is not None and modes is not None:
            modes.add(mode)

    @property
    def items(self) -> list[Diagnostic]:
        out = []
        for (line, message), modes in self.entries.items():
            if modes and len(modes) < self.n_modes:
                names = ", ".join(sorted(modes))
                message += f" (in mode{'s' if len(modes) > 1 else ''} {names})"
            out.append(Diagnostic(self.file, line, message))
        return out

    def raise_if_any(self) -> None:
        if self.entries:
            raise ModelError(self.items)


def _env(P: np.ndarray) -> Any:
    """What the parameter closures read for the columns ``P`` (n_params, K): for one set
    its values as plain floats (the same operations, without numpy's per-call cost on
    arrays of one element), else the table."""
    return P[:, 0].tolist() if P.shape[1] == 1 else P


def _variables(fns: Any) -> frozenset[int]:
    """The parameters (indices) some of the programs ``fns`` read."""
    out: set[int] = set()
    for fn in fns:
        out |= getattr(fn, "variables", frozenset())
    return frozenset(out)


@dataclass
class _Rows:
    """An affine form on the augmented state: entries as closures of parameters."""

    entries: list[tuple[int, Callable[[Any], Any]]]

    @cached_property
    def variables(self) -> frozenset[int]:
        return _variables(fn for _, fn in self.entries)

    def evaluate_batch(self, P: np.ndarray, N: int) -> np.ndarray:
        """Rows for many parameter sets: ``P`` is (n_params, K); returns (K, N)."""
        out = np.zeros((P.shape[1], N))
        env = _env(P)
        row = out[0] if P.shape[1] == 1 else out.T  # (one set: plain item assignments)
        for j, fn in self.entries:
            row[j] = fn(env)
        return out


@dataclass
class _Quad:
    """A quadratic form ``z^T Q z`` on the augmented state (``Q`` symmetric)."""

    entries: list[tuple[int, int, Callable[[Any], Any]]]

    @cached_property
    def variables(self) -> frozenset[int]:
        return _variables(fn for _, _, fn in self.entries)

    def evaluate_batch(self, P: np.ndarray, N: int) -> np.ndarray:
        """Forms for many parameter sets: ``P`` is (n_params, K); returns (K, N, N)."""
        Q = np.zeros((P.shape[1], N, N))
        env = _env(P)
        q = Q[0] if P.shape[1] == 1 else Q.transpose(1, 2, 0)  # (as in _Rows)
        for i, j, fn in self.entries:
            c = fn(env)
            if i == j:
                q[i, i] += c
            else:
                q[i, j] += c / 2
                q[j, i] += c / 2
        return Q


@dataclass
class _Condition:
    """A condition that is a conjunction of affine comparisons ``row @ z >= 0`` (``> 0``)."""

    parts: list[tuple[_Rows, bool]]  # (form, strict)


@dataclass
class _ModeData:
    name: str
    terminal: bool
    flow: list[_Rows]  # one per state
    guards: list[tuple[_Rows, str]]
    rules: list[dict[str, Any]]
    outputs: list[_Rows | Callable[[Any], Any]]
    rhs: list[Callable[[Any], Any]] | None = None  # non-linear parts (non-linear modes)
    jac: list[tuple[int, int, Callable[[Any], Any]]] = field(default_factory=list)
    quads: dict[int, _Quad] = field(default_factory=dict)  # outputs that are quadratic forms


_GROWING = threading.RLock()
_OVERRIDDEN = "overridden"  # a numeric model's cache: the names its numbers were given for


@dataclass
class CompiledModel:
    """A checked model whose parameters are still free: what :func:`pwsys.load` returns.

    :meth:`numeric` fixes the parameters (one set) and :meth:`pack` many sets at
    once; both give the :class:`~pwsys.core.numeric.NumericModel` every engine
    and analysis runs. Every analysis also takes this object itself, with
    parameter overrides as a keyword.
    """

    spec: ModelSpec
    parameter_names: tuple[str, ...]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    mode_names: tuple[str, ...]
    cyclic: tuple[bool, ...]
    _param_exprs: dict[str, Any] = field(repr=False, default_factory=dict)
    _param_order: list[str] = field(repr=False, default_factory=list)
    _omegas: list[Callable[[Any], Any]] = field(repr=False, default_factory=list)
    _inputs: list[_Rows] = field(repr=False, default_factory=list)
    _modes: list[_ModeData] = field(repr=False, default_factory=list)
    _initial_state: list[Callable[[Any], Any]] = field(repr=False, default_factory=list)
    _initial_mode: int = 0
    _param_fns: dict[str, Callable[[Any], Any]] = field(repr=False, default_factory=dict)
    _structure: Structure | None = field(repr=False, default=None)
    # What depends on which parameters (numeric(like=...)'s update plans, the bounds):
    # derived from the compiled forms, made anew when the model grows.
    _plans: dict[Any, Any] = field(repr=False, default_factory=dict)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def smooth(self) -> bool:
        """True if some mode is non-linear (integrated numerically, never compiled)."""
        return any(md.rhs is not None for md in self._modes)

    @property
    def file(self) -> str:
        return self.spec.file

    @property
    def defaults(self) -> dict[str, float]:
        """Default parameter values (expressions evaluated)."""
        return self.parameters()

    def parameters(self, overrides: Mapping[str, float | str] | None = None) -> dict[str, float]:
        """Resolve parameter values with ``overrides`` applied.

        Overrides may be numbers or expressions of other parameters
        (``{"I2": "0.1*I1"}``); parameters defined by expressions follow.

        Raises
        ------
        ParameterError
            Unknown name, bad expression, non-finite value or a declared bound broken.
        """
        exprs = dict(self._param_exprs)
        for name, value in (overrides or {}).items():
            if name not in exprs:
                close = difflib.get_close_matches(name, self.parameter_names, n=1)
                hint = f"did you mean '{close[0]}'? " if close else ""
                raise ParameterError(f"unknown parameter '{name}' ({hint}parameters: "
                                     f"{', '.join(self.parameter_names)})")
            if isinstance(value, float) and not np.isfinite(value):
                raise ParameterError(f"parameter {name} = {value} is not finite")
            try:
                exprs[name] = parse(value, self.parameter_names)
            except ExpressionError as exc:
                raise ParameterError(f"parameter {name}: {exc}") from None
        order = _parameter_order(exprs) if overrides else self._param_order
        if order is None:
            raise ParameterError("parameter overrides form a dependency cycle")
        values: dict[str, float] = {}
        env = {symbol(k): i for i, k in enumerate(self.parameter_names)}
        vec = np.full(len(self.parameter_names), np.nan)
        for name in order:
            with np.errstate(all="ignore"):
                v = float(numeric(exprs[name], env)(vec))
            spec = self.spec.parameters[name]
            line = spec.value.line
            if not np.isfinite(v):
                raise ParameterError(f"parameter {name} = {v} is not finite", line)
            if spec.positive and not v > 0:
                raise ParameterError(f"parameter {name} = {v:g} must be > 0", line)
            if spec.min is not None and v < spec.min:
                raise ParameterError(f"parameter {name} = {v:g} is below its minimum "
                                     f"{spec.min:g}", line)
            if spec.max is not None and v > spec.max:
                raise ParameterError(f"parameter {name} = {v:g} is above its maximum "
                                     f"{spec.max:g}", line)
            values[name] = v
            vec[self.parameter_names.index(name)] = v
        return {k: values[k] for k in self.parameter_names}

    def parameter_table(self, overrides: Sequence[Mapping[str, float | str]], *,
                        like: NumericModel | None = None
                        ) -> tuple[np.ndarray, list[str | None]]:
        """Parameter values of many override sets at once (a sweep's points).

        ``like``, a numeric model of one set made by :meth:`numeric` from numbers for the
        same names as the one set of ``overrides``, is where the values that read no
        changed number are taken from (a continuation step: only the parameter and what
        depends on it are evaluated again).

        Returns
        -------
        P : ndarray, shape (n_params, K)
            Values; a column whose set is invalid holds NaN.
        errors : list of str or None
            Why each set is invalid (the message :meth:`parameters` would raise), or None.
        """
        P, errors = self._parameter_table(overrides, like)
        self._check_initial_modes(P, errors)
        return P, errors

    def _parameter_table(self, overrides: Sequence[Mapping[str, float | str]],
                         like: NumericModel | None = None
                         ) -> tuple[np.ndarray, list[str | None]]:
        K = len(overrides)
        names = self.parameter_names
        keys = set(overrides[0]) if K else set()
        numeric_only = all(set(o) == keys and all(isinstance(v, int | float) for v in o.values())
                           for o in overrides)
        P = np.full((len(names), K), np.nan)
        errors: list[str | None] = [None] * K
        if K == 0:
            return P, errors
        if numeric_only and not keys <= set(self._param_exprs):
            numeric_only = False  # an unknown name: each set on its own, with clear errors
        if not numeric_only:
            for k, o in enumerate(overrides):  # expressions: one at a time
                try:
                    vals = self.parameters(o)
                    P[:, k] = [vals[n] for n in names]
                except ParameterError as exc:
                    errors[k] = str(exc)
            return P, errors
        one = K == 1  # (then the closures read plain floats, kept in step with P)
        order = self._param_order
        if one and like is not None and like.structure is self.structure and len(like) == 1 \
                and like.cache.get(_OVERRIDDEN) == frozenset(keys):
            base = like.parameters[0]
            P[:, 0] = base
            order = self._readers(frozenset(keys), frozenset(
                k for k in keys if float(overrides[0][k]) != base[self._param_index[k]]))
        index = self._param_index
        env = P[:, 0].tolist() if one else P
        with np.errstate(all="ignore"):
            for name in order:  # numbers break no dependency: the order holds
                i = index[name]
                if name in keys:
                    P[i] = [float(o[name]) for o in overrides]
                else:
                    P[i] = self._param_fn(name)(env)  # (a number or one value per set)
                if one:
                    env[i] = float(P[i, 0])
            lo, hi, positive = self._bounds()
            fine = (np.isfinite(P) & (P >= lo) & (P <= hi) & ((P > 0) | ~positive)).all()
        if fine:  # (the usual case: no set breaks a bound; else say which and why)
            return P, errors
        for i, name in enumerate(names):
            spec = self.spec.parameters[name]
            v = P[i]
            checks = [(~np.isfinite(v), "is not finite")]
            if spec.positive:
                checks.append((~(v > 0), "must be > 0"))
            if spec.min is not None:
                checks.append((v < spec.min, f"is below its minimum {spec.min:g}"))
            if spec.max is not None:
                checks.append((v > spec.max, f"is above its maximum {spec.max:g}"))
            for bad, what in checks:
                if not bad.any():
                    continue
                for k in np.flatnonzero(bad):
                    if errors[k] is None:
                        errors[k] = f"parameter {name} = {v[k]:g} {what}"
        P[:, [k for k in range(K) if errors[k] is not None]] = np.nan
        return P, errors

    def _param_fn(self, name: str) -> Program:
        """Parameter ``name``'s expression as a program of the parameter vector."""
        fn = self._param_fns.get(name)
        if fn is None:
            order = {symbol(n): j for j, n in enumerate(self.parameter_names)}
            fn = self._param_fns[name] = numeric(self._param_exprs[name], order)
        return fn

    @cached_property
    def _param_index(self) -> dict[str, int]:
        return {n: i for i, n in enumerate(self.parameter_names)}

    def _readers(self, keys: frozenset[str], moved: frozenset[str]) -> list[str]:
        """The parameters to evaluate when the numbers for ``moved`` (of the override
        names ``keys``) change: those and every other parameter that reads one of them,
        directly or through another, in dependency order."""
        key = ("readers", keys, moved)
        out = self._plans.get(key)
        if out is None:
            index = self._param_index
            reads = {index[k] for k in moved}
            out = []
            for name in self._param_order:
                if name in moved:
                    out.append(name)
                elif name not in keys and self._param_fn(name).variables & reads:
                    out.append(name)
                    reads.add(index[name])
            if len(self._plans) > 64:
                self._plans.clear()
            self._plans[key] = out
        return out

    def _bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per parameter (a column each): its minimum, maximum and whether it must be
        positive (-inf, inf and False where none is declared)."""
        b = self._plans.get("bounds")
        if b is None:
            specs = [self.spec.parameters[n] for n in self.parameter_names]
            b = self._plans["bounds"] = (
                np.array([-np.inf if p.min is None else p.min for p in specs],
                         dtype=float).reshape(-1, 1),
                np.array([np.inf if p.max is None else p.max for p in specs],
                         dtype=float).reshape(-1, 1),
                np.array([bool(p.positive) for p in specs], dtype=bool).reshape(-1, 1))
        return b

    def _check_initial_modes(self, P: np.ndarray, errors: list[str | None]) -> None:
        """A composed model's initial combination, derived from the initial state for the
        default parameters, must be the one the state gives for every set."""
        if not self.spec.initial_checks or not P.shape[1]:
            return
        checks = self._plans.get("initial checks")
        if checks is None:  # (compiled once: every pack checks them)
            env = {symbol(n): j for j, n in enumerate(self.parameter_names)}
            checks = self._plans["initial checks"] = [
                (numeric(cond, env), message) for cond, message in self.spec.initial_checks]
        for program, message in checks:
            with np.errstate(all="ignore"):
                ok = np.broadcast_to(np.asarray(program(P), dtype=bool), P.shape[1:])
            for k in np.flatnonzero(~ok):
                if errors[k] is None:
                    errors[k] = message

    @property
    def structure(self) -> Structure:
        """The parameter-free part of the numeric model (built once)."""
        st = self._structure
        if st is None:
            st = self._structure = self._build_structure()
        return st

    def _build_structure(self) -> Structure:
        s = self.spec
        n = len(self.state_names)
        nm = len(self._modes)
        gm = max([1] + [len(md.guards) for md in self._modes])
        n_sig = n + len(self.output_names)
        ptr, src, guard, direction, target, names, texts = [0], [], [], [], [], [], []
        cptr, strict, rank = [0], [], []
        want = np.zeros((nm, gm, 2), dtype=bool)
        kind = np.zeros((nm, n_sig), dtype=np.int64)
        general, terms, jac = [], [], []
        for mi, md in enumerate(self._modes):
            for r in md.rules:
                src.append(mi)
                guard.append(r["guard"])
                direction.append(r["direction"])
                target.append(r["target"])
                names.append(r["name"])
                texts.append(r["condition_text"])
                rank.append(-1 if r["rank"] is None else r["rank"])
                form = r.get("condition_form")
                if form is not None:
                    strict.extend(bool(st) for _, st in form.parts)
                cptr.append(len(strict))
                want[mi, r["guard"], 0] |= r["direction"] in (RISING, EITHER)
                want[mi, r["guard"], 1] |= r["direction"] in (FALLING, EITHER)
            ptr.append(len(guard))
            gen = []
            for k, o in enumerate(md.outputs):
                if isinstance(o, _Rows):
                    kind[mi, n + k] = AFFINE
                elif k in md.quads:
                    kind[mi, n + k] = QUADRATIC
                else:
                    kind[mi, n + k] = GENERAL
                    gen.append((n + k, o))
            general.append(tuple(gen))
            terms.append(tuple((i, fn) for i, fn in enumerate(md.rhs or ()) if fn is not None))
            jac.append(tuple(md.jac) if md.rhs is not None else ())
        units = {k: v.unit for group in (s.parameters, s.states, s.inputs)
                 for k, v in group.items() if v.unit}
        units.update(s.output_units)
        as_int = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
        return Structure(
            name=s.name, source=s.file, state_names=self.state_names,
            output_names=self.output_names, input_names=self.input_names,
            mode_names=self.mode_names, parameter_names=self.parameter_names, units=units,
            cyclic=np.array(self.cyclic, dtype=bool), initial_mode=self._initial_mode,
            t0=float(s.initial_time), n_freq=len(self._omegas),
            nonlinear=np.array([md.rhs is not None for md in self._modes], dtype=bool),
            n_guards=as_int([len(md.guards) for md in self._modes]),
            guard_text=tuple(tuple(text for _, text in md.guards) for md in self._modes),
            rule_ptr=as_int(ptr), rule_source=as_int(src), rule_guard=as_int(guard),
            rule_direction=as_int(direction), rule_target=as_int(target),
            rule_name=tuple(names), cond_ptr=as_int(cptr),
            cond_strict=np.array(strict, dtype=bool), condition_text=tuple(texts),
            want=want, signal_kind=kind, general=tuple(general),
            nonlinear_terms=tuple(terms), nonlinear_jac=tuple(jac), solver=dict(s.solver),
            unexplored=np.array([m.unexplored for m in s.modes.values()], dtype=bool),
            element_modes=s.element_modes,
            regions=s.regions,
            # A composed model's candidates are exhaustive: a crossing none accepts stops.
            must_fire=want.copy() if s.regions else None,
            rule_rank=as_int(rank) if s.regions else None)

    def pack(self, overrides: Sequence[Mapping[str, float | str]]
             ) -> tuple[NumericModel, list[str | None]]:
        """The numeric model of many parameter override sets, in one vectorised pass.

        Every closure of the parameters is evaluated once for all sets. Row
        ``k`` of the result is set ``k``; ``errors[k]`` says why set ``k`` is
        unusable (an unknown name, a bound broken, a flow that is not finite...),
        None if it is valid. The rows of invalid sets hold no usable numbers.
        """
        with _GROWING:  # not while another thread grows the model
            P, errors = self.parameter_table(overrides)
            return self._pack_table(P, errors), errors

    def numeric(self, overrides: Mapping[str, float | str] | None = None, *,
                like: NumericModel | None = None, signals: bool = True) -> NumericModel:
        """The numeric model of one set of parameter values.

        ``like``, a numeric model of this model, is where the entries that do not read
        a parameter whose value differs from ``like``'s are taken from (a continuation
        moves one parameter at a time: only what depends on it is evaluated again).
        With ``signals=False`` (and ``like``) the outputs' and inputs' rows and forms are
        ``like``'s where none reads a moved parameter (they cost nothing), and else not
        made: they hold NaN, a model for period maps only (runs never read them), whose
        statistics could not pass for numbers (:attr:`NumericModel.signals_made`).

        Raises
        ------
        ParameterError
            If the values are unusable (with the parameter's line where known).
        """
        if like is None:
            self.parameters(overrides)  # names, expressions and bounds, with their lines
        overrides = dict(overrides or {})
        with _GROWING:  # not while another thread grows the model
            P, errors = self.parameter_table([overrides], like=like)
            if errors[0] is None:
                changed = None
                if like is not None and like.structure is self.structure and len(like) == 1:
                    changed = frozenset(np.flatnonzero(P[:, 0] != like.parameters[0]).tolist())
                model = self._pack_table(P, errors, like if changed is not None else None,
                                         changed or frozenset(),
                                         signals=signals or changed is None)
        if errors[0] is not None:
            raise ParameterError(errors[0])
        if all(isinstance(v, int | float) for v in overrides.values()):
            model.cache[_OVERRIDDEN] = frozenset(overrides)  # (what a later ``like`` reads)
        return model

    def _pack_table(self, P: np.ndarray, errors: list[str | None],
                    base: NumericModel | None = None,
                    changed: frozenset[int] = frozenset(),
                    signals: bool = True) -> NumericModel:
        """The arrays of parameter columns ``P`` (from :meth:`parameter_table`); sets found
        unusable here (a flow or initial state that is not finite) get their error.

        With ``base`` (one set of this model), only the forms that read a parameter in
        ``changed`` are evaluated; the rest is copied from it (:meth:`_update`; a base
        without outputs serves only a model without them)."""
        if base is not None and not (signals and not base.signals_made):
            return self._update(P, errors, base, changed, signals)
        st = self.structure
        K = P.shape[1]
        n, N = st.n, st.N
        nm = st.n_modes
        gm = max(1, int(st.n_guards.max()) if nm else 1)
        n_sig = len(st.signal_names)
        with np.errstate(all="ignore"):
            om = np.zeros((K, len(self._omegas)))
            for j, fn in enumerate(self._omegas):
                om[:, j] = fn(_env(P))
            M = np.zeros((K, nm, N, N))
            G = np.zeros((K, nm, gm, N))
            rows = np.zeros((K, nm, n_sig, N))
            quads = np.zeros((K, nm, n_sig, N, N))
            resets, conds = [], []
            for mi, md in enumerate(self._modes):
                for i, r in enumerate(md.flow):
                    M[:, mi, i] = r.evaluate_batch(P, N)
                for j in range(om.shape[1]):
                    s_, c_ = n + 1 + 2 * j, n + 2 + 2 * j
                    M[:, mi, s_, c_] = om[:, j]
                    M[:, mi, c_, s_] = -om[:, j]
                for j, (r, _) in enumerate(md.guards):
                    G[:, mi, j] = r.evaluate_batch(P, N)
                rows[:, mi, :n] = np.eye(n, N)
                for k, o in enumerate(md.outputs):
                    if isinstance(o, _Rows):
                        rows[:, mi, n + k] = o.evaluate_batch(P, N)
                    elif k in md.quads:
                        quads[:, mi, n + k] = md.quads[k].evaluate_batch(P, N)
                for r in md.rules:
                    R = np.broadcast_to(np.eye(N), (K, N, N)).copy()
                    for i, rr in (r["reset"] or {}).items():
                        R[:, i] = rr.evaluate_batch(P, N)
                    resets.append(R)
                    form = r.get("condition_form")
                    if form is not None:
                        conds.extend(f.evaluate_batch(P, N) for f, _ in form.parts)
            inputs = np.zeros((K, len(self._inputs), N))
            for i, r in enumerate(self._inputs):
                inputs[:, i] = r.evaluate_batch(P, N)
            x0 = np.zeros((K, n))
            for i, fn in enumerate(self._initial_state):
                x0[:, i] = np.broadcast_to(np.asarray(fn(_env(P)), dtype=float), K)
        return self._finish(P, errors, M, G,
                            np.stack(resets, axis=1) if resets else np.zeros((K, 0, N, N)),
                            np.stack(conds, axis=1) if conds else np.zeros((K, 0, N)), rows,
                            quads, inputs, om, x0)

    def _finish(self, P: np.ndarray, errors: list[str | None], *arrays: np.ndarray
                ) -> NumericModel:
        """The numeric model of the arrays (in NumericModel's order after the parameters);
        sets whose flow or initial state is not finite get their error."""
        st = self.structure
        M, x0 = arrays[0], arrays[-1]
        if not (np.isfinite(M).all() and np.isfinite(x0).all()):
            bad_flow = ~np.isfinite(M).all(axis=(2, 3))
            bad_x0 = ~np.isfinite(x0).all(axis=1)
            for k in np.flatnonzero(bad_flow.any(axis=1) | bad_x0).tolist():
                if errors[k] is not None:
                    continue
                if bad_flow[k].any():
                    name = st.mode_names[int(np.argmax(bad_flow[k]))]
                    errors[k] = (f"mode {name}: the flow is not finite for these parameters "
                                 "(a division by zero?)")
                else:
                    errors[k] = "the initial state is not finite for these parameters"
        return NumericModel(st, np.ascontiguousarray(P.T), *arrays)

    def _update(self, P: np.ndarray, errors: list[str | None], base: NumericModel,
                changed: frozenset[int], signals: bool) -> NumericModel:
        """:meth:`_pack_table` from ``base``: its arrays, with only the entries that read a
        parameter in ``changed`` evaluated again (:meth:`_plan`). An array none of whose
        entries reads one is ``base``'s own (nothing writes a model's arrays). Without
        ``signals`` the outputs and inputs are NaN, unless they are ``base``'s as they
        are: then they cost nothing, and the model is complete."""
        plan = self._plan(changed, base)
        st = self.structure
        n, N = st.n, st.N
        K = P.shape[1]

        def own(array: np.ndarray, *entries: list) -> np.ndarray:
            return array.copy() if any(entries) else array

        with np.errstate(all="ignore"):
            om = own(base.omegas, plan["omegas"])
            for j, fn in plan["omegas"]:
                om[:, j] = fn(_env(P))
            M = own(base.M, plan["flow"], plan["omegas"])
            for mi, i, r in plan["flow"]:
                M[:, mi, i] = r.evaluate_batch(P, N)
            for j, _ in plan["omegas"]:
                s_, c_ = n + 1 + 2 * j, n + 2 + 2 * j
                M[:, :, s_, c_] = om[:, j, None]
                M[:, :, c_, s_] = -om[:, j, None]
            G = own(base.guards, plan["guards"])
            for mi, j, r in plan["guards"]:
                G[:, mi, j] = r.evaluate_batch(P, N)
            resets = own(base.resets, plan["resets"])
            for r_i, i, rr in plan["resets"]:
                resets[:, r_i, i] = rr.evaluate_batch(P, N)
            conds = own(base.cond_rows, plan["conds"])
            for c_i, f in plan["conds"]:
                conds[:, c_i] = f.evaluate_batch(P, N)
            x0 = own(base.x0, plan["x0"])
            for i, fn in plan["x0"]:
                x0[:, i] = np.broadcast_to(np.asarray(fn(_env(P)), dtype=float), K)
            if signals or not (plan["rows"] or plan["quads"] or plan["inputs"]) \
                    and base.signals_made:
                rows = own(base.signal_rows, plan["rows"])
                for mi, k, o in plan["rows"]:
                    rows[:, mi, n + k] = o.evaluate_batch(P, N)
                quads = own(base.signal_quads, plan["quads"])
                for mi, k, q in plan["quads"]:
                    quads[:, mi, n + k] = q.evaluate_batch(P, N)
                inputs = own(base.input_rows, plan["inputs"])
                for i, r in plan["inputs"]:
                    inputs[:, i] = r.evaluate_batch(P, N)
            else:
                rows, quads, inputs = self._unmade(base)
        return self._finish(P, errors, M, G, resets, conds, rows, quads, inputs, om, x0)

    def _unmade(self, base: NumericModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """NaN signal rows, quadratic forms and input rows shaped like ``base``'s: what a
        model for period maps only holds (one copy, shared by such models: nothing writes
        a model's arrays, and a read-only flag would give compiled code another type)."""
        key = ("unmade", base.signal_rows.shape, base.signal_quads.shape,
               base.input_rows.shape)
        out = self._plans.get(key)
        if out is None:
            out = self._plans[key] = tuple(
                np.full_like(a, np.nan) for a in
                (base.signal_rows, base.signal_quads, base.input_rows))
        return out

    def _plan(self, changed: frozenset[int], base: NumericModel) -> dict[str, list]:
        """Where the forms that read a parameter in ``changed`` go in the arrays: the
        entries :meth:`_update` evaluates again, each folded on ``base``'s other
        parameter values (what reads none of ``changed`` computed once: the same values,
        fewer operations). Made once per set of changed parameters and base values (a
        continuation moves one parameter from one base)."""
        key = ("update", changed, base.parameters[0].tobytes())
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        env = base.parameters[0].tolist()

        def reads(form: Any) -> bool:
            return bool(getattr(form, "variables", frozenset()) & changed)

        def fold(fn: Any) -> Any:
            return fn.folded(env, changed) if isinstance(fn, Program) else fn

        def folded(form: Any) -> Any:
            if isinstance(form, _Rows):
                return _Rows([(j, fold(fn)) for j, fn in form.entries])
            if isinstance(form, _Quad):
                return _Quad([(i, j, fold(fn)) for i, j, fn in form.entries])
            return fold(form)

        plan: dict[str, list] = {
            "omegas": [(j, fn) for j, fn in enumerate(self._omegas) if reads(fn)],
            "flow": [], "guards": [], "rows": [], "quads": [], "resets": [], "conds": [],
            "inputs": [(i, r) for i, r in enumerate(self._inputs) if reads(r)],
            "x0": [(i, fn) for i, fn in enumerate(self._initial_state) if reads(fn)]}
        n_resets = n_conds = 0
        for mi, md in enumerate(self._modes):
            plan["flow"] += [(mi, i, r) for i, r in enumerate(md.flow) if reads(r)]
            plan["guards"] += [(mi, j, r) for j, (r, _) in enumerate(md.guards) if reads(r)]
            for k, o in enumerate(md.outputs):
                if isinstance(o, _Rows):
                    if reads(o):
                        plan["rows"].append((mi, k, o))
                elif k in md.quads and reads(md.quads[k]):
                    plan["quads"].append((mi, k, md.quads[k]))
            for r in md.rules:
                plan["resets"] += [(n_resets, i, rr) for i, rr in (r["reset"] or {}).items()
                                   if reads(rr)]
                n_resets += 1
                form = r.get("condition_form")
                if form is not None:
                    for f, _ in form.parts:
                        if reads(f):
                            plan["conds"].append((n_conds, f))
                        n_conds += 1
        plan = {k: [(*where, folded(form)) for *where, form in v] for k, v in plan.items()}
        if len(self._plans) > 64:  # (a few sets of parameters in practice)
            self._plans.clear()
        self._plans[key] = plan
        return plan

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the model as written (its parsed document): what identifies it in a
        checkpoint, whether it came from a file, text or a Python mapping."""
        text = json.dumps(self.spec.doc.data, sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    @property
    def complete(self) -> bool:
        """False for a composed model with combinations not generated yet (they are
        generated as runs reach them: :meth:`explore`)."""
        c = self.spec.composition
        return c is None or c.complete

    def explore(self, mode: str) -> None:
        """Generate combination ``mode`` of a composed model (a run has entered its stub):
        its equations and transitions, with stubs for its new targets. The model grows in
        place; the modes it had keep their indices and their compiled form.

        Raises
        ------
        ModelError
            If the combination's equations or transitions cannot be generated.
        """
        with _GROWING:  # threads sharing a loaded model grow it one at a time
            if mode not in self.spec.modes:
                self._grow(self.spec.composition.reach(mode))
            elif self.spec.modes[mode].unexplored:
                self._grow(self.spec.composition.explore(mode))

    def reach(self, mode: str) -> bool:
        """Whether ``mode`` is a mode of the model, generating it if it is a composed
        model's combination not generated yet."""
        if mode in self.mode_names and not self.spec.modes[mode].unexplored:
            return True
        c = self.spec.composition
        if c is None or c.combination_of(mode) is None:
            return mode in self.mode_names
        self.explore(mode)
        return True

    def explore_all(self) -> CompiledModel:
        """Generate every reachable combination of a composed model (at once, as a model
        shipped to other processes needs); returns the model itself."""
        with _GROWING:
            if not self.complete:
                self._grow(self.spec.composition.explore_all())
        return self

    def _grow(self, spec: ModelSpec) -> None:
        reuse = {md.name: md for md, mode in zip(self._modes, self.spec.modes.values(),
                                                 strict=True) if not mode.unexplored}
        grown = compile_spec(spec, reuse)
        for f in dataclasses.fields(self):
            if f.name != "_param_fns":  # closures of the parameters: unchanged
                setattr(self, f.name, getattr(grown, f.name))

    def __reduce__(self) -> tuple[Any, ...]:
        # The closures of the parameters do not pickle; the checked specification does.
        return (compile_spec, (self.spec,))

    def idle_guards(self) -> list[str]:
        """The guards identically zero at the default parameters (their transitions never
        fire), one sentence each."""
        try:
            nm = self.numeric()
        except PwsysError:
            return []  # (defaults that break a bound are reported at first use)
        st = nm.structure
        return [f"guard '{st.guard_text[m][g]}' of mode {name} is identically zero at the "
                "default parameters: its transitions never fire"
                for m, name in enumerate(st.mode_names) for g in range(int(st.n_guards[m]))
                if not np.any(nm.guards[0, m, g])]

    def summary(self) -> str:
        """A human-readable overview: states, parameters, inputs, modes and transitions."""
        s = self.spec
        lines = [f"model {s.name} ({s.file})"]
        if s.description:
            lines.append("  " + " ".join(s.description.split())[:200])
        vals = self.defaults
        units = self.structure.units
        lines.append(f"  states ({len(s.states)}): " + ", ".join(
            st.name + (f" [{st.unit}]" if st.unit else "") + (" (cyclic)" if st.cyclic else "")
            for st in s.states.values()))
        lines.append(f"  parameters ({len(s.parameters)}): " + ", ".join(
            f"{k}={vals[k]:g}" + (f" {p.unit}" if p.unit else "") for k, p in
            s.parameters.items()))
        if s.inputs:
            lines.append("  inputs: " + ", ".join(f"{k} = {i.value.raw}" for k, i in
                                                  s.inputs.items()))
        lines.append(f"  outputs ({len(self.output_names)}): " + ", ".join(
            o + (f" [{units[o]}]" if units.get(o) else "") for o in self.output_names))
        n_tr = sum(len(m.transitions) for m in s.modes.values())
        if s.regions:
            lines.append("  elements: " + ", ".join(
                f"{el} ({', '.join(dict.fromkeys(modes))})" for el, modes in s.regions))
        brief = len(s.regions) > 0 and len(s.modes) > BRIEF_MODES
        stubs = sum(m.unexplored for m in s.modes.values())
        lines.append(f"  modes ({len(s.modes)}), transitions ({n_tr}), initial mode "
                     f"'{s.initial_mode.raw}'" + (" (composed; each mode with the number of "
                                                  "its transitions)" if brief else "") + ":")
        if stubs:
            lines.append(f"  ({stubs} combinations not reached yet: a run generates each when "
                         "it first enters it; `pwsys check --all` generates them all)")
        if brief:
            lines.extend(f"    {m.name} (" + ("not generated yet" if m.unexplored
                                             else str(len(m.transitions))) + ")"
                         for m in s.modes.values())
            return "\n".join(lines)
        for m in s.modes.values():
            tag = " [not generated yet]" if m.unexplored else " [terminal]" if m.terminal else ""
            lines.append(f"    {m.name}{tag}")
            for tr in m.transitions:
                extra = (f" if {tr.condition_text or text_of(tr.condition.raw)}"
                         if tr.condition else "")
                reset = (" reset " + ", ".join(f"{k}={v.raw}" for k, v in tr.reset.items())
                         if tr.reset else "")
                prio = f" priority {tr.priority}" if tr.priority is not None else ""
                lines.append(f"      -> {tr.target}: {tr.guard.raw} {tr.direction}"
                             f"{extra}{reset}{prio}")
        return "\n".join(lines)


def text_of(raw: Any) -> str:
    """An expression or condition as a model file writes it (a generated condition of
    a composed model is a sympy conjunction: its parts joined by ``and``)."""
    if isinstance(raw, sp.And):
        return " and ".join(_printed(a) for a in raw.args)
    return str(raw)


@functools.lru_cache(maxsize=CACHED)
def _printed(e: Any) -> str:
    # The parts of a composed model's conditions recur in many transitions.
    return str(e)


def _parameter_order(exprs: dict[str, Any]) -> list[str] | None:
    g = nx.DiGraph()
    g.add_nodes_from(exprs)
    for name, e in exprs.items():
        for s in e.free_symbols:
            g.add_edge(s.name, name)
    try:
        return list(nx.topological_sort(g))
    except nx.NetworkXUnfeasible:
        return None


# ------------------------------------------------------------------ compile
def compile_spec(spec: ModelSpec, reuse: Mapping[str, _ModeData] | None = None
                 ) -> CompiledModel:
    """Check a :class:`ModelSpec` completely and compile it (``reuse``: modes compiled
    before from the same equations, by name: a composed model's explored combinations).

    Raises
    ------
    ModelError
        With every problem found, each as ``FILE:LINE: message``.
    """
    return _Compiler(spec, reuse).run()


class _Compiler:
    def __init__(self, spec: ModelSpec, reuse: Mapping[str, _ModeData] | None = None):
        self.spec = spec
        self.reuse = reuse or {}
        self.err = _Errors(spec.file, len(spec.modes))
        self.params = list(spec.parameters)
        self.states = list(spec.states)
        self.inputs = list(spec.inputs)

    # -- names
    def check_names(self) -> None:
        s = self.spec
        seen: dict[str, str] = {}
        groups = [("parameter", s.parameters, lambda v: v.value.line),
                  ("state", s.states, lambda v: v.line),
                  ("input", s.inputs, lambda v: v.value.line),
                  ("definition", s.definitions, lambda v: v.line)]
        for mode in s.modes.values():
            groups.append((f"definition (mode {mode.name})", mode.definitions, lambda v: v.line))
        for kind, items, line_of in groups:
            for name, item in items.items():
                if name in RESERVED:
                    self.err.add(line_of(item), f"{kind} name '{name}' is reserved "
                                                "(a function, a constant or the time t)")
                elif name in seen and not (kind.startswith("definition (mode")
                                           and seen[name].startswith("definition (mode")):
                    self.err.add(line_of(item), f"duplicate name '{name}': already a "
                                                f"{seen[name]}")
                else:
                    seen.setdefault(name, kind)
        for name, o in s.outputs.items():
            if name in s.states:
                self.err.add(o.line, f"output '{name}' clashes with the state of that name "
                                     "(states are outputs already)")
        for mode in s.modes.values():
            for name, o in mode.outputs.items():
                if name in s.states:
                    self.err.add(o.line, f"output '{name}' clashes with the state of that name")

    # -- parameters
    def compile_parameters(self) -> tuple[dict[str, Any], list[str]]:
        exprs = {}
        for name, p in self.spec.parameters.items():
            try:
                exprs[name] = parse(p.value.raw, self.params)
            except ExpressionError as exc:
                self.err.add(p.value.line, f"parameter {name}: {exc}")
                exprs[name] = sp.Integer(0)
        order = _parameter_order(exprs)
        if order is None:
            g = nx.DiGraph([(s.name, k) for k, e in exprs.items() for s in e.free_symbols])
            cycle = nx.find_cycle(g)
            first = cycle[0][0]
            self.err.add(self.spec.parameters[first].value.line,
                         "parameters depend on each other in a cycle: "
                         + " -> ".join([u for u, _ in cycle] + [first]))
            order = list(exprs)
        return exprs, order

    # -- inputs
    def compile_inputs(self) -> tuple[dict[sp.Symbol, Any], list[Any], list[sp.Symbol]]:
        """Each input as an affine form in generator symbols ``[_one, _s0, _c0, ...]``."""
        freqs: list[Any] = []
        gens: list[sp.Symbol] = []
        subst: dict[sp.Symbol, Any] = {}
        for name, inp in self.spec.inputs.items():
            try:
                e = parse(inp.value.raw, self.params, allow_t=True)
                subst[symbol(name)] = self._harmonic(e, freqs, gens, name)
            except ExpressionError as exc:
                self.err.add(inp.value.line, f"input {name}: {exc}")
                subst[symbol(name)] = sp.Integer(0)
        return subst, freqs, gens

    def _harmonic(self, e: Any, freqs: list[Any], gens: list[sp.Symbol], name: str) -> Any:
        out = sp.Integer(0)
        for term in sp.Add.make_args(expand_in(e, {T}, math.inf)):
            if T not in term.free_symbols:
                out += term
                continue
            coeff, trig = sp.Integer(1), None
            for f in sp.Mul.make_args(term):
                if T not in f.free_symbols:
                    coeff *= f
                elif trig is None and isinstance(f, (sp.sin, sp.cos)):
                    trig = f
                else:
                    raise ExpressionError(
                        f"'{term}' is not a constant or a sinusoid in t (inputs are constants "
                        "and sums of a*sin(w*t + phi) or a*cos(w*t + phi))")
            arg = trig.args[0]
            w = sp.diff(arg, T)
            phase = expand_in(arg - w * T, {T}, math.inf)
            if T in w.free_symbols or T in phase.free_symbols:
                raise ExpressionError(f"'{trig}' has an argument that is not linear in t")
            if w == 0:
                out += term
                continue
            k = next((i for i, f in enumerate(freqs) if sp.simplify(f - w) == 0), None)
            if k is None:
                freqs.append(w)
                k = len(freqs) - 1
                gens.extend([sp.Symbol(f"_s{k}", real=True), sp.Symbol(f"_c{k}", real=True)])
            s_k, c_k = gens[2 * k], gens[2 * k + 1]
            if isinstance(trig, sp.sin):  # sin(wt+phi) = sin wt cos phi + cos wt sin phi
                out += coeff * (s_k * sp.cos(phase) + c_k * sp.sin(phase))
            else:  # cos(wt+phi) = cos wt cos phi - sin wt sin phi
                out += coeff * (c_k * sp.cos(phase) - s_k * sp.sin(phase))
        return out

    # -- definitions
    def definitions_for(self, mode_name: str | None) -> dict[sp.Symbol, Any]:
        """All definitions visible in a mode, fully expanded (no definition symbols left)."""
        s = self.spec
        raw: dict[str, Src] = dict(s.definitions)
        if mode_name is not None:
            raw.update(s.modes[mode_name].definitions)
        names = self.params + self.states + self.inputs + list(raw)
        parsed: dict[str, Any] = {}
        for k, src in raw.items():
            try:
                parsed[k] = parse(src.raw, names)
            except ExpressionError as exc:
                shared = k in s.definitions
                self.err.add(src.line, f"definition {k}: {exc}", mode_name if shared else None)
                parsed[k] = POISON
        g = nx.DiGraph()
        g.add_nodes_from(parsed)
        for k, e in parsed.items():
            for sym in e.free_symbols:
                if sym.name in parsed:
                    g.add_edge(sym.name, k)
        try:
            order = list(nx.topological_sort(g))
        except nx.NetworkXUnfeasible:
            cycle = nx.find_cycle(g)
            first = cycle[0][0]
            self.err.add(raw[first].line, "definitions depend on each other in a cycle: "
                         + " -> ".join([u for u, _ in cycle] + [first]),
                         mode_name if first in s.definitions else None)
            return {symbol(k): POISON for k in parsed}
        done: dict[sp.Symbol, Any] = {}
        for k in order:
            done[symbol(k)] = parsed[k].xreplace(done)
        return done

    def names_in(self, mode_name: str) -> list[str]:
        s = self.spec
        return (self.params + self.states + self.inputs + list(s.definitions)
                + list(s.modes[mode_name].definitions))

    # -- affine forms
    def affine(self, e: Any, what: str, line: int | None, zsyms: list[sp.Symbol],
               input_subst: dict[sp.Symbol, Any], require_linear: bool = True,
               shared: str | None = None) -> _Rows | None:
        """Split ``e`` (states and inputs as symbols) into rows on z; report non-linear terms."""
        xs = [symbol(n) for n in self.states]
        us = list(input_subst)
        vars_ = set(xs) | set(us)
        bad = self._nonlinear_term(e, vars_)
        if bad is not None:
            if require_linear:
                self.err.add(line, f"{what}: non-linear term '{bad}' (modes must be linear in "
                                   "the states and affine in the inputs)", shared)
            return None
        coeffs = _affine_coefficients(e.xreplace(input_subst), tuple(zsyms))
        return _Rows([(j, numeric(c, self.penv)) for j, c in coeffs])

    def quadratic(self, ez: Any, zsyms: list[sp.Symbol]) -> _Quad | None:
        """``ez`` (inputs substituted) as a form ``z^T Q z`` if it is a polynomial of degree <= 2.

        Lower-degree terms are made homogeneous with the constant state ``_one``
        (``z[n] = 1``), so every such output is one symmetric matrix.
        """
        coeffs = _quadratic_coefficients(ez, tuple(zsyms), frozenset(self.penv))
        if coeffs is None:
            return None
        return _Quad([(i, j, numeric(c, self.penv)) for i, j, c in coeffs])

    def affine_condition(self, c: Any, zsyms: list[sp.Symbol],
                         input_subst: dict[sp.Symbol, Any]) -> _Condition | None:
        """A condition as affine comparisons joined by ``and``, or None if it is not one.

        ``abs(a) <= b`` (and ``b >= abs(a)``, strict or not) is the pair
        ``a <= b and -a <= b``.
        """
        parts = []
        for rel in (c.args if isinstance(c, sp.And) else (c,)):
            if isinstance(rel, (sp.GreaterThan, sp.StrictGreaterThan)):
                big, small = rel.lhs, rel.rhs
            elif isinstance(rel, (sp.LessThan, sp.StrictLessThan)):
                big, small = rel.rhs, rel.lhs
            else:
                return None
            strict = isinstance(rel, (sp.StrictGreaterThan, sp.StrictLessThan))
            diffs = ([big - small.args[0], big + small.args[0]] if isinstance(small, sp.Abs)
                     else [big - small])
            for diff in diffs:
                rows = self.affine(diff, "", None, zsyms, input_subst, require_linear=False)
                if rows is None:
                    return None
                parts.append((rows, strict))
        return _Condition(parts)

    @staticmethod
    def _nonlinear_term(e: Any, vars_: set[sp.Symbol]) -> Any | None:
        if not (e.free_symbols & vars_):
            return None
        d = degree(e, vars_)
        if d <= 1:
            return None
        if d > MAX_DEGREE:  # reported as written: expanding it could take minutes
            return next((t for t in sp.Add.make_args(e) if degree(t, vars_) > 1), e)
        for term in sp.Add.make_args(expand_in(e, vars_)):
            free = term.free_symbols & vars_
            if not free:
                continue
            for v in free:
                d = sp.diff(term, v)
                if d.free_symbols & vars_:
                    return term
        return None

    # -- the whole model
    def run(self) -> CompiledModel:
        s = self.spec
        for d in check_graph(s):
            self.err.add(d.line, d.message)
        self.check_names()
        param_exprs, param_order = self.compile_parameters()
        self.penv = {symbol(k): i for i, k in enumerate(self.params)}
        self.default_p = np.full(len(self.params), np.nan)
        with np.errstate(all="ignore"):
            for k in param_order:
                try:
                    self.default_p[self.params.index(k)] = float(
                        numeric(param_exprs[k], self.penv)(self.default_p))
                except (ExpressionError, TypeError, ValueError):
                    pass
        input_subst, freqs, gens = self.compile_inputs()
        one = sp.Symbol("_one", real=True)
        # Symbols of z: states, the constant, sin/cos pairs; parameters follow in [z, p].
        zsyms = [symbol(n) for n in self.states] + [one] + gens
        N = len(zsyms)
        zenv = {v: i for i, v in enumerate(zsyms)} | {
            symbol(k): N + i for i, k in enumerate(self.params)}
        # Inputs' constant parts multiply the constant generator state.
        input_subst = {k: _with_one(v, one, gens) for k, v in input_subst.items()}
        cyclic = {n for n, st in s.states.items() if st.cyclic}
        output_names = list(s.outputs)
        for m in s.modes.values():
            for k in m.outputs:
                if k not in output_names:
                    output_names.append(k)
        modes: list[_ModeData] = []
        mode_names = list(s.modes)
        for mname, mode in s.modes.items():
            if mode.unexplored:  # a name only, until a run reaches it
                modes.append(_ModeData(mname, True, [_Rows([]) for _ in self.states], [], [],
                                       [_Rows([]) for _ in output_names]))
                continue
            if mname in self.reuse:
                modes.append(self.reuse[mname])
                continue
            defs = self.definitions_for(mname)
            names = self.names_in(mname)

            def expr(src: Src, what: str, boolean: bool = False, names: list[str] = names,
                     defs: dict[sp.Symbol, Any] = defs, shared: str | None = None) -> Any | None:
                try:
                    e = parse(src.raw, names, boolean=boolean)
                except ExpressionError as exc:
                    self.err.add(src.line, f"{what}: {exc}", shared)
                    return None
                e = e.xreplace(defs)
                return None if e.has(POISON) else e

            flow_rows = []
            rhs_funcs: list[Callable[[Any], Any]] = []
            jac_entries: list[tuple[int, int, Callable[[Any], Any]]] = []
            if mode.nonlinear and mode.transitions:
                self.err.add(mode.transitions[0].line, f"mode {mname} is non-linear: it is "
                             "integrated with solve_ivp and cannot have transitions (yet)")
            for st in self.states:
                shared = None if st in mode.flow else mname
                src = mode.flow.get(st) or s.flow.get(st)
                if src is None:
                    self.err.add(mode.line, f"mode {mname}: no flow for state '{st}' (give it "
                                            "in the mode's or the model's 'flow')")
                    flow_rows.append(_Rows([]))
                    continue
                what = f"flow of {st}" if shared else f"mode {mname}, flow of {st}"
                e = expr(src, what, shared=shared)
                if e is None:
                    flow_rows.append(_Rows([]))
                    continue
                used = {v.name for v in e.free_symbols} & cyclic
                if used:
                    self.err.add(src.line, f"{what}: uses cyclic state '{sorted(used)[0]}' "
                                           "(cyclic states must not enter the equations)",
                                 shared)
                if mode.nonlinear:
                    # Split into an affine part (a row of M, cheap) and the non-linear rest,
                    # whose state derivatives give the analytic Jacobian for stiff solvers.
                    xs = set(zsyms)
                    ez = expand_in(e.xreplace(input_subst), xs, math.inf)
                    lin, rest = sp.Integer(0), sp.Integer(0)
                    for term in sp.Add.make_args(ez):
                        if self._nonlinear_term(term, xs) is None:
                            lin += term
                        else:
                            rest += term
                    try:
                        rhs_funcs.append(numeric(rest, zenv) if rest != 0 else None)
                        i = self.states.index(st)
                        for j, xj in enumerate(zsyms[: len(self.states)]):
                            d = sp.diff(rest, xj)
                            if d != 0:
                                jac_entries.append((i, j, numeric(d, zenv)))
                    except ExpressionError as exc:
                        self.err.add(src.line, f"{what}: {exc}", shared)
                    flow_rows.append(self.affine(lin, what, src.line, zsyms, {}) or _Rows([]))
                    continue
                rows = self.affine(e, what, src.line, zsyms, input_subst, shared=shared)
                flow_rows.append(rows or _Rows([]))
            for key, where in ((mode.flow, "mode"), (s.flow, "model")):
                for st, src in key.items():
                    if st not in s.states:
                        self.err.add(src.line, f"{where} flow names unknown state '{st}'")
            guards: list[tuple[_Rows, str]] = []
            guard_keys: list[Any] = []
            rules = []
            for tr in mode.transitions:
                rules.append(self.compile_transition(tr, expr, zsyms, zenv, input_subst,
                                                     guards, guard_keys, mode_names, cyclic))
            rules = [r for r in rules if r is not None]
            self.check_priorities(rules)
            rules.sort(key=lambda r: (r["priority"], r["index"]))
            outs: list[_Rows | Callable[[Any], Any]] = []
            quads: dict[int, _Quad] = {}
            for oname in output_names:
                shared = None if oname in mode.outputs else mname
                src = mode.outputs.get(oname) or s.outputs.get(oname)
                if src is None:
                    self.err.add(mode.line, f"output '{oname}' is not defined in mode {mname}")
                    outs.append(_Rows([]))
                    continue
                e = expr(src, f"output {oname}" if shared else f"mode {mname}, output {oname}",
                         shared=shared)
                if e is None:
                    outs.append(_Rows([]))
                    continue
                rows = self.affine(e, "", src.line, zsyms, input_subst, require_linear=False)
                if rows is None:
                    ez = e.xreplace(input_subst)
                    try:
                        outs.append(numeric(ez, zenv))
                    except ExpressionError as exc:
                        self.err.add(src.line, f"output {oname}: {exc}", shared)
                        outs.append(_Rows([]))
                        continue
                    q = self.quadratic(ez, zsyms)
                    if q is not None:
                        quads[len(outs) - 1] = q
                else:
                    outs.append(rows)
            modes.append(_ModeData(mname, mode.terminal or mode.nonlinear, flow_rows, guards,
                                   rules, outs, rhs_funcs if mode.nonlinear else None,
                                   jac_entries, quads))
        # initial state
        init_fns = []
        for st, src in s.initial_state.items():
            if st not in s.states:
                self.err.add(src.line, f"initial state names unknown state '{st}'")
        for st in self.states:
            src = s.initial_state.get(st)
            if src is None:
                init_fns.append(lambda p: 0.0)
                continue
            try:
                e = parse(src.raw, self.params)
                init_fns.append(numeric(e, {symbol(k): i for i, k in enumerate(self.params)}))
            except ExpressionError as exc:
                self.err.add(src.line, f"initial value of {st}: {exc}")
        input_rows = []
        for k in self.inputs:
            e = input_subst[symbol(k)]
            input_rows.append(self.affine(e, f"input {k}", None, zsyms, {}) or _Rows([]))
        self.err.raise_if_any()
        omegas = [numeric(w, self.penv) for w in freqs]
        return CompiledModel(
            spec=s, parameter_names=tuple(self.params), state_names=tuple(self.states),
            input_names=tuple(self.inputs), output_names=tuple(output_names),
            mode_names=tuple(mode_names), cyclic=tuple(n in cyclic for n in self.states),
            _param_exprs=param_exprs, _param_order=param_order, _omegas=omegas,
            _inputs=input_rows, _modes=modes, _initial_state=init_fns,
            _initial_mode=mode_names.index(s.initial_mode.raw))

    def compile_transition(self, tr: TransitionSpec, expr: Callable[..., Any],
                           zsyms: list[sp.Symbol], zenv: dict[sp.Symbol, int],
                           input_subst: dict[sp.Symbol, Any],
                           guards: list[tuple[_Rows, str]], guard_keys: list[Any],
                           mode_names: list[str], cyclic: set[str]) -> dict[str, Any] | None:
        what = f"transition {tr.name}"
        g = expr(tr.guard, f"{what}, guard")
        if g is None:
            return None
        try:
            gz = expand_in(g.xreplace(input_subst), set(zsyms))
        except ValueError:  # non-linear: reported by the affine split below
            gz = g.xreplace(input_subst)
        if not (gz.free_symbols & (set(zsyms) - {sp.Symbol("_one", real=True)})):
            self.err.add(tr.guard.line, f"{what}: guard '{tr.guard.raw}' depends on neither "
                                        "the state nor time, so it can never cross zero")
            return None
        if {v.name for v in g.free_symbols} & cyclic:
            self.err.add(tr.guard.line, f"{what}: guard uses a cyclic state")
        rows = self.affine(g, f"{what}, guard", tr.guard.line, zsyms, input_subst)
        if rows is None:
            return None
        key = gz
        idx = next((i for i, k in enumerate(guard_keys)
                    if expand_in(k - key, set(zsyms), math.inf) == 0), None)
        if idx is None:
            guards.append((rows, str(tr.guard.raw)))
            guard_keys.append(key)
            idx = len(guards) - 1
        cond_text, cond_form = None, None
        if tr.condition is not None:
            c = expr(tr.condition, f"{what}, condition", boolean=True)
            if c is None:
                return None
            if self.spec.regions and c in (sp.true, sp.false):
                if c is sp.false:
                    return None  # a composed candidate that is never consistent
                c = None
            elif self.spec.regions:
                pass  # parts of parameters alone are judged per parameter set
            elif not (c.free_symbols - set(self.penv)):
                try:
                    const = bool(numeric(c, self.penv)(self.default_p))
                    verdict = f"always {const} (for the default parameters)"
                except (ExpressionError, TypeError, ValueError):
                    verdict = "constant"
                self.err.add(tr.condition.line, f"{what}: condition '{tr.condition.raw}' does "
                                                f"not depend on the state or time: it is "
                                                f"{verdict}")
                return None
        if tr.condition is not None and c is not None:
            cond_text = tr.condition_text or text_of(tr.condition.raw)
            cond_form = self.affine_condition(c, zsyms, input_subst)
            if cond_form is None:
                self.err.add(tr.condition.line, f"{what}: condition '{tr.condition.raw}' is not "
                             "a set of comparisons of expressions linear in the state, joined "
                             "by 'and' (e.g. 'Gamma >= -Tsf and Gamma <= Tsf', or "
                             "'abs(Gamma) <= Tsf'); the engine checks conditions as rows on "
                             "the state")
                return None
        reset = None
        if tr.reset:
            reset = {}
            for st, src in tr.reset.items():
                if st not in self.states:
                    self.err.add(src.line, f"{what}: reset names unknown state '{st}'")
                    continue
                e = expr(src, f"{what}, reset of {st}")
                if e is None:
                    continue
                r = self.affine(e, f"{what}, reset of {st}", src.line, zsyms, input_subst)
                if r is not None:
                    reset[self.states.index(st)] = r
        if tr.target not in mode_names:
            return None
        if self.spec.modes[tr.target].nonlinear:
            self.err.add(tr.target_line or tr.line, f"{what}: target mode {tr.target} is "
                         "non-linear (integrated with solve_ivp): the exact engine cannot hand "
                         "a run over to it; a model with a non-linear mode has that one mode "
                         "only")
            return None
        return {"name": tr.name, "source": mode_names.index(tr.source),
                "target": mode_names.index(tr.target), "guard": idx,
                "direction": DIRECTIONS[tr.direction],
                "priority": tr.priority if tr.priority is not None else 0,
                "explicit_priority": tr.priority is not None, "index": tr.index,
                "reset": reset, "condition_text": cond_text,
                "condition_form": cond_form, "rank": tr.rank,
                "line": tr.priority_line or tr.line}

    def check_priorities(self, rules: list[dict[str, Any]]) -> None:
        """Two transitions on one guard, with overlapping directions, may not share a priority."""
        for a_i, a in enumerate(rules):
            for b in rules[a_i + 1:]:
                if a["guard"] != b["guard"] or not (a["explicit_priority"]
                                                    and b["explicit_priority"]):
                    continue
                overlap = EITHER in (a["direction"], b["direction"]) or \
                    a["direction"] == b["direction"]
                if overlap and a["priority"] == b["priority"]:
                    self.err.add(b["line"], f"transitions {a['name']} and {b['name']} share the "
                                            f"guard and priority {b['priority']}: which fires "
                                            "first is undefined (give distinct priorities)")


# The symbolic work of a row or a form is a pure function of its expression; the
# same expression comes back in every mode that shares it, and in the next model
# loaded with the same flows or outputs (the results are kept, not recomputed).
@functools.lru_cache(maxsize=CACHED)
def _affine_coefficients(ez: Any, zsyms: tuple[sp.Symbol, ...]) -> tuple[tuple[int, Any], ...]:
    """The non-zero coefficients ``(j, c)`` of ``ez`` (inputs substituted), linear in
    ``zsyms``; its constant part goes to the constant state ``_one``.

    ``c`` is ``diff(ez, z_j)``, taken term by term over only the terms that hold
    ``z_j`` (the same sum, without differentiating every term by every symbol).

    Raises
    ------
    ValueError
        If ``ez`` may be of degree above 1 in ``zsyms``.
    """
    ez = expand_in(ez, set(zsyms), 1)
    const = ez.xreplace({v: 0 for v in zsyms})
    holding: dict[sp.Symbol, list[Any]] = {v: [] for v in zsyms}
    for term in sp.Add.make_args(ez):
        for v in term.free_symbols & holding.keys():
            holding[v].append(term)
    out = []
    for j, v in enumerate(zsyms):
        c = sp.Add(*[term.diff(v) for term in holding[v]])
        if v.name == "_one":
            c = c + const
        if c != 0:
            out.append((j, c))
    return tuple(out)


@functools.lru_cache(maxsize=CACHED)
def _quadratic_coefficients(ez: Any, zsyms: tuple[sp.Symbol, ...],
                            params: frozenset[sp.Symbol]
                            ) -> tuple[tuple[int, int, Any], ...] | None:
    """The entries ``(i, j, c)`` (``i <= j``) of ``ez`` as ``z^T Q z``, or None if it is not
    a polynomial of degree <= 2 in ``zsyms`` with coefficients of ``params`` only."""
    if degree(ez, set(zsyms)) > 2:
        return None  # (decided from the expression tree: nothing is expanded)
    try:
        poly = sp.Poly(expand_in(ez, set(zsyms)), *zsyms)
    except (sp.PolynomialError, sp.GeneratorsNeeded, ValueError):
        return None
    if poly.total_degree() > 2:
        return None
    k_one = next(k for k, v in enumerate(zsyms) if v.name == "_one")
    out = []
    for exps, coeff in poly.terms():
        if coeff.free_symbols - params:
            return None  # a coefficient depends on something other than parameters
        idx = [j for j, e in enumerate(exps) for _ in range(e)]
        idx += [k_one] * (2 - len(idx))
        out.append((min(idx), max(idx), coeff))
    return tuple(out)


def _with_one(e: Any, one: sp.Symbol, gens: list[sp.Symbol]) -> Any:
    """Multiply the constant part of an input's affine form by the symbol ``_one``."""
    e = expand_in(e, set(gens), math.inf)
    const = e.xreplace({g: 0 for g in gens})
    return expand_in(e - const + const * one, set(gens) | {one}, math.inf)
