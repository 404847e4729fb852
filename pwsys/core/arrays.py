"""A hybrid model as plain arrays, for one or many parameter sets at once.

What the compiled kernel needs, and nothing symbolic: the mode matrices, guard
rows, the transition table with reset matrices and affine conditions, output
rows and quadratic forms. A sweep builds the arrays of all its points in one
vectorised pass (:meth:`pwsys.spec.CompiledModel.arrays`) instead of one
:class:`~pwsys.core.model.HybridModel` per point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import EITHER, FALLING, RISING, HybridModel


@dataclass(frozen=True)
class Structure:
    """What does not depend on parameter values: sizes, names, the transition table."""

    n: int
    N: int
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    mode_names: tuple[str, ...]
    cyclic: np.ndarray  # (n,) bool
    initial_mode: int
    t0: float
    n_guards: np.ndarray  # (nm,) int
    rule_ptr: np.ndarray  # (nm + 1,) rules of mode m: rule_ptr[m]:rule_ptr[m+1], by priority
    rule_guard: np.ndarray  # (R,)
    rule_direction: np.ndarray  # (R,) +1 rising, -1 falling, 0 either
    rule_target: np.ndarray  # (R,)
    cond_ptr: np.ndarray  # (R + 1,) condition rows of rule r
    cond_strict: np.ndarray  # (C,) bool
    want: np.ndarray  # (nm, gm, 2) bool: a rule listens to rising / falling crossings
    kind: np.ndarray  # (nm, n_sig) 0 affine, 1 quadratic (states first, then outputs)

    @property
    def n_modes(self) -> int:
        return len(self.mode_names)


@dataclass(frozen=True)
class ModelArrays:
    """Numeric arrays of ``K`` parameter sets (leading axis ``K``)."""

    structure: Structure
    M: np.ndarray  # (K, nm, N, N)
    guards: np.ndarray  # (K, nm, gm, N)
    resets: np.ndarray  # (K, R, N, N)
    cond_rows: np.ndarray  # (K, C, N)
    signal_rows: np.ndarray  # (K, nm, n_sig, N) (zero for quadratic signals)
    signal_quads: np.ndarray  # (K, nm, n_sig, N, N) (zero for affine signals)
    omegas: np.ndarray  # (K, q)
    x0: np.ndarray  # (K, n)

    def __len__(self) -> int:
        return self.M.shape[0]

    def take(self, index: int | slice | np.ndarray) -> ModelArrays:
        """The arrays of some parameter sets (keeps the leading axis)."""
        if isinstance(index, int | np.integer):
            index = slice(int(index), int(index) + 1)
        return ModelArrays(self.structure, self.M[index], self.guards[index],
                           self.resets[index], self.cond_rows[index], self.signal_rows[index],
                           self.signal_quads[index], self.omegas[index], self.x0[index])


def structure_of(model: HybridModel) -> Structure:
    """The parameter-free part of a numeric model."""
    modes = model.modes
    nm = len(modes)
    gm = max(1, max(len(m.guards) for m in modes))
    n_sig = model.n + len(model.output_names)
    ptr, guard, direction, target, cptr, strict = [0], [], [], [], [0], []
    want = np.zeros((nm, gm, 2), dtype=bool)
    kind = np.zeros((nm, n_sig), dtype=np.int64)
    for i, m in enumerate(modes):
        for tr in m.transitions:
            guard.append(tr.guard)
            direction.append(tr.direction)
            target.append(tr.target)
            if tr.condition_rows is not None:
                strict.extend(bool(s) for s in tr.condition_strict)
            cptr.append(len(strict))
            want[i, tr.guard, 0] |= tr.direction in (RISING, EITHER)
            want[i, tr.guard, 1] |= tr.direction in (FALLING, EITHER)
        ptr.append(len(guard))
        for k, _ in m.output_quads:
            kind[i, model.n + k] = 1
    as_int = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
    return Structure(
        n=model.n, N=model.N, state_names=model.state_names, output_names=model.output_names,
        mode_names=model.mode_names, cyclic=np.asarray(model.cyclic, dtype=bool),
        initial_mode=model.initial_mode, t0=model.t0,
        n_guards=as_int([len(m.guards) for m in modes]), rule_ptr=as_int(ptr),
        rule_guard=as_int(guard), rule_direction=as_int(direction), rule_target=as_int(target),
        cond_ptr=as_int(cptr), cond_strict=np.array(strict, dtype=bool), want=want, kind=kind)


def arrays_of(model: HybridModel) -> ModelArrays:
    """One numeric model as arrays (``K = 1``)."""
    st = structure_of(model)
    N, n = model.N, model.n
    nm = len(model.modes)
    gm = max(1, int(st.n_guards.max()))
    n_sig = n + len(model.output_names)
    M = np.array([m.M for m in model.modes], dtype=float)
    G = np.zeros((nm, gm, N))
    rows = np.zeros((nm, n_sig, N))
    quads = np.zeros((nm, n_sig, N, N))
    resets, conds = [], []
    for i, m in enumerate(model.modes):
        for j, g in enumerate(m.guards):
            G[i, j] = g.row
        rows[i, :n] = np.eye(n, N)
        rows[i, n:] = np.nan_to_num(m.output_rows, nan=0.0)
        for k, Q in m.output_quads:
            quads[i, n + k] = Q
            rows[i, n + k] = 0.0
        for tr in m.transitions:
            resets.append(tr.reset if tr.reset is not None else np.eye(N))
            if tr.condition_rows is not None:
                conds.extend(tr.condition_rows)
    R, C = len(resets), len(conds)
    return ModelArrays(
        st, M[None], G[None], np.array(resets, dtype=float).reshape(1, R, N, N),
        np.array(conds, dtype=float).reshape(1, C, N), rows[None], quads[None],
        np.asarray(model.generator.omegas, dtype=float)[None],
        np.asarray(model.initial_state, dtype=float)[None])
