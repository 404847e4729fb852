"""The compiled kernel: the one implementation of the exact semantics.

Numba compiles each entry point on its first use on a machine and keeps the
machine code on disk (``cache=True``), so later processes load it. The
modules, one job each:

* :mod:`.linalg` -- small dense algebra (loops, no BLAS);
* :mod:`.flow` -- per mode: the search step, the Taylor series of the flow, the
  step propagator; a parameter set packed as the kernel's tuple (:func:`pack_of`);
* :mod:`.search` -- entry signs, the flag rule, polynomial crossings, the search;
* :mod:`.run` -- the event loop (entry, immediate transitions, search, choice,
  transition, bookkeeping), resumable;
* :mod:`.samples` -- states and signals at given times from a run's segments.

A cold compile is announced once, truthfully: numba reports every compilation
that is not a load from its cache, and the first one in a process logs a
warning on the ``pwsys`` logger (shown on standard error unless logging is
configured otherwise).

The kernel is compiled at LLVM optimisation level :data:`OPT_LEVEL` (1), not
numba's default 3: the kernel's loops over a few dozen numbers gain nothing
measurable from level 3, which costs a fifth of a cold compile. The level is
set only while numba compiles a pwsys function (numba compiles one function at
a time, under its global compiler lock) and restored after; a ``NUMBA_OPT`` in
the environment is the user's choice and is left alone.
"""

from __future__ import annotations

import logging
import os
import threading
from typing import TYPE_CHECKING, Any

import numpy as np
from numba.core import config as _config
from numba.core import event as _event

from ..numeric import PER_SET

if TYPE_CHECKING:  # the kernel works on arrays; the model is only passed through
    from ..numeric import NumericModel

_LOG = logging.getLogger("pwsys")
_said = threading.Event()
OPT_LEVEL = 1  # LLVM optimisation level of the kernel's compilation (see above)


class _CompileNotice(_event.Listener):
    """Logs once per process when numba starts compiling a pwsys function, and holds
    the optimisation level at :data:`OPT_LEVEL` while pwsys functions compile."""

    def __init__(self) -> None:
        self._depth = 0
        self._saved: Any = None

    @staticmethod
    def _ours(event: Any) -> bool:
        disp = (event.data or {}).get("dispatcher")
        module = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
        return module.startswith("pwsys.")

    def on_start(self, event: Any) -> None:
        if not self._ours(event):
            return
        if self._depth == 0 and "NUMBA_OPT" not in os.environ:
            self._saved = _config.OPT
            _config.OPT = type(_config.OPT)(OPT_LEVEL)
        self._depth += 1
        if not _said.is_set():
            _said.set()
            _LOG.warning("pwsys: compiling the numba kernel for this machine (first use of "
                         "this part only; under a minute; kept on disk afterwards, and "
                         "`pwsys warmup` does it ahead)")

    def on_end(self, event: Any) -> None:
        if not self._ours(event):
            return
        self._depth -= 1
        if self._depth == 0 and self._saved is not None:
            _config.OPT, self._saved = self._saved, None


_event.register("numba:compile", _CompileNotice())

from .flow import pack_set as _pack_set  # noqa: E402 - after the notice is listening
from .flow import steps as _steps  # noqa: E402
from .run import (  # noqa: E402
    COMPLETED,
    DIVERGED,
    ESCAPE,
    ESCAPED,
    INCONSISTENT,
    MAX_EVENTS,
    MODE,
    PAUSED,
    STUCK,
    TIME,
    UNEXPLORED,
    ZENO,
    ZENO_COUNT,
    ZENO_LIMIT,
    new_state,
    run,
    start,
)
from .samples import sample_states, signal_values  # noqa: E402

__all__ = ["COMPLETED", "DIVERGED", "ESCAPE", "ESCAPED", "INCONSISTENT", "MAX_EVENTS", "MODE",
           "PAUSED", "STUCK", "TIME", "UNEXPLORED", "ZENO", "ZENO_COUNT", "ZENO_LIMIT",
           "new_state", "pack_of", "run", "sample_states", "set_arrays", "signal_values",
           "spectral_radii", "start", "steps_of"]


def spectral_radii(model: NumericModel, like: NumericModel | None = None) -> np.ndarray:
    """Spectral radius of each mode's physical block per parameter set, shape (K, n_modes).

    Kept with the model; a mode whose block is the same in every set (a sweep of a
    forcing parameter) costs one eigenvalue problem, and so does none if the blocks are
    those of ``like`` (another model of the same structure whose radii are known: the
    model a period map served before, one step back along a continuation).
    """
    key = (PER_SET, "spectral radii")
    if like is not None and key not in model.cache and key in like.cache \
            and like.structure is model.structure and len(like) == len(model):
        n = model.n
        if like.M[:, :, :n, :n].tobytes() == model.M[:, :, :n, :n].tobytes():
            model.cache[key] = like.cache[key]
    return model.per_set("spectral radii", _radii)


def _radii(model: NumericModel) -> np.ndarray:
    K, nm = model.M.shape[:2]
    n = model.n
    rho = np.zeros((K, nm))
    if n and K:
        # One eigenvalue call for every mode (a mode's block once if every set shares it).
        stack, shared = [], []
        for m in range(nm):
            blocks = model.M[:, m, :n, :n]
            shared.append(bool((blocks == blocks[0]).all()))
            stack.append(blocks[:1] if shared[-1] else blocks)
        radii = _radius(np.concatenate(stack))
        at = 0
        for m in range(nm):
            rows = 1 if shared[m] else K
            rho[:, m] = radii[at] if shared[m] else radii[at:at + rows]
            at += rows
    return rho


def _radius(blocks: np.ndarray) -> np.ndarray:
    good = np.isfinite(blocks).all(axis=(1, 2))
    out = np.full(len(blocks), np.inf)
    if good.any():
        out[good] = np.abs(np.linalg.eigvals(blocks[good])).max(axis=1)
    return out


def pack_of(model: NumericModel, k: int = 0, h_max: float | None = None,
            like: NumericModel | None = None) -> tuple:
    """The kernel's tuple for parameter set ``k`` of ``model`` (kept with the model;
    ``like``: see :func:`spectral_radii`).

    ``(M, H, PHI, T, L, n_guards, rule_ptr, rule_guard, rule_direction, rule_target,
    resets, cond_ptr, cond_rows, cond_strict, want, G, omegas, n, READY, required, stubs)``:
    the set's arrays, its steps and guard ladders (:func:`~.flow.steps`, derived for all the
    model's sets at once and kept with every subset), and the work arrays of its modes'
    series and step propagators (``T``, ``PHI``, made on a mode's first visit, ``READY``).
    """
    key = ("pack", k, h_max)
    pm = model.cache.get(key)
    if pm is None:
        if like is not None:
            spectral_radii(model, like)
        pm = model.cache[key] = _pack_set(*set_arrays(model, h_max), k)
    return pm


def set_arrays(model: NumericModel, h_max: float | None = None) -> tuple[tuple, tuple]:
    """``(sets, shared)``: the arrays of every parameter set and of the structure that a
    set's kernel tuple is made of (:func:`~.flow.pack_set`; steps and ladders from
    :func:`steps_of`)."""
    st = model.structure
    L, H, n_terms = steps_of(model, h_max)
    c = np.ascontiguousarray
    return ((c(model.M), H, L, n_terms, c(model.resets), c(model.cond_rows), c(model.guards),
             c(model.omegas)),
            (st.n_guards, st.rule_ptr, st.rule_guard, st.rule_direction, st.rule_target,
             st.cond_ptr, st.cond_strict, st.want, st.n, st.required, st.stubs))


def steps_of(model: NumericModel, h_max: float | None = None) -> tuple:
    """``(L, H, n_terms)`` of every parameter set (:func:`~.flow.steps`), kept with the
    model and its subsets: a sweep derives them once per chunk."""
    return model.per_set(f"steps {h_max}", lambda m: _steps_of(m, h_max))


def _steps_of(model: NumericModel, h_max: float | None) -> tuple:
    c = np.ascontiguousarray
    return _steps(c(model.M), c(model.guards), model.structure.n_guards, c(model.omegas),
                  c(spectral_radii(model)), np.inf if h_max is None else float(h_max))
