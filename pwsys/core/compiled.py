"""A hybrid model packed as arrays for the compiled kernel, and runs of it.

:func:`kernel_support` says whether a model is inside what the kernel covers:
linear modes, conditions that are affine comparisons, outputs that are affine
or quadratic forms in the augmented state. :class:`CompiledModelKernel` holds the
packed arrays; :meth:`CompiledModelKernel.run` is the period map (or any run
without samples) and :meth:`CompiledModelKernel.stats` the exact orbit metrics.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .arrays import ModelArrays, Structure, arrays_of
from .model import DIRECTION_NAMES, HybridModel
from .trajectory import Segment, Transition

CAP_TRANSITIONS = 4096

_RHO_CACHE: dict[bytes, float] = {}
_POOL = threading.local()


def kernel_support(model: HybridModel) -> str | None:
    """None if the compiled kernel covers ``model``, else the reason it does not."""
    if model.smooth:
        return "the model has non-linear (smoothed) modes"
    for mode in model.modes:
        for tr in mode.transitions:
            if tr.condition is not None and tr.condition_rows is None:
                return (f"the condition '{tr.condition_text}' of {tr.name} is not a set of "
                        "affine comparisons joined by 'and'")
        quads = {k for k, _ in mode.output_quads}
        for k, _ in mode.output_funcs:
            if k not in quads:
                return (f"output {model.output_names[k]} (mode {mode.name}) is neither affine "
                        "nor quadratic in the state")
    return None


def cache_is_warm() -> bool:
    """Whether the kernel's machine code for this machine is (very likely) on disk already.

    Numba keeps it next to ``kernel.py`` (``__pycache__``) or under
    ``NUMBA_CACHE_DIR``; an index older than the source is stale.
    """
    src = Path(__file__).with_name("kernel.py")
    roots = [Path(os.environ["NUMBA_CACHE_DIR"])] if os.environ.get("NUMBA_CACHE_DIR") else []
    roots.append(src.parent / "__pycache__")
    mtime = src.stat().st_mtime
    wanted = ("run", "sweep_points")  # the entry points of steady states and of sweeps
    found_all = set()
    for root in roots:
        if not root.is_dir():
            continue
        for name in wanted:
            pattern = f"kernel.{name}-*.nbi"
            found = root.glob(pattern) if root.name == "__pycache__" else root.rglob(pattern)
            if any(f.stat().st_mtime >= mtime for f in found):
                found_all.add(name)
    return len(found_all) == len(wanted)


def _kernel():
    from . import kernel  # numba import and cache load happen on first use only

    return kernel


@dataclass
class KernelRun:
    """A run of the compiled kernel: what shooting and metrics need, no samples."""

    model: HybridModel
    t0: float
    t_end: float
    final_state: np.ndarray
    final_mode: int
    jacobian: np.ndarray | None
    seg_t: np.ndarray  # (k, 2)
    seg_mode: np.ndarray  # (k,)
    seg_z: np.ndarray  # (k, N)
    tr_t: np.ndarray
    tr_rule: np.ndarray
    tr_imm: np.ndarray
    tr_zb: np.ndarray
    tr_za: np.ndarray
    rules: list = field(repr=False, default_factory=list)
    structure: Structure | None = field(repr=False, default=None)
    completed: bool = True
    message: str = ""

    @property
    def segments(self) -> list[Segment]:
        return [Segment(float(a), float(b), int(m), z.copy())
                for (a, b), m, z in zip(self.seg_t, self.seg_mode, self.seg_z, strict=True)]

    @property
    def transitions(self) -> list[Transition]:
        model, n = self.model, self.model.n
        out = []
        for t, r, imm, zb, za in zip(self.tr_t, self.tr_rule, self.tr_imm, self.tr_zb,
                                     self.tr_za, strict=True):
            rule = self.rules[int(r)]
            src = model.modes[rule.source]
            guard = src.guards[rule.guard]
            cond = None if rule.condition is None else bool(rule.condition(zb))
            out.append(Transition(
                t=float(t), source=src.name, target=model.modes[rule.target].name,
                name=rule.name, guard=guard.text, direction=DIRECTION_NAMES[rule.direction],
                guard_value=float(guard.row @ zb), condition=rule.condition_text,
                condition_value=cond, state_before=zb[:n].copy(), state_after=za[:n].copy(),
                immediate=bool(imm)))
        return out

    def visited_modes(self) -> set[int]:
        return {int(m) for m in self.seg_mode}

    def reset_moves(self) -> np.ndarray:
        """States some transition of this run changed."""
        n = self.structure.n
        if len(self.tr_t) == 0:
            return np.zeros(n, dtype=bool)
        return np.any(self.tr_zb[:, :n] != self.tr_za[:, :n], axis=0)


class CompiledModelKernel:
    """One parameter set of a model as the kernel's arrays.

    Parameters
    ----------
    source : HybridModel or ModelArrays
        A numeric model, or the arrays of one parameter set (``K = 1``; a
        sweep builds all its points' arrays at once).
    model : HybridModel, optional
        With arrays: the numeric model, for transition names in results.

    Raises
    ------
    ValueError
        If the model is outside what the kernel covers (:func:`kernel_support`).
    """

    def __init__(self, source: HybridModel | ModelArrays, model: HybridModel | None = None):
        if isinstance(source, HybridModel):
            reason = kernel_support(source)
            if reason is not None:
                raise ValueError(reason)
            model, source = source, arrays_of(source)
        self.model = model
        self.arrays = source
        st = self.structure = source.structure
        k = _kernel()
        a = source
        M = np.ascontiguousarray(a.M[0])
        rho = np.array([spectral_radius(M[i], st.n, np.zeros(0)) for i in range(st.n_modes)])
        # The same packing (and so the same search step) as the sweep loop inside the kernel.
        self._pm, self._sig = k.point_pack(
            M, np.ascontiguousarray(a.guards[0]), st.n_guards,
            np.ascontiguousarray(a.signal_rows[0]), np.ascontiguousarray(a.signal_quads[0]),
            np.ascontiguousarray(a.resets[0]), np.ascontiguousarray(a.cond_rows[0]),
            np.ascontiguousarray(a.omegas[0]), st.n, st.rule_ptr, st.rule_guard,
            st.rule_direction, st.rule_target, st.cond_ptr, st.cond_strict, st.want, st.kind,
            rho)
        # Which states each mode's flow changes (for the periodicity condition).
        self.moving = np.any(M[:, : st.n, :] != 0, axis=2)

    def pack(self, span: float) -> tuple:
        """The kernel's arrays for runs of any length."""
        return self._pm

    def _buffers(self) -> tuple:
        """Work arrays, kept per thread and size (results are copied out of them)."""
        N, n, cap = self.structure.N, self.structure.n, CAP_TRANSITIONS
        pool = _POOL.__dict__.setdefault("buffers", {})
        bufs = pool.get((N, n))
        if bufs is None:
            bufs = pool[(N, n)] = (
                np.empty(N), np.empty((N, n)), np.empty((cap + 1, 2)),
                np.empty(cap + 1, dtype=np.int64), np.empty((cap + 1, N)), np.empty(cap),
                np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.bool_),
                np.empty((cap, N)), np.empty((cap, N)), np.zeros(4, dtype=np.int64))
        return bufs

    def _result(self, t0: float, t_end: float, bufs: tuple, sensitivity: bool) -> KernelRun:
        z_out, J, seg_t, seg_mode, seg_z, tr_t, tr_rule, tr_imm, tr_zb, tr_za, counts = bufs
        n = self.structure.n
        m, ns, nt = (int(c) for c in counts[:3])
        return KernelRun(self.model, t0, t_end, z_out[:n].copy(), m,
                         J[:n, :n].copy() if sensitivity else None,
                         seg_t[:ns].copy(), seg_mode[:ns].copy(), seg_z[:ns].copy(),
                         tr_t[:nt].copy(), tr_rule[:nt].copy(), tr_imm[:nt].copy(),
                         tr_zb[:nt].copy(), tr_za[:nt].copy(),
                         [] if self.model is None else
                         [tr for mode in self.model.modes for tr in mode.transitions],
                         structure=self.structure)

    def run(self, t0: float, t_end: float, x0: np.ndarray, mode: int, *,
            sensitivity: bool = False, max_iterations: int = 32) -> KernelRun | None:
        """Run from ``(t0, x0, mode)`` to ``t_end``; None where the numpy engine must take over."""
        k = _kernel()
        pm = self.pack(t_end - t0)
        bufs = self._buffers()
        window = 1e-9 * max(1.0, t_end - t0)
        status = k.run(pm, float(t0), float(t_end), np.asarray(x0, dtype=float), int(mode),
                       bool(sensitivity), int(max_iterations), window, *bufs)
        if status != k.OK:
            return None
        return self._result(t0, t_end, bufs, sensitivity)

    def signals(self, span: float) -> tuple:
        """The metrics kernel's signal data (rows, forms, quadrature nodes of the step)."""
        return self._sig

    def stats(self, run: KernelRun, t0: float, t1: float) -> np.ndarray:
        """(max, min, mean, rms) of every state and output over ``[t0, t1]``: shape (4, n_sig)."""
        k = _kernel()
        span = run.t_end - run.t0
        pm = self.pack(span)
        raw = k.metrics(pm, self.signals(span), float(t0), float(t1), run.seg_t, run.seg_mode,
                        run.seg_z, len(run.seg_mode))
        out = raw.copy()
        out[2] = raw[2] / (t1 - t0)
        out[3] = np.sqrt(np.maximum(raw[3] / (t1 - t0), 0.0))
        return out


def spectral_radius(M: np.ndarray, n: int, omegas: np.ndarray) -> float:
    """Spectral radius of a mode: its physical block's (cached) and the forcing's."""
    A = M[:n, :n]
    key = A.tobytes()
    r = _RHO_CACHE.get(key)
    if r is None:
        r = float(np.max(np.abs(np.linalg.eigvals(A)))) if n else 0.0
        if len(_RHO_CACHE) > 4096:
            _RHO_CACHE.clear()
        _RHO_CACHE[key] = r
    w = float(np.max(np.abs(omegas))) if len(omegas) else 0.0
    return max(r, w)
