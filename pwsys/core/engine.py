"""Runs of the kernel from Python: options, buffers, the wall clock, what a run produced.

:class:`Runner` holds one parameter set's kernel data and run state, so the
many runs of a steady-state search cost little more than the kernel's work. A
run is a sequence of kernel calls: the kernel pauses when its record buffers
are full or a search has used its step budget; between calls the wall clock is
read (``SimOptions.max_wall``), a listener sees the new segments and
transitions (a live recording, a progress bar), and full buffers are followed
by larger ones (a record keeps the buffers it was written into: no copies).
:class:`RunRecord` is what a run produced; :class:`~pwsys.core.trajectory.Transition` and
:class:`~pwsys.core.trajectory.Segment` views are built from it on demand.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import Unexplored
from . import kernel
from .kernel.run import cond_ok
from .numeric import DIRECTION_NAMES, NumericModel
from .options import CAP_TRANSITIONS, FIRST_CAPACITY, STEP_BUDGET, ZENO_WINDOW, SimOptions
from .trajectory import Segment, Transition


@dataclass
class RunRecord:
    """Segments and transitions of a run, as arrays.

    Segment ``k`` is the exact flow of mode ``seg_mode[k]`` on
    ``[seg_t[k, 0], seg_t[k, 1]]`` from the augmented state ``seg_z[k]``;
    transition ``k`` fired rule ``tr_rule[k]`` at ``tr_t[k]`` (``tr_zb``, ``tr_za``:
    augmented states before and after its reset), after ``tr_seg[k]`` segments.
    """

    model: NumericModel
    t0: float
    status: str
    message: str
    final_time: float
    final_z: np.ndarray  # augmented state where the run ended
    final_mode: int
    seg_t: np.ndarray
    seg_mode: np.ndarray
    seg_z: np.ndarray
    tr_t: np.ndarray
    tr_rule: np.ndarray
    tr_imm: np.ndarray
    tr_zb: np.ndarray
    tr_za: np.ndarray
    tr_seg: np.ndarray
    jacobian: np.ndarray | None = None  # d z(final) / d x(t0), (N, n)
    zeno_time: float | None = None  # where transitions accumulate (status "zeno")
    _views: dict | None = field(default=None, repr=False)  # Transition, Segment lists

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    @property
    def final_state(self) -> np.ndarray:
        return self.final_z[: self.model.n].copy()

    @property
    def transitions(self) -> list[Transition]:
        """The transitions as :class:`Transition` objects (built once)."""
        views = self._made()
        out = views.get("transitions")
        if out is None:
            out = views["transitions"] = transitions_of(
                self.model, self.tr_t, self.tr_rule, self.tr_imm, self.tr_zb, self.tr_za)
        return out

    @property
    def segments(self) -> list[Segment]:
        """The segments as :class:`Segment` objects (built once)."""
        views = self._made()
        out = views.get("segments")
        if out is None:
            out = views["segments"] = [
                Segment(float(a), float(b), int(m), z.copy())
                for (a, b), m, z in zip(self.seg_t, self.seg_mode, self.seg_z, strict=True)]
        return out


    def _made(self) -> dict:
        if self._views is None:
            self._views = {}
        return self._views


def transitions_of(model: NumericModel, tr_t: np.ndarray, tr_rule: np.ndarray,
                   tr_imm: np.ndarray, tr_zb: np.ndarray, tr_za: np.ndarray
                   ) -> list[Transition]:
    """:class:`Transition` records of recorded transitions (the one place they are built)."""
    st = model.structure
    n = st.n
    G = model.guards[0]
    out = []
    for t, r, imm, zb, za in zip(tr_t.tolist(), tr_rule.tolist(), tr_imm.tolist(), tr_zb,
                                 tr_za, strict=True):
        src, g = int(st.rule_source[r]), int(st.rule_guard[r])
        cond = st.condition_text[r]
        out.append(Transition(
            t=t, source=st.mode_names[src], target=st.mode_names[int(st.rule_target[r])],
            name=st.rule_name[r], guard=st.guard_text[src][g],
            direction=DIRECTION_NAMES[int(st.rule_direction[r])],
            guard_value=float(G[src, g] @ zb), condition=cond,
            condition_value=None if cond is None else True, state_before=zb[:n].copy(),
            state_after=za[:n].copy(), immediate=bool(imm),
            alternatives=_alternatives(model, r, zb)))
    return out


def _alternatives(model: NumericModel, r: int, zb: np.ndarray) -> tuple[str, ...]:
    """The other rules of rule ``r``'s event, in its preference class, that hold at ``zb``
    (composed models; a hand-written model's priorities are the author's choice)."""
    st = model.structure
    if st.rule_rank is None:
        return ()
    src, g, d, rank = (int(st.rule_source[r]), st.rule_guard[r], st.rule_direction[r],
                       st.rule_rank[r])
    cp, cr, cs = st.cond_ptr, model.cond_rows[0], st.cond_strict
    out = []
    for q in range(int(st.rule_ptr[src]), int(st.rule_ptr[src + 1])):
        if q == r or st.rule_guard[q] != g or st.rule_rank[q] != rank \
                or st.rule_target[q] == st.rule_target[r] or st.rule_direction[q] != d:
            continue
        if cond_ok(cp, cr, cs, q, zb):
            out.append(st.rule_name[q])
    return tuple(dict.fromkeys(out))


class Chunk:
    """What one kernel call added to a run: its segments and transitions (``tr_seg``:
    segments of this chunk before each transition), and the time it reached."""

    __slots__ = ("seg_t", "seg_mode", "seg_z", "tr_t", "tr_rule", "tr_imm", "tr_zb", "tr_za",
                 "tr_seg", "time")

    def __init__(self, part: tuple, seg_offset: int, t: float):
        (self.seg_t, self.seg_mode, self.seg_z, self.tr_t, self.tr_rule, self.tr_imm,
         self.tr_zb, self.tr_za) = part[:8]
        self.tr_seg = part[8] - seg_offset
        self.time = t


Listener = Callable[[Chunk], None]


class Runner:
    """Runs of one parameter set on the kernel, with a reusable run state.

    Parameters
    ----------
    model : NumericModel
        One parameter set (``K = 1``) with linear modes.
    options : SimOptions, optional
        Bounds of every run.
    """

    def __init__(self, model: NumericModel, options: SimOptions | None = None,
                 capacity: int = CAP_TRANSITIONS):
        model = model.single()
        if model.smooth:
            raise ValueError("the exact engine needs linear modes: this model's mode is "
                             "non-linear (see pwsys.core.smooth)")
        self.model = model
        self.options = options or SimOptions()
        self.pm = kernel.pack_of(model, 0, self.options.h_max)
        self.capacity = int(capacity)
        self.counts = np.zeros(2, dtype=np.int64)
        self.zeno_window = float(zeno_windows(model, self.options)[0])
        # A bound shared by many runs (a steady-state search): (monotonic time, message).
        self.deadline: tuple[float, str] | None = None
        self.state = run_state(model, self.options)

    def use(self, model: NumericModel) -> None:
        """Run another parameter set of the same model from now on (the run state stays)."""
        model = model.single()
        if model.structure is not self.model.structure:
            raise ValueError("a runner serves the parameter sets of one model")
        self.pm = kernel.pack_of(model, 0, self.options.h_max, like=self.model)
        self.model = model
        self.zeno_window = float(zeno_windows(model, self.options)[0])

    def run(self, t0: float, t_end: float, x0: np.ndarray, mode: int, *,
            sensitivity: bool = False, listener: Listener | None = None,
            max_events: int | None = None) -> RunRecord:
        """Run from ``(t0, x0, mode)`` to ``t_end``.

        ``listener`` sees every kernel call's new segments and transitions as
        they come; ``max_events`` overrides the options' bound for this run.
        """
        opts = self.options
        rs = self.state
        x0 = np.asarray(x0, dtype=float)
        window = float(self.zeno_window)
        budget = opts.max_events if max_events is None else int(max_events)
        deadline = None if opts.max_wall is None else time.monotonic() + opts.max_wall
        shared = self.deadline is not None and (deadline is None or self.deadline[0] < deadline)
        if shared:
            deadline = self.deadline[0]
        parts: list[tuple[np.ndarray, ...]] = []
        n_seg = 0
        restart = True
        timed_out = False
        cap = min(FIRST_CAPACITY, self.capacity)
        N = rs[0].shape[0]
        counts = self.counts
        args = (float(t0), x0, int(mode), float(t_end), bool(sensitivity), budget,
                opts.max_iterations, opts.zeno_events, window, STEP_BUDGET)
        while True:
            # Each call writes into new buffers, which the record keeps (no copies); they
            # grow while a run fills them.
            rec = buffers(cap, N)
            status = kernel.run(self.pm, rs, restart, *args, rec, counts)
            if status == kernel.UNEXPLORED:
                raise Unexplored(self.model.mode_names[int(rs[4][kernel.MODE])])
            restart = False
            ns, nt = counts.tolist()
            part = (rec[0][:ns], rec[1][:ns], rec[2][:ns], rec[3][:nt], rec[4][:nt],
                    rec[5][:nt], rec[6][:nt], rec[7][:nt], rec[8][:nt])
            if n_seg:
                part[8][:] += n_seg
            if listener is not None:
                listener(Chunk(part, n_seg, rs[5].item(kernel.TIME)))
            parts.append(part)
            n_seg += ns
            if status != kernel.PAUSED:
                break
            if deadline is not None and time.monotonic() > deadline:
                timed_out = True
                break
            if nt >= cap or ns >= cap + 2:
                cap = min(4 * cap, self.capacity)
        arrays = parts[0] if len(parts) == 1 else tuple(
            np.concatenate([p[i] for p in parts]) for i in range(9))
        out = self._record(args[0], arrays, sensitivity)
        if timed_out or status != kernel.COMPLETED:
            out.status, out.message = _verdict(out, status, timed_out, rs, opts, window)
            if timed_out and shared:
                out.message = f"stopped at t={out.final_time:.12g}: {self.deadline[1]}"
        return out

    def adopt(self, t0: float, rec: tuple[np.ndarray, ...], sensitivity: bool) -> RunRecord:
        """The record of a run from ``t0`` that the kernel completed in one call from this
        runner's state into the buffers ``rec`` (e.g. a compiled Newton's last map),
        copied out of them (buffers that serve run after run)."""
        ns, nt = self.counts.tolist()
        return self._record(float(t0), (rec[0][:ns].copy(), rec[1][:ns].copy(),
                                        rec[2][:ns].copy(), *(a[:nt].copy() for a in rec[3:])),
                            sensitivity)

    def _record(self, t0: float, arrays: tuple[np.ndarray, ...], sensitivity: bool
                ) -> RunRecord:
        rs = self.state
        return RunRecord(self.model, t0, "completed", "", rs[5].item(kernel.TIME),
                         rs[0].copy(), rs[4].item(kernel.MODE), *arrays,
                         rs[1].copy() if sensitivity else None)


def buffers(cap: int, N: int) -> tuple[np.ndarray, ...]:
    """Record buffers of one kernel call: ``cap`` transitions, ``cap + 2`` segments (see
    :func:`pwsys.core.kernel.run`)."""
    return (np.empty((cap + 2, 2)), np.empty(cap + 2, dtype=np.int64),
            np.empty((cap + 2, N)), np.empty(cap), np.empty(cap, dtype=np.int64),
            np.empty(cap, dtype=np.bool_), np.empty((cap, N)), np.empty((cap, N)),
            np.empty(cap, dtype=np.int64))


def zeno_windows(model: NumericModel, options: SimOptions | None = None) -> np.ndarray:
    """The Zeno window of every parameter set: the options' ``zeno_window`` if set, else
    ``ZENO_WINDOW`` times the model's time scale (the forcing period, at least 1 s; 1 s
    without a period), so that it belongs to the dynamics, not to a run."""
    if options is not None and options.zeno_window:
        return np.full(len(model), float(options.zeno_window))
    T = model.forcing_periods()
    return ZENO_WINDOW * np.maximum(1.0, np.where(np.isfinite(T), T, 1.0))


def run_state(model: NumericModel, options: SimOptions) -> tuple:
    """A kernel run state for the model's runs under ``options`` (one serves run after
    run: :func:`pwsys.core.kernel.start` resets it)."""
    st = model.structure
    return kernel.new_state(st.N, st.n, max(1, model.guards.shape[2]),
                            max(options.zeno_events, 12))


def _verdict(rec: RunRecord, status: int, timed_out: bool, rs: tuple, opts: SimOptions,
             window: float) -> tuple[str, str]:
    """The run's status name and, if it stopped early, what happened where."""
    t = rec.final_time
    model = rec.model
    if timed_out:
        return "timeout", (f"stopped at t={t:.12g} after the wall-clock bound of "
                           f"{opts.max_wall:g} s (raise max_wall to go on)")
    if status == kernel.COMPLETED:
        return "completed", ""
    if status == kernel.MAX_EVENTS:
        return "max_events", (f"stopped after max_events={opts.max_events} transitions at "
                              f"t={t:.12g} (raise max_events to go on)")
    if status == kernel.ESCAPED:
        m = rec.final_mode
        guard = model.structure.guard_text[m][int(rs[4][kernel.ESCAPE]) - 1]
        return "left_mode", (
            f"at t={t:.12g} the state leaves mode {model.mode_names[m]} through the guard "
            f"'{guard}' it has just crossed, without a transition: the model has no mode "
            "for the motion that follows (e.g. a resting contact after an impact with "
            "restitution 0)")
    if status == kernel.INCONSISTENT:
        return "inconsistent", _inconsistent_message(rec, int(rs[4][kernel.ESCAPE]) - 1)
    if status == kernel.DIVERGED:
        return "diverged", (f"the state is not finite after t={t:.12g}: the flow of mode "
                            f"{model.mode_names[rec.final_mode]} diverges")
    fst = rs[5]
    if status == kernel.ZENO:
        k = int(fst[kernel.ZENO_COUNT])
        rec.zeno_time = float(fst[kernel.ZENO_LIMIT])
        return "zeno", _zeno_message(rec, k, rec.zeno_time)
    # Many transitions at one instant: the limit of a Zeno run, or a plain event loop.
    k = opts.zeno_events + opts.max_iterations
    recent = rec.tr_t[-k:]
    if len(set(recent.tolist())) >= 5 and recent[-1] - recent[0] <= window:
        rec.zeno_time = float(recent[-1])
        return "zeno", _zeno_message(rec, len(recent), rec.zeno_time)
    return "event_loop", (
        f"event loop at t={t:.12g}: more than {opts.max_iterations} transitions at one "
        f"instant, cycling {_cycle(rec, min(len(rec.tr_t), opts.max_iterations))}; the "
        "modes enter and leave each other at once (chattering / sliding motion the model "
        "does not describe)")


def _cycle(rec: RunRecord, k: int) -> str:
    """The modes the last ``k`` transitions cycle through, and their guards."""
    if k == 0 or not len(rec.tr_t):
        return "(crossings no transition accepts)"
    st = rec.model.structure
    rules = rec.tr_rule[-k:].tolist()
    names = [st.mode_names[int(st.rule_source[rules[0]])]] + [
        st.mode_names[int(st.rule_target[r])] for r in rules]
    cycle: list[str] = []
    for name in names:
        if name in cycle:
            break
        cycle.append(name)
    guards = sorted({f"'{st.guard_text[int(st.rule_source[r])][int(st.rule_guard[r])]}'"
                     for r in rules})
    return " -> ".join(cycle + [cycle[0]]) + f" (guards {', '.join(guards)})"


def _zeno_message(rec: RunRecord, k: int, limit: float) -> str:
    t = rec.tr_t
    k = min(k, len(t))
    return (f"Zeno behaviour: transitions accumulate at t={limit:.12g} (last {k} within "
            f"{t[-1] - t[-k]:.3g} s, the last at t={t[-1]:.12g}), cycling {_cycle(rec, k)}")


def _inconsistent_message(rec: RunRecord, guard: int) -> str:
    """What a composed model's event with no consistent continuation was, and what was tried."""
    st = rec.model.structure
    m = rec.final_mode
    rules = range(int(st.rule_ptr[m]), int(st.rule_ptr[m + 1]))
    by_target: dict[int, str] = {}
    for r in rules:
        if st.rule_guard[r] == guard:
            by_target.setdefault(int(st.rule_target[r]), st.rule_name[r])
    tried = list(by_target.values())
    # The elements the candidates name: the event's own and those changing with it.
    named = {part.split()[0] for name in tried for part in name.split(", ")}
    elements = [el for el, _ in st.regions if el in named]
    return (f"at t={rec.final_time:.12g} in {st.mode_names[m]}, the event '"
            f"{st.guard_text[m][guard]}' (elements {', '.join(elements)}) has no consistent "
            f"continuation: none of its {len(tried)} candidates holds ({'; '.join(tried)}). "
            "pwsys tries the element's own next modes (after an impact: every clutch whose "
            "slip jumped slipping that way), with the elements on the same guard changing "
            "too and at most one other stuck element breaking loose; a motion where more of "
            "them break loose at once is not generated")
